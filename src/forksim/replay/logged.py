"""What `forksim replay` computes from a log: the ride summary again, how the ride ended, and a
re-simulation check.

The summary is recomputed by the same function the ride uses
(`forksim.metrics.summary.summarize(telemetry, config_dict)`) over the logged channels and the
configuration stored in the log's metadata, so it equals what the ride printed; `ending` adds how
the ride ended from the log's completion marker ("incomplete" without one: its writer was killed).
`verify` re-runs the ride from the specs the log stores (the course's TerrainSpec, the damper's
parameter table, the ride configuration; never the original files, which may have moved or
changed) and compares its telemetry with the log's, channel by channel, bit for bit; a log that
ends early (interrupted, diverged, recovered) is compared over the prefix it holds.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from forksim.errors import LogError, SimulationDiverged
from forksim.log import format as fmt
from forksim.log.reader import CONFIG_RECORD, RideLog
from forksim.log.recover import salvage_problems


def ride_config(log: RideLog) -> dict:
    """The ride configuration dict stored in the log; LogError if the log has none."""
    cfg = log.config()
    if cfg is None:
        raise LogError(f"{log.path}: no ride configuration in its metadata (record '{CONFIG_RECORD}'); "
                       "was it written by `forksim ride`?")
    return cfg


def telemetry(log: RideLog) -> dict[str, dict[str, np.ndarray]]:
    """The logged channels in the ride's telemetry layout ({topic: {field: array, 't_s': ...}})."""
    return {topic: dict(ch) for topic, ch in log.channels.items()}


def ending(log: RideLog) -> dict:
    """How the ride ended (outcome, ended_at_s, end_cause), from the log's completion marker; a log
    `forksim recover` salvaged with losses (a corrupt chunk skipped, a damaged record copied) is
    incomplete whatever its input's marker said: its telemetry or configuration is not the ride's
    (a skipped attachment alone is not: lost_attachments says it)."""
    problems = _telemetry_losses(log)
    if log.completion is not None and not problems:
        return log.completion.summary_fields()
    if log.completion is not None:
        source = log.recovered.get("source", "?")
        return {"outcome": fmt.INCOMPLETE, "ended_at_s": log.completion.t_end_s,
                "end_cause": f"salvaged by forksim recover from {source} (ride {log.completion.outcome}): "
                             + ", ".join(problems)}
    t_end = max((float(ch["t_s"][-1]) for ch in log.channels.values() if ch["t_s"].size), default=0.0)
    cause = "no completion marker: its writer was killed before closing the log"
    if log.recovered is not None:
        cause += f" (salvaged by forksim recover from {log.recovered.get('source', '?')})"
    return {"outcome": fmt.INCOMPLETE, "ended_at_s": t_end, "end_cause": cause}


def complete(log: RideLog) -> bool:
    """Whether the logged ride ran as configured (finished, or stopped at the end of its course)."""
    return log.completion is not None and log.completion.complete and not _telemetry_losses(log)


def _telemetry_losses(log: RideLog) -> list[str]:
    return salvage_problems(log.recovered, attachments=False) if log.recovered is not None else []


def summary(log: RideLog) -> dict:
    """The ride summary recomputed from the log alone, with how the ride ended."""
    from forksim.metrics.summary import summarize

    config = ride_config(log)
    try:
        out = summarize(telemetry(log), config)
    except KeyError as exc:  # e.g. a recovered log that ends before a channel's first chunk
        raise LogError(f"{log.path}: cannot recompute the ride summary: no {exc} in the log "
                       f"(channels: {', '.join(sorted(log.channels)) or 'none'})") from None
    return {**out, **ending(log)}


