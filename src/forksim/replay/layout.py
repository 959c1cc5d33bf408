"""A Foxglove layout for one ride log (`forksim replay LOG --foxglove-layout PATH`).

Everything the layout names is read from that log: topics, schema names and protobuf field
names from the MCAP summary (channels, their metadata, the schemas' FileDescriptorSets), the
3D panel's frames from the child frames of `/tf`, and the valve states from the damper's logged
ones (forksim.metrics.events.valve_states, by name): its valve flags as state transitions, where
the log copied each of their changes (the channel's `forksim.change_fields`: a 1 ms transition
sampled at 25 Hz would show as none, or as one of the wrong length), a valve's opening in [0, 1]
as a plot (so a linear damper gets neither, the auto-tuning damper its lockout and QR flags, the
lockout damper its blow-off's opening, and a user's damper with a 0/1 field by another name no
state panel: the rule's names are how it gets one).

The file is the layout JSON Foxglove imports (Layouts -> Import from file) and exports: panel
configs by id (`"<PanelType>!<id>"`: `3D`, `Plot`, `StateTransitions`, `RosOut` for the Log
panel), the mosaic tree of splits, and the playback settings. Panel fields follow Foxglove's
own layouts (docs/replay.md cites them).
"""

from __future__ import annotations

import json
import pathlib
from dataclasses import dataclass

from forksim import outputs
from forksim.errors import LogError
from forksim.log.format import (CHANGES_KEY, EVENTS_TOPIC, FIELDS_KEY, LAYOUT_KEY, RATE_KEY, SCENE_TOPIC,
                                SOURCE_KEY, TF_TOPIC)
from forksim.metrics.events import valve_states

FORK_TOPIC = "/fork"
DAMPER_TOPIC = "/damper"
RIDER_ACCEL_TOPIC = "/rider_accel"
#: The fork's plotted fields (the ride's `/fork` channel; compression positive).
FORK_PLOTS = (("travel_m", "Fork travel [m]"), ("rate_m_s", "Shaft velocity [m/s] (compression > 0)"))
#: The MuJoCo body the camera follows: the bike's main frame (models/bike/README.md).
BIKE_BODY = "frame"
#: Chosen: a camera beside and a little above the bike, 6 m out, so the terrain in front shows.
CAMERA = {"distance": 6.0, "perspective": True, "phi": 70.0, "thetaOffset": 60.0,
          "targetOffset": [0.0, 0.0, 0.0], "fovy": 45.0, "near": 0.05, "far": 500.0}
SKY = "#9cc3e6"


@dataclass(frozen=True)
class Channel:
    """One MCAP channel as its summary describes it."""

    topic: str
    schema_name: str
    metadata: dict
    proto_fields: tuple[str, ...]  # top-level protobuf field names, in field-number order


def _message_descriptor(schema_name: str, fds_bytes: bytes):
    from google.protobuf import descriptor_pb2, descriptor_pool

    fds = descriptor_pb2.FileDescriptorSet.FromString(fds_bytes)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # files in dependency order, whatever order the set lists them in
        added = [f for f in pending if all(_in_pool(pool, d) for d in f.dependency)]
        if not added:
            raise LogError(f"schema '{schema_name}': its descriptor set misses {pending[0].dependency}")
        for f in added:
            pool.Add(f)
            pending.remove(f)
    return pool.FindMessageTypeByName(schema_name)


def _in_pool(pool, name: str) -> bool:
    try:
        pool.FindFileByName(name)
        return True
    except KeyError:
        return False


def channels(path) -> dict[str, Channel]:
    """The log's channels by topic, with their schema's top-level protobuf fields (from the summary)."""
    from mcap.reader import make_reader

    path = pathlib.Path(path)
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception as exc:  # noqa: BLE001 -- mcap raises several types for a damaged file
        raise LogError(f"{path}: cannot read the MCAP summary ({type(exc).__name__}: {exc})") from None
    if summary is None:
        raise LogError(f"{path}: no MCAP summary (recover it with `forksim recover`)")
    out = {}
    for ch in summary.channels.values():
        schema = summary.schemas.get(ch.schema_id)
        if schema is None or schema.encoding != "protobuf":
            continue
        desc = _message_descriptor(schema.name, schema.data)
        fields = tuple(f.name for f in sorted(desc.fields, key=lambda f: f.number))
        out[ch.topic] = Channel(ch.topic, schema.name, dict(ch.metadata), fields)
    return out


def field_paths(ch: Channel) -> dict[str, str]:
    """forksim field name -> Foxglove message path for a forksim telemetry channel: the names the
    channel metadata lists, matched in order to the schema's fields after the time field."""
    names = json.loads(ch.metadata.get(FIELDS_KEY, "[]"))
    proto = ch.proto_fields[1:]  # field 1 is the sample time
    if len(names) != len(proto):
        raise LogError(f"channel '{ch.topic}': {len(names)} fields in its metadata but {len(proto)} in its schema")
    return {n: f"{ch.topic}.{p}" for n, p in zip(names, proto)}


def sample_channel(chans: dict[str, Channel], source: str) -> Channel | None:
    """The per-sample viewer copy of a telemetry topic (what Foxglove's plots can draw)."""
    for ch in chans.values():
        if ch.metadata.get(LAYOUT_KEY) == "sample" and ch.metadata.get(SOURCE_KEY) == source:
            return ch
    return None


