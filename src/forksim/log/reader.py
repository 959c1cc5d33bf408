"""forksim.log.read(path) -> RideLog: a ride's log (format version 2) back as numpy arrays.

Full-rate telemetry comes from each channel's Block messages (the decimated `<topic>/samples`
copies for viewers are skipped); poses from `/tf`; events from `/events`; the configuration from
the metadata records; how the ride ended from the completion marker (`RideLog.completion`, None
for a log whose writer was killed and that `forksim recover` salvaged). Every CRC is checked:
the chunks', the attachments', the data section's and the summary section's. Any problem with the file is one LogError line naming the file: missing, not
MCAP, truncated (with the `forksim recover` hint), another format version, corrupt.
"""

from __future__ import annotations

import errno
import json
import pathlib
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from forksim.errors import LogError
from forksim.log import format as fmt
from forksim.log.events import Event

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
#: MCAP metadata record holding the ride configuration, written by the ride: one key per
#: RideConfig field, each value that field's JSON (forksim.bike.metadata.ride_metadata).
CONFIG_RECORD = "ride_config"
_RECORD_HEADER = 9  # opcode (1) + length (8)
#: Records that may appear more than once; the reader merges their keys.
_MERGED_RECORDS = (fmt.CHANNELS_RECORD,)


@dataclass(frozen=True)
class Poses:
    """Logged body poses: times (m,), MuJoCo body names (n,) and their frame ids ("body/<name>"),
    positions (m, n, 3), quaternions wxyz (m, n, 4)."""

    t_ns: np.ndarray
    t_s: np.ndarray
    body_names: tuple[str, ...]
    frame_ids: tuple[str, ...]
    pos: np.ndarray
    quat_wxyz: np.ndarray


@dataclass(frozen=True)
class RideLog:
    """One ride's log. channels[topic][field] are float64 arrays; every channel also has t_s (and t_ns)."""

    path: pathlib.Path
    metadata: dict[str, dict[str, str]]
    channels: dict[str, dict[str, np.ndarray]]
    events: list[Event]
    poses: Poses | None = None
    attachments: dict[str, bytes] = field(default_factory=dict)
    completion: fmt.Completion | None = None
    #: Each block channel's metadata (forksim.log.format's keys: fields, window_steps, ...).
    channel_metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    def config(self) -> dict | None:
        """The ride configuration (RideConfig.to_dict()) from metadata record 'ride_config', or None."""
        return self.record_json(CONFIG_RECORD)

    def record_json(self, name: str) -> dict | None:
        """A metadata record whose values are JSON, decoded; None if the log has no such record."""
        rec = self.metadata.get(name)
        if rec is None:
            return None
        out = {}
        for key, text in rec.items():
            try:
                out[key] = json.loads(text)
            except json.JSONDecodeError as exc:
                raise LogError(path=self.path, problem=f"metadata '{name}' key '{key}' is not valid JSON: {exc}") from None
        return out

    @property
    def recovered(self) -> dict[str, str] | None:
        """What `forksim recover` wrote about this file, or None if it was not recovered."""
        return self.metadata.get(fmt.RECOVERED_RECORD)

    def channel(self, topic: str) -> dict[str, np.ndarray]:
        """One channel's arrays; LogError naming the file and the topics present if it is absent."""
        if topic not in self.channels:
            raise LogError(path=self.path, problem=f"no channel '{topic}' (has: {', '.join(sorted(self.channels)) or 'none'})")
        return self.channels[topic]


def check_mcap_file(path: pathlib.Path) -> None:
    """Raise LogError unless path is a complete MCAP file (magic at both ends, footer present)."""
    try:
        path.stat()
    except OSError as exc:      # a symlink loop is not "no such file"
        if exc.errno == errno.ELOOP:
            raise LogError(path=path, problem="a symlink loop (it links, through other links, to itself)") from None
        raise LogError(path=path, problem="no such file" if exc.errno == errno.ENOENT
                       else f"{path}: cannot read: {exc.strerror or exc}") from None
    if path.is_dir():
        raise LogError(path=path, problem="is a directory, not an MCAP log")
    size = path.stat().st_size
    try:
        with open(path, "rb") as f:
            head = f.read(8)
            if size < 8 or head != MAGIC:
                raise LogError(path=path, problem="not an MCAP file (no MCAP magic at its start)")
            # footer record (opcode 0x02, length 20) + magic = 37 bytes at the end
            if size < 8 + 37:       # too short to hold a header and one record: nothing to salvage
                raise LogError(path=path, problem=f"truncated MCAP ({size} bytes, no footer), too short to hold any "
                               f"of a ride")
            f.seek(size - 37)
            tail = f.read(37)
    except OSError as exc:      # the OS's own error (EIO from /proc/self/mem) names no file
        raise LogError(path=path, problem=f"cannot read: {exc.strerror or exc}") from None
    opcode, length = struct.unpack_from("<BQ", tail, 0)
    if tail[-8:] != MAGIC or opcode != 0x02 or length != 20:
        raise LogError(path=path, problem="truncated MCAP (no footer: its writer did not finish); "
                       f"`forksim recover {path} -o FIXED.mcap` salvages what it holds, if any survives")