def _finite(value):
    """JSON-safe: non-finite floats become None, numpy scalars Python numbers, recursively."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def strict_json(obj) -> str:
    """obj as strict JSON (RFC 8259: no NaN or Infinity; those become null)."""
    return json.dumps(_finite(obj), indent=2, allow_nan=False)


@dataclass(frozen=True)
class ChannelCheck:
    """Whether one channel (or the ride's ending, or a stored spec) of a re-simulation matches the log."""

    topic: str
    identical: bool
    detail: str

    def line(self) -> str:
        return f"{self.topic:<16} {'identical' if self.identical else 'DIFFERS'}  {self.detail}"


def _time_ns(ch: dict) -> np.ndarray | None:
    if "t_ns" in ch:
        return np.asarray(ch["t_ns"], dtype=np.int64)
    if "t_s" in ch:  # the ride may carry seconds only: compare on the integer-ns grid the log uses
        return np.round(np.asarray(ch["t_s"], dtype=np.float64) * 1e9).astype(np.int64)
    return None


def compare_channel(topic: str, logged: dict, rerun: dict, *, prefix: bool = False) -> ChannelCheck:
    """Compare one channel's fields exactly (NaN equals NaN); times on the integer-ns grid. With
    prefix, the log may hold fewer samples than the re-run (a log cut short, or one a salvage left
    a gap in): the re-run's samples at the logged times are compared."""
    fields = sorted(set(logged) - {"t_s", "t_ns"})
    other = sorted(set(rerun) - {"t_s", "t_ns"})
    if fields != other:
        only_log = sorted(set(fields) - set(other))
        only_run = sorted(set(other) - set(fields))
        return ChannelCheck(topic, False, f"fields differ: only in log {only_log}, only in re-run {only_run}")
    t_log, t_run = _time_ns(logged), _time_ns(rerun)
    n = t_log.size if t_log is not None else len(np.asarray(logged[fields[0]])) if fields else 0
    held = ""
    if prefix and t_run is not None and t_run.size >= n:
        if t_log is not None and n and not np.array_equal(t_log, t_run[:n]):
            at = np.minimum(np.searchsorted(t_run, t_log), t_run.size - 1)   # the logged times among the re-run's
            if np.array_equal(t_run[at], t_log):
                held = f" (the log's {n} of the re-run's {at[-1] + 1} to its last: a gap a salvage left)"
                rerun = {k: np.asarray(v)[at] for k, v in rerun.items()}
                t_run = t_run[at]
        else:
            rerun = {k: np.asarray(v)[:n] for k, v in rerun.items()}
            t_run = t_run[:n]
    if t_run is not None and t_log is not None and not np.array_equal(t_log, t_run):
        return ChannelCheck(topic, False, f"sample times differ ({t_log.size} logged, {t_run.size} re-run)")
    for f in fields:
        a = np.asarray(logged[f], dtype=np.float64)
        b = np.asarray(rerun[f], dtype=np.float64)
        if a.shape != b.shape:
            return ChannelCheck(topic, False, f"'{f}': {a.size} samples logged, {b.size} re-run")
        if not np.array_equal(a, b, equal_nan=True):
            bad = np.flatnonzero(~((a == b) | (np.isnan(a) & np.isnan(b))))
            i = int(bad[0])
            # by time first: the channels start at different samples (a step's row, its accelerations)
            at = f"t = {t_log[i] * 1e-9:.4f} s (the channel's sample {i})" if t_log is not None else f"sample {i}"
            return ChannelCheck(topic, False, f"'{f}' first differs at {at}: logged {float(a[i])!r}, "
                                              f"re-run {float(b[i])!r}; {bad.size} samples differ")
    return ChannelCheck(topic, True, f"{len(fields)} fields x {n} samples" + (held or (" (the log's prefix)" if prefix else "")))


def compare(log_channels: dict, rerun_channels: dict, *, prefix: bool = False) -> list[ChannelCheck]:
    """Channel-by-channel comparison over the union of topics."""
    checks = []
    for topic in sorted(set(log_channels) | set(rerun_channels)):
        if topic not in rerun_channels:
            checks.append(ChannelCheck(topic, False, "in the log but not produced by the re-run"))
        elif topic not in log_channels:
            checks.append(ChannelCheck(topic, False, "produced by the re-run but not in the log"))
        else:
            checks.append(compare_channel(topic, log_channels[topic], rerun_channels[topic], prefix=prefix))
    return checks


def rerun_config(log: RideLog, *, steps: int | None = None):
    """The RideConfig that re-simulates the log, from the specs it stores: the course's TerrainSpec
    and the damper's parameter table replace the preset or file names the ride was given.
    steps: ride only that many steps (a log's prefix)."""
    from forksim.bike.config import RideConfig
    from forksim.errors import ForksimError
    from forksim.terrain import parse_spec

    cfg = dict(ride_config(log))
    terrain = log.record_json("terrain")
    damper = log.record_json("damper")
    if terrain is None or "spec" not in terrain or damper is None or "params" not in damper:
        raise LogError(f"{log.path}: no stored terrain spec or damper params (metadata 'terrain', 'damper'); "
                       "cannot re-simulate it from the log alone")
    try:
        cfg["terrain"] = parse_spec(terrain["spec"], source=f"{log.path}: metadata 'terrain'")
        cfg["params"] = damper["params"] or None
        if steps is not None:
            cfg["duration_s"] = max(steps, 1) * float(cfg["dt_s"])
        return RideConfig.from_dict(cfg)
    except ForksimError as exc:
        raise LogError(f"{log.path}: its stored configuration does not build a ride: {exc}") from None


def _steps_held(log: RideLog, dt_s: float) -> int:
    """The steps a log without a marker shows the ride took: its channels' time spans in steps
    (each channel's first sample is the ride's first step's), not their sample counts, which a gap
    recover left inside (a skipped chunk the ride went through) would cut short."""
    spans = [int(round((ch["t_ns"][-1] - ch["t_ns"][0]) * 1e-9 / dt_s)) + 1
             for ch in log.channels.values() if ch["t_ns"].size]
    return max(spans, default=0)


def _spec_checks(log: RideLog, metadata: dict) -> list[ChannelCheck]:
    """The re-run's physics records (damper, spring, tyre, model hash) against the logged ones, key
    by key of the logged record (a key only the re-run has is one an older forksim did not write)."""
    out = []
    for name in ("damper", "spring", "tire", "model"):
        logged, rerun = log.metadata.get(name), metadata.get(name)
        if logged is None or rerun is None:
            continue
        keys = sorted(k for k in logged if logged[k] != rerun.get(k))
        detail = "same" if not keys else f"differs in {', '.join(keys)}"
        if "source_sha256" in keys:
            cls = json.loads(logged["class"]) if "class" in logged else "the damper"
            detail += f" (the file defining {cls} changed since the ride)"
        out.append(ChannelCheck(f"[{name}]", not keys, detail))
    return out


#: Where the versions `--verify` was tested with are pinned (a file of the source repository).
TESTED_VERSIONS_FILE = "constraints.txt"


def version_changes(log: RideLog, metadata: dict) -> str:
    """The libraries whose version differs between the logged ride and the re-run ('' if none).
    Informational: other versions may still give bit-identical channels, but when a channel
    differs this is the first suspect (MuJoCo's and numpy's floating-point paths change between
    releases)."""
    logged, now = log.metadata.get("versions") or {}, metadata.get("versions") or {}
    return ", ".join(f"{k} {logged[k]} (now {now.get(k, 'absent')})"
                     for k in sorted(logged) if logged[k] != now.get(k))


def as_logged(log: RideLog, channels: dict) -> dict:
    """A ride's telemetry as `log` holds it: /energy in the log's windows of steps when the log's
    channel says so (forksim.bike.telemetry.energy_windows, what the ride's log pump writes)."""
    meta = log.channel_metadata.get("/energy", {})
    steps = int(meta.get(fmt.WINDOW_KEY, "1"))
    if steps <= 1 or "/energy" not in channels:
        return channels
    from forksim.bike import kernel as kn
    from forksim.bike.telemetry import energy_windows

    en = channels["/energy"]
    if json.loads(meta.get(fmt.SUMS_KEY, "[]")) != list(kn.ENERGY_WORK_FIELDS) or \
            any(f not in en for f in kn.ENERGY_FIELDS):
        return channels          # another layout: compare reports how the channels differ
    rows = np.column_stack([np.asarray(en[f], dtype=np.float64) for f in kn.ENERGY_FIELDS])
    t_ns, windows = energy_windows(_time_ns(en), rows, 0, steps)
    out = {f: windows[:, i] for i, f in enumerate(kn.ENERGY_FIELDS)}
    out["t_ns"], out["t_s"] = t_ns, t_ns * 1e-9
    return {**channels, "/energy": out}


def verify(log: RideLog, *, progress: bool = True) -> list[ChannelCheck]:
    """Re-simulate the ride from the specs in the log and compare: the physics records, each
    telemetry channel (over the log's prefix when the ride did not run as configured), and how
    the ride ended."""
    from forksim.bike.ride import run_ride

    whole = complete(log)
    # as many steps as the ride did: all of them for a whole ride or a diverged one (which must
    # diverge again), as its marker says for another (a gap a salvage left is not the ride's end),
    # as many as the log's samples span without a marker (its writer was killed)
    if whole or (log.completion is not None and log.completion.outcome == fmt.DIVERGED):
        steps = None
    elif log.completion is not None:
        steps = log.completion.steps
    else:
        steps = _steps_held(log, float(ride_config(log)["dt_s"]))
    config = rerun_config(log, steps=steps)
    metadata, ended = {}, None
    try:
        result = run_ride(config, log_path=None, progress=progress)
        channels, metadata = result.telemetry, result.metadata
        ended = fmt.Completion(fmt.FINISHED, config.n_steps * config.dt_s, config.n_steps)
    except SimulationDiverged as exc:
        channels = getattr(exc, "telemetry", {}) or {}
        ended = fmt.Completion(fmt.DIVERGED, exc.time_s, 0, exc.cause)
    checks = _spec_checks(log, metadata)
    changed = version_changes(log, metadata) if metadata else ""
    checks.append(ChannelCheck("[versions]", True, f"logged with {changed}" if changed else "same as logged"))
    checks += compare(log.channels, as_logged(log, channels), prefix=not whole)
    if log.completion is not None and log.completion.outcome in (fmt.FINISHED, fmt.DIVERGED):
        same = (ended.outcome == log.completion.outcome and
                math.isclose(ended.t_end_s, log.completion.t_end_s, abs_tol=1e-9) and
                (ended.outcome != fmt.DIVERGED or ended.cause == log.completion.cause))
        checks.append(ChannelCheck("[ending]", same, f"logged {log.completion.line()}; re-run {ended.line()}"))
    return checks
