"""What a forksim log is (format version 2): record names, topics, frame names, channel keys.

One place for the names the writer writes and the reader, `recover` and `replay --verify`
read back; docs/log.md describes the format for users of the files.
"""

from __future__ import annotations

import json
import pathlib
from dataclasses import dataclass

from forksim.errors import LogError

#: Bumped when a reader of the previous version would misread a new log.
FORMAT_VERSION = 2
#: Protobuf package of forksim's own message types; versioned with the format.
NAMESPACE = f"forksim.log.v{FORMAT_VERSION}"
#: MCAP header profile.
PROFILE = "forksim"

# -- metadata records ---------------------------------------------------------------------
#: The writer's own record: format version, flush period, rates, compression.
FORMAT_RECORD = "forksim.log"
#: Written when the log is closed: how the ride ended (Completion). No record: the writer died.
COMPLETION_RECORD = "forksim.completion"
#: MCAP channel id -> {topic, schema, encoding, metadata} as JSON, written outside the chunks
#: after the chunk in which a channel first appears, so `recover` can decode a chunk whose
#: channel records were lost with an earlier one.
CHANNELS_RECORD = "forksim.channels"
#: Written by `forksim recover` into the file it writes: what it kept and dropped.
RECOVERED_RECORD = "forksim.recovered"
#: Record names the writer reserves.
RESERVED_RECORDS = (FORMAT_RECORD, COMPLETION_RECORD, CHANNELS_RECORD, RECOVERED_RECORD)

# -- topics, frames -----------------------------------------------------------------------
TF_TOPIC = "/tf"
SCENE_TOPIC = "/scene"
EVENTS_TOPIC = "/events"
SAMPLES_SUFFIX = "/samples"
WORLD_FRAME = "world"
BODY_FRAME_PREFIX = "body/"

# -- channel metadata keys ----------------------------------------------------------------
#: "block" (every sample), "sample" (the decimated viewer copy) or "foxglove".
LAYOUT_KEY = "forksim.layout"
#: JSON list of the channel's field names, in field-number order (t_ns is field 1).
FIELDS_KEY = "forksim.fields"
#: On a sample channel: the block topic it copies.
SOURCE_KEY = "forksim.source_topic"
#: On a sample channel: its base rate [Hz] (the first sample of each period is copied).
RATE_KEY = "forksim.sample_rate_hz"
#: On a sample channel: JSON list of fields whose every change is copied too (valve flags).
CHANGES_KEY = "forksim.change_fields"
#: On a block channel whose samples are windows of steps: how many steps each sample covers
#: (absent: one); each sample is stamped with its window's first step.
WINDOW_KEY = "forksim.window_steps"
#: ... JSON list of its fields summed over the window (the others are the value at its start).
SUMS_KEY = "forksim.summed_fields"

# -- attachments --------------------------------------------------------------------------
MODEL_ATTACHMENT = "model.mjb"
TERRAIN_ATTACHMENT = "terrain.npz"

# -- how a ride ended ---------------------------------------------------------------------
FINISHED = "finished"            # ran its whole duration
END_OF_COURSE = "end-of-course"  # stopped at the end of the course, before its duration
DIVERGED = "diverged"            # the simulation left its physical envelope (cause, time)
INTERRUPTED = "interrupted"      # SIGINT / SIGTERM: closed cleanly, cut short
FAILED = "failed"                # an exception (a user damper's bug, an OS error) ended it
OUTCOMES = (FINISHED, END_OF_COURSE, DIVERGED, INTERRUPTED, FAILED)
#: Outcomes of a ride that ran as configured.
COMPLETE_OUTCOMES = (FINISHED, END_OF_COURSE)
#: What replay reports for a log without a completion marker (its writer was killed).
INCOMPLETE = "incomplete"


def body_frame(body_name: str) -> str:
    """The /tf and scene frame id of a MuJoCo body: "body/<name>" (never "world")."""
    return BODY_FRAME_PREFIX + body_name


