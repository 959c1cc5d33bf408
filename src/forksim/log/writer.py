"""RideLogWriter: a ride's telemetry, poses, scene and events into one MCAP file (format v2).

The file is written by the Rust-backed `foxglove-sdk` MCAP writer through its public API
(`foxglove.open_mcap`, `Channel.log`, `MCAPWriter.flush`/`write_metadata`/`attach`): ~2 us a
message against ~9 us for the mcap package's Python `Writer.add_message` (benchmarks/bench_log.py),
and the same bytes for the same ride.

How a ride uses it (forksim.bike.logpump does this):

    w = RideLogWriter("logs/run.mcap", metadata)     # writes logs/run.partial.mcap
    h = w.add_channel("/fork", fields)               # every channel, before begin()
    w.set_scene(scene); w.attach(name, media_type, data); w.write_poses(...)  # t = 0
    w.begin()                  # the first chunk (schemas, channels, scene) reaches the file
    loop: w.write_block(h, t_ns, rows); w.write_poses(...); w.events([...]); w.commit(t_ns)
    w.close(Completion(...))   # the completion marker; renamed to run.mcap if it finished

Crash safety: `commit(t)` says everything before t has been handed over; when t has passed a
multiple of `flush_period_s` the chunk ends and its bytes go to the OS, so a killed ride loses
at most that period plus the step it was in. The writer never replaces a file: the log grows
under a partial name and is renamed only when the ride ran as configured.
"""

from __future__ import annotations

import json
import logging
import os
import pathlib
from typing import Sequence

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from forksim.errors import LogError
from forksim.log import format as fmt
from forksim.log.encode import TelemetryEncoder
from forksim.log.events import level_of
from forksim.log.scene import Scene, scene_update
from forksim.log.schemas import channel_types, foxglove_schema

# Re-exported for readers of the format (replay.video reads the attachments by these names).
MODEL_ATTACHMENT = fmt.MODEL_ATTACHMENT
TERRAIN_ATTACHMENT = fmt.TERRAIN_ATTACHMENT

#: Base rate of the decimated `<topic>/samples` copies for viewers' plots (the first sample of each
#: period; the Block messages keep every sample). Chosen per channel by the ride (LogPump); this is
#: the default for channels it does not name.
DEFAULT_SAMPLE_RATE_HZ = 10.0
#: /tf rate: chosen at 10 Hz (20 Hz until forksim 0.2's logging budget, docs/log.md), which
#: Foxglove's 3D panel and `replay --video` interpolate between: the bike's pitch and bounce and the
#: rider's cadence (1-3 Hz) get 3-10 poses a cycle, the fork's 2-5 Hz travel 2-5 (its plots and
#: blocks keep 50 Hz and every sample); the wheels are drawn as plain cylinders, so their spin
#: between poses does not show. Each 7-body FrameTransforms costs ~10-20 us to build and write
#: (63 protobuf fields), ~0.2 us a physics step at 10 Hz.
POSE_RATE_HZ = 10.0
#: Samples per Block message at most: one simulated second at the default 1 ms step (one per chunk).
BLOCK_SAMPLES = 1000
COMPRESSIONS = ("none", "lz4", "zstd")


def partial_path(path) -> pathlib.Path:
    """Where the log of `path` grows until its ride has finished: 'x.mcap' -> 'x.partial.mcap'."""
    p = pathlib.Path(path)
    return p.with_name(f"{p.stem}.partial{p.suffix or '.mcap'}")


