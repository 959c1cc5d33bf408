"""docs/log.md describes what a ride's log really holds: every channel a ride writes, every field
in it, every metadata record and key, read back from real logs of the auto, lockout and electronic
dampers (so the doc cannot go stale when a field is added, renamed or dropped)."""

import dataclasses
import json
import pathlib
import re

import pytest

import forksim.log
from forksim.bike.config import RideConfig
from forksim.bike.logpump import SAMPLE_RATES_HZ
from forksim.bike.ride import run_ride
from forksim.bike.tire import TireParams
from forksim.log import format as fmt
from forksim.log.writer import DEFAULT_SAMPLE_RATE_HZ
from forksim.metrics import events as ev

DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs"
TEXT = (DOCS / "log.md").read_text()
FOXGLOVE_TOPICS = (fmt.EVENTS_TOPIC, fmt.TF_TOPIC, fmt.SCENE_TOPIC)


def _between(text: str, start: str, end: str) -> str:
    i = text.index(start)
    return text[i:text.index(end, i)]


FIELDS_DOC = _between(TEXT, "## Every channel, field by field", "## The completion marker")


def _subsections(doc: str) -> dict[str, str]:
    """Heading line -> its text, for every ### and #### heading."""
    parts = re.split(r"^(#{3,4} .*)$", doc, flags=re.M)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts), 2)}


SECTIONS = _subsections(FIELDS_DOC)


def _section(*names: str) -> str:
    """The one subsection whose heading names every one of `names` in backticks."""
    hits = [body for head, body in SECTIONS.items() if all(f"`{n}`" in head for n in names)]
    assert len(hits) == 1, f"docs/log.md: {len(hits)} sections headed with {names}"
    return hits[0]


def _table_names(body: str) -> set[str]:
    """The backticked names in the first cell of each table row."""
    names = set()
    for line in body.splitlines():
        cells = line.split("|")
        if line.startswith("|") and len(cells) > 2 and not set(cells[1].strip()) <= set("-"):
            names.update(re.findall(r"`([^`]+)`", cells[1]))
    return names


# A course where the auto and electronic forks lock and open within 2 s (an edge at 30 m), so the
# logs have /events too.
@pytest.fixture(scope="module", params=["auto", "lockout", "electronic"])
def ride_log(request, tmp_path_factory):
    path = tmp_path_factory.mktemp(request.param) / "ride.mcap"
    run_ride(RideConfig(terrain="square-edges", fork=request.param, duration_s=2.0, start_x_m=27.0),
             log_path=path, progress=False)
    return forksim.log.read(path)


def _channels(log) -> dict[str, dict]:
    """Every channel in the file (Block, sample and Foxglove ones), topic -> its table entry."""
    entries = [json.loads(v) for v in log.metadata[fmt.CHANNELS_RECORD].values()]
    return {e["topic"]: e for e in entries}


def test_every_block_channel_and_field_is_in_the_tables(ride_log):
    damper_class = json.loads(ride_log.metadata["damper"]["class"]).rsplit(".", 1)[-1]
    assert set(ride_log.channels) == {"/fork", "/damper", "/tire", "/bike", "/rider", "/rider_accel", "/energy"}
    for topic, arrays in ride_log.channels.items():
        body = _section(topic, damper_class) if topic == "/damper" else _section(topic)
        logged = set(arrays) - {"t_ns", "t_s"}
        assert logged, topic
        assert _table_names(body) == logged, (topic, sorted(logged ^ _table_names(body)))


def test_every_channel_in_the_file_is_described(ride_log):
    channels = _channels(ride_log)
    samples = _section("<topic>/samples")
    for topic, entry in channels.items():
        meta = entry["metadata"]
        if topic in FOXGLOVE_TOPICS:
            assert meta[fmt.LAYOUT_KEY] == "foxglove"
            assert f"`{topic}`" in SECTIONS[next(h for h in SECTIONS if f"`{topic}`" in h and "Foxglove" in h)]
        elif meta[fmt.LAYOUT_KEY] == "sample":
            # a copy: named in the copies' section, the fields and units of the Block it copies
            source = meta[fmt.SOURCE_KEY]
            assert topic == f"{source}/samples" and f"`{topic}`" in samples, topic
            assert json.loads(meta[fmt.FIELDS_KEY]) == json.loads(channels[source]["metadata"][fmt.FIELDS_KEY])
            # its rate is the ride's own for that channel, never the writer's default (the doc says so)
            assert float(meta[fmt.RATE_KEY]) == SAMPLE_RATES_HZ[source], topic
        else:
            assert meta[fmt.LAYOUT_KEY] == "block" and topic in ride_log.channels, topic