def _crc32_of(f, start: int, stop: int) -> int:
    f.seek(start)
    crc, left = 0, stop - start
    while left > 0:
        piece = f.read(min(left, 1 << 20))
        if not piece:
            break
        crc, left = zlib.crc32(piece, crc), left - len(piece)
    return crc


def check_section_crcs(path: pathlib.Path) -> None:
    """Raise LogError unless the CRCs MCAP keeps over its whole data section (in Data End) and its
    summary section (in the footer) match, where the writer stored them (0: none). The chunks'
    and attachments' own CRCs miss the records between them: the configuration and the other
    metadata, the header, the message indexes, and the summary's schemas and channels."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        f.seek(size - 37)
        summary_start, summary_offset_start, summary_crc = struct.unpack("<QQI", f.read(37)[9:29])
        data_end = (summary_start or summary_offset_start or size - 37) - 13
        damaged = None
        if not 8 <= data_end <= size - 50:
            damaged = "its footer points outside the file"
        else:
            f.seek(data_end)
            opcode, length, data_crc = struct.unpack("<BQI", f.read(13))
            if opcode != 0x0F or length != 4:
                damaged = "no Data End record where its footer says the data section ends"
            elif data_crc and _crc32_of(f, 0, data_end) != data_crc:
                damaged = "the CRC of its data section does not match"
            elif summary_crc and summary_start and _crc32_of(f, summary_start, size - 12) != summary_crc:
                damaged = "the CRC of its summary section does not match"
    if damaged:
        raise LogError(path=path, problem=f"corrupt MCAP log ({damaged}); `forksim recover {path} -o FIXED.mcap` "
                       f"keeps every intact chunk")


def attachment_crc_ok(record: bytes) -> bool:
    """Whether a whole Attachment record (opcode and length included) matches its CRC (0: none)."""
    stored = struct.unpack_from("<I", record, len(record) - 4)[0]
    return stored == 0 or zlib.crc32(record[_RECORD_HEADER:-4]) == stored


def merged_metadata(records) -> dict[str, dict[str, str]]:
    """{name: {key: value}} of (name, record) pairs in file order; a repeated name keeps its last
    record, except the channel table, whose records are merged."""
    out: dict[str, dict[str, str]] = {}
    for name, record in records:
        if name in _MERGED_RECORDS and name in out:
            out[name] = {**out[name], **record}
        else:
            out[name] = dict(record)
    return out


def _poses(tf_msgs: list) -> Poses | None:
    if not tf_msgs:
        return None
    frames = tuple(tf.child_frame_id for tf in tf_msgs[0][1].transforms)
    m, n = len(tf_msgs), len(frames)
    t = np.empty(m, dtype=np.int64)
    pos = np.empty((m, n, 3))
    quat = np.empty((m, n, 4))
    for i, (t_ns, msg) in enumerate(tf_msgs):
        t[i] = t_ns
        if len(msg.transforms) != n:
            raise LogError("pose messages change their body list mid-log")
        for j, tf in enumerate(msg.transforms):
            tr, r = tf.translation, tf.rotation
            pos[i, j] = (tr.x, tr.y, tr.z)
            quat[i, j] = (r.w, r.x, r.y, r.z)
    names = tuple(fmt.body_of_frame(f) or f for f in frames)
    return Poses(t_ns=t, t_s=t * 1e-9, body_names=names, frame_ids=frames, pos=pos, quat_wxyz=quat)


def _read_attachments(f, summary, path) -> dict[str, bytes]:
    from mcap.records import Attachment
    from mcap.stream_reader import StreamReader

    out = {}
    for index in summary.attachment_indexes:
        f.seek(index.offset)
        raw = f.read(index.length)
        if len(raw) != index.length or not attachment_crc_ok(raw):
            raise LogError(path=path, problem=f"attachment '{index.name}' is corrupt (its CRC does not match); "
                           f"`forksim recover` keeps the rest of the log")
        record = next(StreamReader(__import__("io").BytesIO(raw), skip_magic=True).records)
        if not isinstance(record, Attachment):
            raise LogError(path=path, problem=f"attachment index '{index.name}' points at a {type(record).__name__}")
        out[record.name] = record.data
    return out


def read(path) -> RideLog:
    """Read a forksim MCAP log into numpy arrays (see RideLog)."""
    from google.protobuf.message import DecodeError
    from mcap.exceptions import McapError
    from mcap.reader import SeekingReader
    from mcap_protobuf.decoder import DecoderFactory

    path = pathlib.Path(path)
    check_mcap_file(path)
    blocks: dict[str, list] = {}
    fields: dict[str, list[str]] = {}
    events: list[Event] = []
    tf_msgs: list = []
    try:
        with open(path, "rb") as f:
            reader = SeekingReader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            if summary is None:
                raise LogError(path=path, problem="MCAP without a summary section; rewrite it with `forksim recover`")
            metadata = merged_metadata((m.name, m.metadata) for m in reader.iter_metadata())
            fmt.check_format(metadata, path)
            attachments = _read_attachments(f, summary, path)
            check_section_crcs(path)   # after the attachments' own CRCs (their error says more), before
            # any schema from the summary is built: a damaged one fails inside protobuf (TypeError)
            channel_metadata = {c.topic: dict(c.metadata) for c in summary.channels.values()
                                if c.metadata.get(fmt.LAYOUT_KEY) == "block"}
            wanted = sorted({c.topic for c in summary.channels.values()
                             if c.metadata.get(fmt.LAYOUT_KEY) == "block"
                             or c.topic in (fmt.EVENTS_TOPIC, fmt.TF_TOPIC)})
            # the decimated <topic>/samples copies repeat the blocks: not decoded
            for _, channel, message, decoded in reader.iter_decoded_messages(topics=wanted, log_time_order=True):
                if channel.metadata.get(fmt.LAYOUT_KEY) == "block":
                    if channel.topic not in blocks:
                        blocks[channel.topic] = []
                        fields[channel.topic] = json.loads(channel.metadata[fmt.FIELDS_KEY])
                    blocks[channel.topic].append(decoded)
                elif channel.topic == fmt.EVENTS_TOPIC:
                    events.append(Event(t_s=message.log_time * 1e-9, kind=decoded.name, message=decoded.message))
                elif channel.topic == fmt.TF_TOPIC:
                    tf_msgs.append((message.log_time, decoded))
    except (McapError, ValueError, struct.error, KeyError, OSError, EOFError, DecodeError, RuntimeError,
            TypeError) as exc:
        # RuntimeError: lz4 reports a damaged frame so; TypeError: protobuf, a damaged schema (in a
        # log without section CRCs, such as mcap's own writer's)
        raise LogError(path=path, problem=f"corrupt MCAP log ({type(exc).__name__}: {exc})") from None
    channels: dict[str, dict[str, np.ndarray]] = {}
    for topic, msgs in blocks.items():
        proto_names = [f.name for f in msgs[0].DESCRIPTOR.fields][1:]  # field 1 is t_ns
        t_ns = np.concatenate([np.asarray(m.t_ns, dtype=np.int64) for m in msgs])
        order = np.argsort(t_ns, kind="stable")
        out: dict[str, np.ndarray] = {}
        for name, proto in zip(fields[topic], proto_names):
            out[name] = np.concatenate([np.asarray(getattr(m, proto), dtype=np.float64) for m in msgs])[order]
        t_ns = t_ns[order]
        out["t_ns"] = t_ns
        out["t_s"] = t_ns * 1e-9
        channels[topic] = out
    events.sort(key=lambda e: e.t_s)
    try:
        poses = _poses(tf_msgs)
    except LogError as exc:
        raise LogError(path=path, problem=exc.problem) from None
    marker = metadata.get(fmt.COMPLETION_RECORD)
    completion = None if marker is None else fmt.Completion.from_record(marker, path)
    return RideLog(path=path, metadata=metadata, channels=channels, events=events, poses=poses,
                   attachments=attachments, completion=completion, channel_metadata=channel_metadata)