def bike_frame(child_frames) -> str:
    """The /tf child frame of the bike's main frame ("body/frame" in format 2, "frame" before)."""
    for name in child_frames:
        if name == BIKE_BODY or name.endswith("/" + BIKE_BODY):
            return name
    if not child_frames:
        raise LogError("no child frames in /tf for the 3D panel to follow")
    return child_frames[0]


def _rate(ch: Channel) -> str:
    rate = ch.metadata.get(RATE_KEY)
    return f" ({float(rate):g} Hz)" if rate else ""


def _plot(title: str, series: list[tuple[str, str]]) -> dict:
    return {"foxglovePanelTitle": title,
            "paths": [{"value": p, "label": label, "enabled": True, "timestampMethod": "receiveTime"}
                      for p, label in series],
            "showLegend": True, "legendDisplay": "floating", "showXAxisLabels": True, "showYAxisLabels": True,
            "isSynced": True, "xAxisVal": "timestamp"}


def _column(ids: list[str]):
    """Panels stacked top to bottom in equal heights (a mosaic tree of column splits)."""
    if len(ids) == 1:
        return ids[0]
    return {"direction": "column", "first": ids[0], "second": _column(ids[1:]),
            "splitPercentage": 100.0 / len(ids)}


def foxglove_layout(log, chans: dict[str, Channel] | None = None) -> dict:
    """The layout dict for a RideLog (`chans` from channels(log.path) if not given)."""
    chans = channels(log.path) if chans is None else chans
    config: dict[str, dict] = {}
    right: list[str] = []
    if SCENE_TOPIC not in chans or TF_TOPIC not in chans:
        raise LogError(f"{log.path}: no {SCENE_TOPIC} or {TF_TOPIC} channel for the 3D panel")
    children = list(log.poses.frame_ids) if log.poses is not None else []
    follow = bike_frame(children)
    config["3D!ride"] = {
        "foxglovePanelTitle": "Ride (3D)",
        "followTf": follow, "followMode": "follow-position", "fixedFrame": "world",
        "cameraState": dict(CAMERA),
        "scene": {"backgroundColor": SKY, "transforms": {"showLabel": False, "axisSize": 0.15}},
        "topics": {SCENE_TOPIC: {"visible": True}},
        "transforms": {f"frame:{c}": {"visible": c == follow} for c in children},
        "layers": {},
    }
    fork = sample_channel(chans, FORK_TOPIC)
    if fork is None:
        raise LogError(f"{log.path}: no per-sample copy of {FORK_TOPIC} to plot")
    paths = field_paths(fork)
    for name, title in FORK_PLOTS:
        if name not in paths:
            raise LogError(f"{log.path}: {fork.topic} has no field '{name}'")
        pid = f"Plot!{name}"
        config[pid] = _plot(title + _rate(fork), [(paths[name], name)])
        right.append(pid)
    damper = sample_channel(chans, DAMPER_TOPIC)
    if damper is not None and DAMPER_TOPIC in log.channels:
        dpaths = field_paths(damper)
        flags, openings = (tuple(f for f in got if f in dpaths) for got in valve_states(log.channels[DAMPER_TOPIC]))
        copied = set(json.loads(damper.metadata.get(CHANGES_KEY, "[]")))
        # a flag whose changes the log did not copy is plotted at its rate, not shown as transitions
        openings += tuple(f for f in flags if f not in copied)
        flags = tuple(f for f in flags if f in copied)
        if flags:
            config["StateTransitions!valves"] = {
                "foxglovePanelTitle": "Damper valve states" + _rate(damper),
                "paths": [{"value": dpaths[f], "label": f, "timestampMethod": "receiveTime"} for f in flags],
                "isSynced": True}
            right.append("StateTransitions!valves")
        if openings:
            config["Plot!valve_openings"] = _plot("Damper valve openings [0 shut, 1 open]" + _rate(damper),
                                                  [(dpaths[f], f) for f in openings])
            right.append("Plot!valve_openings")
    accel = sample_channel(chans, RIDER_ACCEL_TOPIC)
    if accel is not None:
        config["Plot!rider_accel"] = _plot("Rider accelerations [m/s^2]" + _rate(accel),
                                           [(p, n) for n, p in field_paths(accel).items()])
        right.append("Plot!rider_accel")
    if EVENTS_TOPIC in chans:
        config["RosOut!events"] = {"foxglovePanelTitle": "Events", "topicToRender": EVENTS_TOPIC,
                                   "searchTerms": [], "minLogLevel": 1}
        right.append("RosOut!events")
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "linkedGlobalVariables": [],
            "playbackConfig": {"speed": 1.0},
            "layout": {"direction": "row", "first": "3D!ride", "second": _column(right), "splitPercentage": 50.0}}


def write_layout(log, out_path) -> pathlib.Path:
    """Write the layout JSON for a RideLog."""
    out = pathlib.Path(out_path)
    text = json.dumps(foxglove_layout(log), indent=2) + "\n"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        outputs.write_text(out, text)
    except OSError as exc:
        raise LogError(f"{out}: cannot write the layout: {exc.strerror or exc}") from None
    return out