def body_of_frame(frame_id: str) -> str | None:
    """The body name of a frame id made by body_frame(), else None."""
    return frame_id[len(BODY_FRAME_PREFIX):] if frame_id.startswith(BODY_FRAME_PREFIX) else None


@dataclass(frozen=True)
class Completion:
    """How a ride ended, as its log's completion marker records it.

    outcome: one of OUTCOMES; t_end_s: simulated time of the last step done; steps: steps done;
    cause: a line for a human (the divergence's cause, the signal, the exception), "" if none.
    """

    outcome: str
    t_end_s: float
    steps: int
    cause: str = ""

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise LogError(f"completion outcome must be one of {OUTCOMES}, got {self.outcome!r}")

    @property
    def complete(self) -> bool:
        """True if the ride ran as configured (finished, or stopped at the end of its course)."""
        return self.outcome in COMPLETE_OUTCOMES

    def record(self) -> dict[str, str]:
        return {"outcome": self.outcome, "t_end_s": repr(float(self.t_end_s)), "steps": str(int(self.steps)),
                "cause": self.cause}

    @classmethod
    def from_record(cls, record: dict[str, str], path) -> "Completion":
        try:
            return cls(outcome=record["outcome"], t_end_s=float(record["t_end_s"]), steps=int(record["steps"]),
                       cause=record.get("cause", ""))
        except (KeyError, ValueError) as exc:
            raise LogError(path=path, problem=f"metadata '{COMPLETION_RECORD}' is malformed ({type(exc).__name__}: {exc})") from None

    def line(self) -> str:
        """'finished at t = 60.000 s', 'diverged at t = 0.512 s: <cause>', ..."""
        return ending_line(self.outcome, self.t_end_s, self.cause)

    def summary_fields(self) -> dict:
        """How the ride ended, as the ride and replay summaries report it."""
        return {"outcome": self.outcome, "ended_at_s": float(self.t_end_s), "end_cause": self.cause}


def ending_line(outcome: str, t_end_s: float, cause: str = "") -> str:
    """One line for how a ride ended: 'finished at t = 60.000 s', 'diverged at t = 0.512 s: <cause>'."""
    text = f"{outcome} at t = {t_end_s:.3f} s"
    return f"{text}: {cause}" if cause else text


def check_format(metadata: dict[str, dict[str, str]], path) -> None:
    """LogError (one line) unless the metadata says format version FORMAT_VERSION."""
    rec = metadata.get(FORMAT_RECORD)
    if rec is None:
        raise LogError(path=path, problem=f"not a forksim log (no '{FORMAT_RECORD}' metadata record)")
    version = rec.get("format_version", "?")
    if version != str(FORMAT_VERSION):
        raise LogError(path=path, problem=f"log format version {version}; this forksim reads version {FORMAT_VERSION} only "
                       f"(docs/log.md lists the changes; re-run the ride to get a version {FORMAT_VERSION} log)")


def channel_table_entry(topic: str, schema: str, encoding: str, metadata: dict[str, str]) -> str:
    """One CHANNELS_RECORD value."""
    return json.dumps({"topic": topic, "schema": schema, "encoding": encoding, "metadata": metadata},
                      sort_keys=True)


def read_channel_table(metadata_records, path) -> dict[int, dict]:
    """Every CHANNELS_RECORD entry of a file (records: an iterable of {key: value} dicts), by channel id."""
    out: dict[int, dict] = {}
    for record in metadata_records:
        for key, text in record.items():
            try:
                entry = json.loads(text)
                out[int(key)] = {"topic": str(entry["topic"]), "schema": str(entry["schema"]),
                                 "encoding": str(entry["encoding"]), "metadata": dict(entry["metadata"])}
            except (ValueError, KeyError, TypeError) as exc:
                raise LogError(path=pathlib.Path(path), problem=f"metadata '{CHANNELS_RECORD}' entry {key!r} is malformed "
                               f"({type(exc).__name__})") from None
    return out