class _SdkReports(logging.Handler):
    """What the SDK reports through Python logging while a writer is open: `Channel.log` does not
    raise when its file cannot take a message (a full disk), it logs a warning on the "foxglove"
    logger. The writer turns the first one into its LogError (and nothing else reaches stderr)."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


def check_new_log(path) -> None:
    """LogError (one line) unless a new log can be started at `path`: neither it nor its partial
    log exists (a ride never replaces a file) and it is not a folder."""
    for p, what in ((pathlib.Path(path), "a file"), (partial_path(path), "the partial log of an earlier ride")):
        if p.is_dir():
            raise LogError(path=p, problem="is a directory, not a log path")
        if p.exists() or p.is_symlink():
            raise LogError(path=p, problem=f"exists ({what}); a ride never replaces a file: choose another path")


class _Out:
    """One SDK channel and what the channel table says about it; id: its MCAP channel id, 0 until
    its first message."""

    __slots__ = ("channel", "topic", "schema", "metadata", "id")

    def __init__(self, channel, topic: str, schema: str, metadata: dict[str, str]):
        self.channel, self.topic, self.schema, self.metadata = channel, topic, schema, metadata
        self.id = 0


class _Telemetry:
    """One telemetry channel: its two outputs, encoder (which holds its next Block) and decimation state."""

    __slots__ = ("topic", "k", "block", "sample", "enc", "period_ns", "flag_cols", "last_bin", "last_flags")

    def __init__(self, topic: str, k: int, block: _Out, sample: _Out, period_ns: int, flag_cols: np.ndarray,
                 capacity: int):
        self.topic, self.k = topic, k
        self.block, self.sample = block, sample
        self.enc = TelemetryEncoder(k, capacity)
        self.period_ns = period_ns
        self.flag_cols = flag_cols
        self.last_bin = -1          # sample period of the last row seen; none yet
        self.last_flags = None      # the flag columns' bits of the last row seen


def _check_metadata(metadata) -> dict[str, dict[str, str]]:
    if not isinstance(metadata, dict):
        raise LogError(f"log metadata must be a dict of name -> dict[str, str], got {type(metadata).__name__}")
    for name, record in metadata.items():
        if not isinstance(name, str) or not isinstance(record, dict):
            raise LogError(f"log metadata '{name}': must map a str name to a dict[str, str]")
        for k, v in record.items():
            if not isinstance(k, str) or not isinstance(v, str):
                raise LogError(f"log metadata '{name}': key {k!r} must map str to str, got {type(v).__name__}")
        if name in fmt.RESERVED_RECORDS:
            raise LogError(f"log metadata name '{name}' is reserved for the writer")
    return metadata


def _rate_period_ns(what: str, rate_hz: float) -> int:
    if not (isinstance(rate_hz, (int, float)) and np.isfinite(rate_hz) and rate_hz > 0):
        raise LogError(f"RideLogWriter: {what} must be > 0, got {rate_hz!r}")
    return max(1, int(round(1e9 / rate_hz)))


class RideLogWriter:
    """Writes one ride to an MCAP file; close() it (or use `with`) on every exit.

    path: the finished log's path; until close() the file is `partial_path(path)`. A path (or
        partial path) that exists is refused unless overwrite=True.
    metadata: MCAP metadata records, {record name: {key: value}}, written first.
    flush_period_s: simulated time between chunk ends (crash safety; `commit`).
    block_samples: most samples per Block message.
    sample_rate_hz: default base rate of the `<topic>/samples` copies.
    pose_rate_hz: rate of the `/tf` FrameTransforms.
    compression: "none" (default: full-precision doubles barely compress), "lz4" or "zstd".
    """

    def __init__(self, path, metadata: dict[str, dict[str, str]], *, flush_period_s: float = 1.0,
                 block_samples: int = BLOCK_SAMPLES, sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ,
                 pose_rate_hz: float = POSE_RATE_HZ, compression: str = "none", overwrite: bool = False):
        import foxglove
        import foxglove.mcap

        if not (isinstance(flush_period_s, (int, float)) and np.isfinite(flush_period_s) and flush_period_s > 0):
            raise LogError(f"RideLogWriter: flush_period_s must be > 0, got {flush_period_s!r}")
        self._flush_ns = max(1, int(round(flush_period_s * 1e9)))
        self._sample_period_ns = _rate_period_ns("sample_rate_hz", sample_rate_hz)
        self._pose_period_ns = _rate_period_ns("pose_rate_hz", pose_rate_hz)
        if isinstance(block_samples, bool) or not isinstance(block_samples, (int, np.integer)) or block_samples < 1:
            raise LogError(f"RideLogWriter: block_samples must be an integer >= 1, got {block_samples!r}")
        if compression not in COMPRESSIONS:
            raise LogError(f"RideLogWriter: compression must be one of {COMPRESSIONS}, got {compression!r}")
        metadata = _check_metadata(metadata)
        self.final_path = pathlib.Path(path)
        self.path = partial_path(self.final_path)
        self._overwrite = bool(overwrite)
        if not overwrite:
            check_new_log(self.final_path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LogError(path=self.path.parent, problem=f"cannot create the log's folder: {exc.strerror or exc}") from None
        codec = {"none": None, "lz4": foxglove.mcap.MCAPCompression.Lz4, "zstd": foxglove.mcap.MCAPCompression.Zstd}
        options = foxglove.mcap.MCAPWriteOptions(compression=codec[compression], profile=fmt.PROFILE, chunk_size=None)
        self._sdk = foxglove
        self._ctx = foxglove.Context()
        self._reports = _SdkReports()
        logging.getLogger("foxglove").addHandler(self._reports)
        try:
            self._mcap = foxglove.open_mcap(str(self.path), allow_overwrite=bool(overwrite), context=self._ctx,
                                            writer_options=options)
        except Exception as exc:  # noqa: BLE001 -- the SDK reports OS errors as its own exception types
            logging.getLogger("foxglove").removeHandler(self._reports)
            raise LogError(path=self.path, problem=f"cannot open for writing ({exc})") from None
        self._closed = False
        self._failed: str | None = None
        self._begun = False
        self._next_flush_ns = self._flush_ns
        self._block_samples = int(block_samples)
        self._telemetry: list[_Telemetry] = []
        self._topics: set[str] = set()
        self._next_id = 1                       # the MCAP channel id the SDK gives the next channel it first logs
        self._new_channels: dict[int, str] = {}  # ids first logged in the current chunk -> table entries
        self._foxglove: dict[str, _Out] = {}
        self._t_last_ns = 0                      # the latest sample time handed over
        self._tf: tuple | None = None            # (body names, template message, per-body fields)
        self._next_pose_ns = 0
        self._scene_set = False
        self._whole_bytes = 0  # the file up to here holds whole records only (as of the last chunk's end)
        self._guard(self._mcap.write_metadata, fmt.FORMAT_RECORD, {
            "format_version": str(fmt.FORMAT_VERSION),
            "flush_period_s": repr(float(flush_period_s)),
            "block_samples": str(self._block_samples),
            "sample_rate_hz": repr(float(sample_rate_hz)),
            "pose_rate_hz": repr(float(pose_rate_hz)),
            "compression": compression,
        })
        for name, record in metadata.items():
            if record:
                self._guard(self._mcap.write_metadata, name, dict(record))

    # -- context manager ---------------------------------------------------------------
    def __enter__(self) -> "RideLogWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        """Closes with "finished" (or "interrupted"/"failed" on an exception) at the latest sample
        time handed over; steps 0 (not known here). A ride closes with its own Completion."""
        t_end = self._t_last_ns * 1e-9
        if exc_type is None:
            self.close(fmt.Completion(fmt.FINISHED, t_end, 0))
        else:
            outcome = fmt.INTERRUPTED if issubclass(exc_type, KeyboardInterrupt) else fmt.FAILED
            self.close(fmt.Completion(outcome, t_end, 0, f"{exc_type.__name__}: {exc}"))

    # -- channels ------------------------------------------------------------------------
    def _output(self, topic: str, schema_name: str, schema_data: bytes, metadata: dict[str, str]) -> _Out:
        schema = self._sdk.Schema(name=schema_name, encoding="protobuf", data=schema_data)
        channel = self._sdk.Channel(topic, schema=schema, message_encoding="protobuf", context=self._ctx,
                                    metadata=metadata)
        return _Out(channel, topic, schema_name, metadata)

    def _first_log(self, out: _Out) -> None:
        """Note the MCAP id the SDK gives a channel with its first message: 1, 2, ... in
        first-message order (tests/log/test_log_format.py checks the table against the file)."""
        out.id = self._next_id
        self._next_id += 1
        self._new_channels[out.id] = fmt.channel_table_entry(out.topic, out.schema, "protobuf", out.metadata)

    def _log(self, out: _Out, data: bytes, t_ns: int) -> None:
        if not out.id:
            self._first_log(out)
        self._guard(out.channel.log, data, log_time=t_ns)
        if self._reports.messages:
            self._fail(RuntimeError(self._reports.messages[0]))

    def add_channel(self, topic: str, field_names: Sequence[str], *, sample_rate_hz: float | None = None,
                    change_fields: Sequence[str] = (), schema_stem: str | None = None, window_steps: int = 1,
                    summed_fields: Sequence[str] = ()) -> int:
        """Register a telemetry channel: `topic` (Block messages, every sample) and `topic/samples`
        (one message per sample at sample_rate_hz, plus every sample where a change_fields value
        changes: valve flags that toggle for milliseconds; the ride passes its damper's, the fields
        forksim.metrics.events.VALVE_FLAG_FIELDS names, and the viewers show as state transitions
        only the fields the channel metadata lists here). schema_stem names the message types
        (default: from the topic). window_steps > 1: each sample the caller writes covers that many
        steps, `summed_fields` summed over them (recorded in the channel metadata, for readers).
        Returns the handle for write_block()."""
        self._check_open()
        if not isinstance(topic, str) or not topic:
            raise LogError(f"channel topic must be a non-empty string, got {topic!r}")
        reserved = (fmt.TF_TOPIC, fmt.SCENE_TOPIC, fmt.EVENTS_TOPIC)
        if topic in self._topics or topic in reserved or topic.endswith(fmt.SAMPLES_SUFFIX):
            raise LogError(f"channel '{topic}': topic already in use or reserved")
        names = tuple(field_names)
        block_type, sample_type = channel_types(topic, names, schema_stem)
        period_ns = self._sample_period_ns if sample_rate_hz is None else _rate_period_ns(
            f"channel '{topic}': sample_rate_hz", sample_rate_hz)
        unknown = sorted(set(change_fields) - set(names))
        if unknown:
            raise LogError(f"channel '{topic}': change_fields {unknown} are not among its fields")
        if isinstance(window_steps, bool) or not isinstance(window_steps, (int, np.integer)) or window_steps < 1:
            raise LogError(f"channel '{topic}': window_steps must be an integer >= 1, got {window_steps!r}")
        unknown = sorted(set(summed_fields) - set(names))
        if unknown:
            raise LogError(f"channel '{topic}': summed_fields {unknown} are not among its fields")
        fields_json = json.dumps(list(names))
        block_meta = {fmt.LAYOUT_KEY: "block", fmt.FIELDS_KEY: fields_json}
        if window_steps > 1:
            block_meta[fmt.WINDOW_KEY] = str(int(window_steps))
            block_meta[fmt.SUMS_KEY] = json.dumps(list(summed_fields))
        sample_meta = {fmt.LAYOUT_KEY: "sample", fmt.FIELDS_KEY: fields_json, fmt.SOURCE_KEY: topic,
                       fmt.RATE_KEY: repr(1e9 / period_ns), fmt.CHANGES_KEY: json.dumps(list(change_fields))}
        block = self._output(topic, block_type.name, block_type.data, block_meta)
        sample = self._output(topic + fmt.SAMPLES_SUFFIX, sample_type.name, sample_type.data, sample_meta)
        flag_cols = np.asarray([names.index(f) for f in change_fields], dtype=np.intp)
        self._topics.add(topic)
        self._telemetry.append(_Telemetry(topic, len(names), block, sample, period_ns, flag_cols,
                                          self._block_samples))
        return len(self._telemetry) - 1

    def _foxglove_output(self, topic: str, cls) -> _Out:
        """The output of a Foxglove-typed topic (/tf, /scene, /events), made on first use."""
        out = self._foxglove.get(topic)
        if out is None:
            name = cls.DESCRIPTOR.full_name
            out = self._foxglove[topic] = self._output(topic, name, foxglove_schema(name), {fmt.LAYOUT_KEY: "foxglove"})
        return out

    # -- what the first chunk holds ------------------------------------------------------
    def set_scene(self, scene: Scene) -> None:
        """Log the static scene (bodies' shapes, terrain mesh) once, at t = 0 (before begin())."""
        self._check_open()
        if self._scene_set:
            raise LogError("set_scene: the scene is already written (once per log)")
        if not isinstance(scene, Scene):
            raise LogError(f"set_scene: needs a forksim.log.scene.Scene, got {type(scene).__name__}")
        data = scene_update(scene).SerializeToString()
        self._log(self._foxglove_output(fmt.SCENE_TOPIC, SceneUpdate), data, 0)
        self._scene_set = True

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """An MCAP attachment at t = 0 (the model, the terrain profile); its CRC is checked on read."""
        self._check_open()
        self._guard(self._mcap.attach, log_time=0, create_time=0, name=name, media_type=media_type, data=bytes(data))

    def begin(self) -> None:
        """End the first chunk: every channel's schema and channel record (each Block channel logs
        an empty Block at t = 0), the scene and what was logged so far reach the file before the
        ride's first step."""
        self._check_open()
        if self._begun:
            raise LogError("begin: called twice")
        for ch in self._telemetry:
            self._log(ch.block, b"", 0)
        self._begun = True
        self._end_chunk()

    # -- telemetry -----------------------------------------------------------------------
    def write_block(self, handle: int, t_ns, values) -> None:
        """Log rows of a channel: t_ns (m,) increasing ints, values (m, k) float64 in field order.
        They go into the Block of the current chunk and, decimated, into `<topic>/samples`."""
        self._check_open()
        ch = self._telemetry[handle]
        t = np.ascontiguousarray(t_ns, dtype=np.int64).reshape(-1)
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (t.size, ch.k):
            raise LogError(f"channel '{ch.topic}': write_block needs values of shape ({t.size}, {ch.k}), got {v.shape}")
        if t.size == 0:
            return
        bits = v.view(np.uint64)
        self._t_last_ns = max(self._t_last_ns, int(t[-1]))
        for i, j in self._chunk_runs(t):
            a = i
            while a < j:  # into the pending Block; a full one is logged at once
                a += ch.enc.append(t[a:j], bits[a:j])
                if ch.enc.n == ch.enc.capacity:
                    self._log_block(ch)
            self._log_samples(ch, t[i:j], bits[i:j])

    @staticmethod
    def _sample_rows(ch: _Telemetry, t: np.ndarray, bits: np.ndarray) -> np.ndarray:
        """Which rows get a viewer copy: the first row of each sample period, and every row whose
        change fields differ from the row before it."""
        period = ch.period_ns
        first, last = int(t[0]) // period, int(t[-1]) // period
        starts = np.arange(max(first, ch.last_bin + 1), last + 1, dtype=np.int64) * period
        at = np.searchsorted(t, starts, side="left")  # the first row at or after each period's start
        ch.last_bin = last
        if not ch.flag_cols.size:
            return np.unique(at) if at.size > 1 and (at[1:] == at[:-1]).any() else at
        keep = np.zeros(t.size, dtype=bool)
        keep[at] = True
        flags = bits[:, ch.flag_cols]
        keep[1:] |= (flags[1:] != flags[:-1]).any(axis=1)
        if ch.last_flags is not None:
            keep[0] |= bool((flags[0] != ch.last_flags).any())
        ch.last_flags = flags[-1].copy()
        return np.flatnonzero(keep)

    def _log_samples(self, ch: _Telemetry, t: np.ndarray, bits: np.ndarray) -> None:
        """The rows' viewer copies on `<topic>/samples` (see _sample_rows)."""
        at = self._sample_rows(ch, t, bits)
        if at.size == 0:
            return
        times = t[at]
        payload = ch.enc.samples(times, bits[at])
        if not ch.sample.id:
            self._first_log(ch.sample)
        size = ch.enc.sample_bytes
        log = ch.sample.channel.log
        try:
            for ti, data in zip(times.tolist(), [payload[a:a + size] for a in range(0, len(payload), size)]):
                log(data, log_time=ti)
        except Exception as exc:  # noqa: BLE001 -- the SDK's own exception types
            self._fail(exc)
        if self._reports.messages:
            self._fail(RuntimeError(self._reports.messages[0]))

    def _log_block(self, ch: _Telemetry) -> None:
        """The channel's pending rows as one Block message, stamped with its first sample's time."""
        t0 = ch.enc.t0_ns
        self._log(ch.block, ch.enc.take_block(), t0)

    def _emit_blocks(self) -> None:
        for ch in self._telemetry:
            if ch.enc.n:
                self._log_block(ch)

    # -- poses and events ----------------------------------------------------------------
    def write_poses(self, t_ns, body_names: Sequence[str], pos, quat_wxyz) -> None:
        """World poses of bodies as foxglove.FrameTransforms on /tf (frames "body/<name>", parent
        "world"), at most pose_rate_hz: t_ns (m,) increasing, pos (m, n, 3) [m], quat_wxyz (m, n, 4)
        as MuJoCo's xquat. Poses closer than a pose period to the last one written are skipped."""
        self._check_open()
        t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
        names = tuple(body_names)
        pos = np.asarray(pos, dtype=np.float64)
        quat = np.asarray(quat_wxyz, dtype=np.float64)
        if pos.shape != (t.size, len(names), 3) or quat.shape != (t.size, len(names), 4):
            raise LogError(f"write_poses: needs pos ({t.size}, {len(names)}, 3) and quat ({t.size}, {len(names)}, 4), "
                           f"got {pos.shape} and {quat.shape}")
        if self._tf is None:
            self._tf = self._tf_template(names)
        elif self._tf[0] != names:
            raise LogError(f"write_poses: the bodies changed from {self._tf[0]} to {names}")
        _, template, parts = self._tf
        out = self._foxglove_output(fmt.TF_TOPIC, FrameTransforms)
        period = self._pose_period_ns
        keep = []
        for k, ti in enumerate(t.tolist()):
            if ti >= self._next_pose_ns:
                keep.append(k)
                self._next_pose_ns = (ti // period + 1) * period
        if not keep:
            return
        times = t[keep].tolist()
        for ti, p_rows, q_rows in zip(times, pos[keep].tolist(), quat[keep].tolist()):
            self._ensure_chunk(ti)
            sec, nanos = divmod(ti, 1_000_000_000)
            for (stamp, tr, rot), p, q in zip(parts, p_rows, q_rows):
                stamp.seconds, stamp.nanos = sec, nanos
                tr.x, tr.y, tr.z = p
                rot.w, rot.x, rot.y, rot.z = q
            self._log(out, template.SerializeToString(), ti)

    @staticmethod
    def _tf_template(names: tuple[str, ...]):
        """One FrameTransforms message reused for every pose (its values are overwritten)."""
        template = FrameTransforms()
        for name in names:
            tf = template.transforms.add(parent_frame_id=fmt.WORLD_FRAME, child_frame_id=fmt.body_frame(name))
            tf.rotation.w = 1.0
        return names, template, [(tf.timestamp, tf.translation, tf.rotation) for tf in template.transforms]

    def event(self, t_ns: int, kind: str, message: str, severity: str = "info") -> None:
        """A discrete event as foxglove.Log on /events (name = kind; severity sets the level)."""
        self.events([(t_ns, kind, message, severity)])

    def events(self, items: Sequence[tuple[int, str, str, str]]) -> None:
        """Many event() calls: (t_ns, kind, message, severity), in time order."""
        self._check_open()
        if not items:
            return
        times = [int(i[0]) for i in items]
        if any(b < a for a, b in zip(times, times[1:])):
            raise LogError("events: times must be in order")
        out = self._foxglove_output(fmt.EVENTS_TOPIC, Log)
        for ti, (_, kind, message, severity) in zip(times, items):
            self._ensure_chunk(ti)
            sec, nanos = divmod(ti, 1_000_000_000)
            msg = Log(level=level_of(severity), message=str(message), name=str(kind))
            msg.timestamp.seconds, msg.timestamp.nanos = sec, nanos
            self._log(out, msg.SerializeToString(), ti)

    # -- chunks --------------------------------------------------------------------------
    def commit(self, t_ns: int) -> None:
        """Everything before t_ns has been handed over: if t_ns has reached the end of the current
        flush period, end the chunk now (its bytes reach the OS). Rows handed over later go into
        later chunks whatever their time."""
        self._check_open()
        if t_ns >= self._next_flush_ns:
            self._end_chunk()
            self._next_flush_ns = (int(t_ns) // self._flush_ns + 1) * self._flush_ns

    def _ensure_chunk(self, t_ns: int) -> None:
        if t_ns >= self._next_flush_ns:
            self.commit(t_ns)

    def _chunk_runs(self, t: np.ndarray):
        """(i, j) runs of the ascending times t within one flush period, the chunk ended between."""
        i = 0
        while i < t.size:
            self._ensure_chunk(int(t[i]))
            j = i + int(np.searchsorted(t[i:], self._next_flush_ns, side="left"))
            yield i, j
            i = j

    def _end_chunk(self) -> None:
        """The pending Blocks, then the chunk to the file, then the channels it introduced; notes
        how much of the file is whole."""
        self._emit_blocks()
        self._guard(self._mcap.flush)
        if self._new_channels:
            entries, self._new_channels = self._new_channels, {}
            self._guard(self._mcap.write_metadata, fmt.CHANNELS_RECORD, {str(k): v for k, v in entries.items()})
            self._guard(self._mcap.flush)
        self._whole_bytes = os.stat(self.path).st_size

    def flush(self) -> None:
        """End the current chunk now (its bytes reach the OS)."""
        self._check_open()
        self._end_chunk()

    # -- errors and closing ----------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise LogError(path=self.path, problem="the log writer is closed")
        if self._failed is not None:
            raise LogError(path=self.path, problem=f"cannot write the log ({self._failed})")

    def _fail(self, exc: Exception) -> None:
        self._failed = str(exc) or type(exc).__name__
        raise LogError(path=self.path, problem=f"cannot write the log ({self._failed})") from None

    def _guard(self, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 -- the SDK reports I/O errors as RuntimeError
            self._fail(exc)

    def close(self, completion: fmt.Completion) -> pathlib.Path:
        """Write the pending rows, the completion marker, the index and footer; if the ride ran as
        configured (completion.complete) rename the file to its final path. Returns where the log
        is. Safe to call twice; after a write error it closes what it can and raises LogError."""
        if self._closed:
            return self.path
        self._closed = True
        if not isinstance(completion, fmt.Completion):
            raise LogError(f"close: needs a forksim.log.format.Completion, got {type(completion).__name__}")
        try:
            if self._failed is None:
                self._end_chunk()
                self._guard(self._mcap.write_metadata, fmt.COMPLETION_RECORD, completion.record())
        except LogError:
            pass  # a write failed: _failed says why
        finally:
            try:
                self._mcap.close()
            except Exception as exc:  # noqa: BLE001
                if self._failed is None:
                    self._failed = str(exc)
            finally:
                logging.getLogger("foxglove").removeHandler(self._reports)
        if self._failed is not None:
            # After a failed write the SDK's close may have finished the open chunk over a message it
            # could not write whole: cut the file back to its last whole chunk, as a killed writer
            # leaves it (`forksim recover` salvages it).
            try:
                os.truncate(self.path, self._whole_bytes)
            except OSError:
                pass
            raise LogError(path=self.path, problem=f"cannot write the log ({self._failed})")
        if completion.complete:
            self._rename()
        return self.path

    def _rename(self) -> None:
        """partial -> final, never replacing a file that appeared meanwhile (unless overwrite)."""
        src, dst = self.path, self.final_path
        try:
            if self._overwrite:
                os.replace(src, dst)
            else:
                os.link(src, dst)  # fails if dst exists: no clobbering
                os.unlink(src)
        except FileExistsError:
            raise LogError(path=dst, problem=f"appeared while the ride ran; its log stays at {src}") from None
        except OSError as exc:
            if self._overwrite or dst.exists():
                raise LogError(path=src, problem=f"cannot rename to {dst}: {exc.strerror or exc}") from None
            os.replace(src, dst)  # a file system without hard links
        self.path = dst