def test_every_event_kind_is_described_and_the_log_uses_no_other(ride_log):
    body = _section(fmt.EVENTS_TOPIC, fmt.TF_TOPIC, fmt.SCENE_TOPIC)
    for kind in ev.KINDS:
        assert f"`{kind}`" in body, kind
    assert {e.kind for e in ride_log.events} <= set(ev.KINDS)
    has_events = fmt.EVENTS_TOPIC in _channels(ride_log)
    assert has_events == bool(ride_log.events)   # "absent from a log that has none"


def test_every_metadata_record_and_key_is_in_the_records_table(ride_log):
    rows = {}
    for line in _between(TEXT, "### Metadata records", "Attachments:").splitlines():
        cells = line.split("|")
        if line.startswith("| `"):
            rows[re.fullmatch(r"\s*`([^`]+)`\s*", cells[1]).group(1)] = "|".join(cells[2:])
    per_field = {"ride_config": RideConfig, "tire": TireParams}
    for record, keys in ride_log.metadata.items():
        assert record in rows, f"metadata record {record!r} is not in docs/log.md's table"
        if record in per_field:             # "one key per <dataclass> field"
            assert set(keys) == {f.name for f in dataclasses.fields(per_field[record])}, record
            assert f"`{per_field[record].__name__}`" in rows[record]
        elif record != fmt.CHANNELS_RECORD:  # keyed by channel id
            for key in keys:
                assert f"`{key}`" in rows[record], (record, key)
    setup = ride_log.record_json("fork_setup")
    for part in ("friction", "match"):
        for key in setup[part]:
            assert f"`{key}`" in rows["fork_setup"], ("fork_setup", part, key)
    # what the `forksim.log` record's sample_rate_hz is: the writer's default, named with its value
    assert float(ride_log.metadata[fmt.FORMAT_RECORD]["sample_rate_hz"]) == DEFAULT_SAMPLE_RATE_HZ
    assert f"DEFAULT_SAMPLE_RATE_HZ` = {DEFAULT_SAMPLE_RATE_HZ}" in rows[fmt.FORMAT_RECORD]


def test_the_viewer_copy_rates_the_docs_quote_are_the_ride_s():
    table = _between(TEXT, "| Copy | Rate | Why |", "\n\n")
    for topic, rate in SAMPLE_RATES_HZ.items():
        row = next(line for line in table.splitlines() if f"`{topic}/samples`" in line)
        assert f"| {rate:g} Hz" in row, (topic, rate, row)
    replay = " ".join((DOCS / "replay.md").read_text().split())
    assert f"damper's copy is sampled at {SAMPLE_RATES_HZ['/damper']:g} Hz" in replay


def test_the_other_built_in_dampers_share_one_table_that_holds_exactly_their_fields(tmp_path):
    logged = {}
    for fork in ("linear", "two-stage", "rigid"):
        path = tmp_path / f"{fork}.mcap"
        run_ride(RideConfig(terrain="flat", fork=fork, duration_s=1.0), log_path=path, progress=False)
        log = forksim.log.read(path)
        logged[json.loads(log.metadata["damper"]["class"]).rsplit(".", 1)[-1]] = set(log.channels["/damper"]) - {
            "t_ns", "t_s"}
    body = _section("/damper", *logged)
    assert _table_names(body) == set().union(*logged.values())


def test_the_writer_example_s_bottom_out_is_the_rule_s_message():
    """The Python API example's event is what the ride logs for a bottom-out of a 120 mm fork
    (forksim.metrics.events.bottom_out_message), not a made-up threshold."""
    example = _between(TEXT, "## Python API", "## Cost")
    events = re.findall(r'w\.events\(\[\(t_ns, "([^"]+)", "([^"]+)", "([^"]+)"\)\]\)', example)
    assert events == [(ev.BOTTOM_OUT, ev.bottom_out_message(0.12), ev.severity(ev.BOTTOM_OUT))]
