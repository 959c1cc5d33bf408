"""Bit flips and truncation: one flipped bit at 50 seeded offsets in each of a ride log, a sweep
cache entry, a damper params TOML and a terrain TOML, and each file cut at seeded lengths.

The oracle, beyond the suite's own (exit status, one stderr line, no other file changed):

- ride log: `replay` refuses it in one line naming the file (every byte is under a CRC: the
  chunks', the attachments', the data and summary sections'), or, if it reads, prints what the
  intact log prints; `recover` keeps every intact chunk (at most the damaged one is lost) and
  every sample it keeps is the ride's own, at its own time; the recovered log replays as the
  ride only if the salvage lost nothing, else as incomplete (exit 1); a cut log's recovery is
  an exact prefix of the ride;
- sweep cache entry: the sweep's tables are the intact sweep's (the damaged entry is recomputed,
  with one warning naming it, or it still says exactly what it said);
- TOML: a file that still parses and names only known keys runs and reports the values the file
  now holds; anything else is one line naming the file.

Offsets are seeded (numpy's default_rng) and spread over the log's parts (header and metadata,
attachments, the set-up chunk, each telemetry chunk, the indexes and channel tables between them,
the summary) so that every kind of record is hit, not only the 1.9 MB attachment."""

from __future__ import annotations

import json
import shutil
import struct
import tomllib

import numpy as np
import pytest

import forksim.log
from faults_oracle import Expect, attempt, write
from forksim import resources
from forksim.damper.params import BIKE, dump_params
from forksim.log import format as fmt

CLS = "bit flips and truncation"
N_FLIPS = 50
N_CUTS = 20
SEED = 13


# -- the files ------------------------------------------------------------------------------------
def _records(raw: bytes) -> list[tuple[int, int, int]]:
    """(start, end, opcode) of each MCAP record after the magic, as far as the lengths lead."""
    out, pos = [], 8
    while pos + 9 <= len(raw) - 8:
        opcode, length = struct.unpack_from("<BQ", raw, pos)
        out.append((pos, pos + 9 + length, opcode))
        pos += 9 + length
    return out


def _regions(raw: bytes) -> list[tuple[str, int, int]]:
    """The log's parts, each a (name, start, end) byte range."""
    recs = _records(raw)
    chunks = [r for r in recs if r[2] == 0x06]
    att = [r for r in recs if r[2] == 0x09]
    data_end = next(r for r in recs if r[2] == 0x0F)
    out = [("magic and header", 0, recs[1][0]), ("metadata", recs[1][0], att[0][0]),
           ("attachments", att[0][0], att[-1][1])]
    for i, (s, e, _) in enumerate(chunks):
        out.append((f"chunk {i}", s, e))
        nxt = chunks[i + 1][0] if i + 1 < len(chunks) else data_end[0]
        out.append((f"indexes after chunk {i}", e, nxt))
    out += [("completion and data end", data_end[0] - 200, data_end[1]), ("summary", data_end[1], len(raw))]
    return out


def _flips(raw: bytes, regions: list[tuple[str, int, int]] | None, seed: int) -> list[tuple[int, int, str]]:
    """N_FLIPS seeded (offset, bit, part): the parts in turn, an offset uniform in each."""
    rng = np.random.default_rng(seed)
    regions = regions or [("text", 0, len(raw))]
    out = []
    for i in range(N_FLIPS):
        name, lo, hi = regions[i % len(regions)]
        out.append((int(rng.integers(lo, hi)), int(rng.integers(8)), name))
    return out


def _flipped(raw: bytes, offset: int, bit: int) -> bytes:
    b = bytearray(raw)
    b[offset] ^= 1 << bit
    return bytes(b)


@pytest.fixture(scope="module")
def ride(tmp_path_factory):
    """A 2.5 s ride's log (four chunks: the set-up and three seconds of telemetry), what replay
    prints of it, and its channels."""
    from forksim.bike.config import RideConfig
    from forksim.bike.ride import run_ride
    from forksim.cli.main import main as cli

    d = tmp_path_factory.mktemp("flip_ride")
    path = d / "ride.mcap"
    run_ride(RideConfig(terrain="flat", fork="linear", planar=True, duration_s=2.5), log_path=path, progress=False)
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.chdir(d), contextlib.redirect_stdout(out):
        assert cli(["replay", "ride.mcap", "--json"]) == 0
    raw = path.read_bytes()
    return {"raw": raw, "json": json.loads(out.getvalue()), "log": forksim.log.read(path), "regions": _regions(raw)}


def _same_samples(fixed, whole) -> str | None:
    """None if every telemetry sample of `fixed` is the whole log's sample at the same time."""
    for topic, ch in fixed.channels.items():
        ref = whole.channels.get(topic)
        if ref is None:
            return f"recovered channel {topic} that the ride did not log"
        idx = np.searchsorted(ref["t_ns"], ch["t_ns"])
        if np.any(idx >= ref["t_ns"].size) or not np.array_equal(ref["t_ns"][np.minimum(idx, ref["t_ns"].size - 1)],
                                                                   ch["t_ns"]):
            return f"{topic}: recovered samples at times the ride did not log"
        for name, values in ch.items():
            if not np.array_equal(ref[name][idx], values, equal_nan=True):
                return f"{topic}.{name}: a recovered sample differs from the ride's"
    return None


def _chunk_samples(whole) -> int:
    """The most /fork samples one chunk holds (a simulated second at the physics rate, and one)."""
    dt_ns = int(np.diff(whole.channels["/fork"]["t_ns"][:2])[0])
    return int(round(1e9 / dt_ns)) + 1


# -- the ride log -----------------------------------------------------------------------------------
@pytest.mark.parametrize("i", range(N_FLIPS))
def test_a_flipped_bit_in_a_ride_log(ride, tmp_path, capfd, i):
    offset, bit, part = _flips(ride["raw"], ride["regions"], SEED)[i]
    name = f"ride log, bit {bit} of byte {offset} ({part})"
    write(tmp_path / "ride.mcap", _flipped(ride["raw"], offset, bit))

    def reads_as_the_ride(r):
        return None if r.code != 0 or json.loads(r.out) == ride["json"] else "replay of a damaged log printed other values"

    attempt(CLS, f"{name}: replay", ["replay", "ride.mcap", "--json"], capfd, tmp_path,
            Expect((0, 1), ("ride.mcap",), check=reads_as_the_ride))

    def kept_intact_chunks(r):
        fixed = forksim.log.read(tmp_path / "fixed.mcap")
        problem = _same_samples(fixed, ride["log"])
        lost = ride["log"].channels["/fork"]["t_ns"].size - fixed.channels.get("/fork", {"t_ns": []})["t_ns"].size
        if problem is None and lost > _chunk_samples(ride["log"]):
            problem = f"lost {lost} /fork samples, more than the one chunk a flipped bit can damage"
        return problem

    if offset < 8:   # the MCAP magic: recover does not guess that a file is MCAP
        attempt(CLS, f"{name}: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd, tmp_path,
                Expect(1, ("ride.mcap", "magic")))
        return
    attempt(CLS, f"{name}: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd, tmp_path,
            Expect(0, check=kept_intact_chunks), extra_roots=())
    # the recovered log: the ride itself if nothing was lost, else incomplete (exit 1, one line)
    fixed = forksim.log.read(tmp_path / "fixed.mcap")     # (kept_intact_chunks read it)
    # a skipped attachment (the model, the terrain) leaves the ride's record whole: replay warns, once
    lost_attachment = fixed.recovered.get("bad_attachments", "0") != "0"
    lossless = fixed.channels["/fork"]["t_ns"].size == ride["log"].channels["/fork"]["t_ns"].size and \
        (fixed.recovered.get("input_data_crc") != "mismatch" or
         (lost_attachment and fixed.recovered.get("bad_chunks", "0") == "0"))

    def truthful(r):
        if r.code == 0 and (not lossless or {**json.loads(r.out), "log": "ride.mcap"} != ride["json"]):
            return "a lossy salvage replayed as the whole ride" if not lossless else "the salvage replays other values"
        if r.code == 1 and lossless:
            return "a lossless salvage was refused"
        return None

    attempt(CLS, f"{name}: replay the recovered log", ["replay", "fixed.mcap", "--json"], capfd, tmp_path,
            Expect((0, 1), ("fixed.mcap",), check=truthful, stderr_lines=1 if lost_attachment else None,
                   quiet_ok=lost_attachment))


CUTS_FIXED = [0, 7, 8, 9, 40]   # empty, inside the magic, right after it, inside the header's length


@pytest.mark.parametrize("i", range(N_CUTS))
def test_a_ride_log_cut_short(ride, tmp_path, capfd, i):
    raw = ride["raw"]
    rng = np.random.default_rng(SEED + 1)
    cuts = CUTS_FIXED + [len(raw) - 1, len(raw) - 37] + sorted(int(c) for c in rng.integers(41, len(raw) - 37,
                                                                                            N_CUTS - 7))
    cut = cuts[i]
    name = f"ride log cut to {cut} of {len(raw)} bytes"
    write(tmp_path / "ride.mcap", raw[:cut])
    attempt(CLS, f"{name}: replay", ["replay", "ride.mcap"], capfd, tmp_path, Expect(1, ("ride.mcap",)))
    # the first telemetry chunk ends where the second chunk record ends
    chunks = [r for r in _records(raw) if r[2] == 0x06]
    has_telemetry = cut >= chunks[1][1]

    def exact_prefix(r):
        fixed = forksim.log.read(tmp_path / "fixed.mcap")
        whole = ride["log"].channels["/fork"]["t_ns"]
        kept = fixed.channels["/fork"]["t_ns"]
        whole_chunks = sum(1 for s, e, _ in chunks[1:] if e <= cut)
        if not np.array_equal(kept, whole[:kept.size]):
            return "the recovered /fork is not a prefix of the ride's"
        # a chunk holds a second of /fork rows but one (a row stamped at the second's end goes with the next)
        if kept.size < min(whole.size, whole_chunks * (_chunk_samples(ride["log"]) - 2)):
            return f"kept {kept.size} /fork samples of the {whole_chunks} whole chunk(s) on disk"
        return _same_samples(fixed, ride["log"])

    if has_telemetry:
        attempt(CLS, f"{name}: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd, tmp_path,
                Expect(0, check=exact_prefix), extra_roots=())
    else:
        attempt(CLS, f"{name}: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd, tmp_path,
                Expect(1, ("ride.mcap", "nothing to recover") if cut >= 8 else ("ride.mcap",)))
        assert not (tmp_path / "fixed.mcap").exists()


def test_a_cut_log_recovered_verifies_over_its_prefix(ride, tmp_path, capfd):
    """`replay --verify` re-simulates the prefix a salvaged log holds, bit for bit."""
    raw = ride["raw"]
    chunks = [r for r in _records(raw) if r[2] == 0x06]
    write(tmp_path / "ride.mcap", raw[:chunks[2][1] + 100])     # two seconds of telemetry on disk
    attempt(CLS, "ride log cut after 2 s: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd, tmp_path,
            Expect(0), extra_roots=())
    attempt(CLS, "ride log cut after 2 s: replay --verify of the salvage",
            ["replay", "fixed.mcap", "--verify", "--no-progress", "--allow-incomplete"], capfd, tmp_path,
            Expect(0, check=lambda r: None if "identical" in r.out or "same" in r.out else r.out[-300:]))


def test_issue_one_flipped_byte_in_the_first_chunk_keeps_every_later_chunk(ride, tmp_path, capfd):
    """Issue 13: one flipped byte inside the first chunk left 8 of 632 messages after recover."""
    (s, e, _), *later = [r for r in _records(ride["raw"]) if r[2] == 0x06]
    write(tmp_path / "ride.mcap", _flipped(ride["raw"], (s + e) // 2, 3))

    def later_chunks_kept(r):
        fixed = forksim.log.read(tmp_path / "fixed.mcap")
        if not np.array_equal(fixed.channels["/fork"]["t_ns"], ride["log"].channels["/fork"]["t_ns"]):
            return "telemetry of the later chunks was lost"
        return _same_samples(fixed, ride["log"]) or (None if "1 corrupt chunk(s) skipped" in r.out else r.out)

    attempt(CLS, "issue: a flipped byte in the first chunk: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"],
            capfd, tmp_path, Expect(0, check=later_chunks_kept), extra_roots=())


def test_a_salvage_with_a_gap_verifies_the_samples_it_kept(ride, tmp_path, capfd):
    """A chunk mid-ride skipped by recover leaves a gap: `replay --verify` compares the re-run's
    samples at the logged times (it compared the first N, and said that the 2.5 s ride it re-ran for
    as many steps as the log held samples had ended, identical, at 1.5 s)."""
    chunks = [r for r in _records(ride["raw"]) if r[2] == 0x06]
    s, e, _ = chunks[2]                                           # the second second of telemetry
    write(tmp_path / "ride.mcap", _flipped(ride["raw"], (s + e) // 2, 3))
    attempt(CLS, "a chunk mid-ride: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd, tmp_path,
            Expect(0, ("1 corrupt chunk(s) skipped",), stderr_lines=0, quiet_ok=True), extra_roots=())

    def kept_samples_identical(r):
        verify = json.loads(r.out)["verify"]
        bad = [f"{k}: {v['detail']}" for k, v in verify.items() if not v["identical"]]
        if bad:
            return "; ".join(bad)
        if "gap" not in verify["/fork"]["detail"] or "2.500 s" not in verify["[ending]"]["detail"].split("re-run")[1]:
            return f"{verify['/fork']['detail']} / {verify['[ending]']['detail']}"
        return None

    attempt(CLS, "a salvage with a gap: replay --verify", ["replay", "fixed.mcap", "--verify", "--json", "--no-progress",
                                                         "--allow-incomplete"], capfd, tmp_path,
            Expect(0, check=kept_samples_identical), extra_roots=())


def test_a_killed_salvage_with_a_gap_re_runs_to_its_last_sample(ride, tmp_path, capfd):
    """A log without its completion marker (the writer killed) and with a chunk mid-ride skipped:
    `replay --verify` re-runs as far as its samples span (it re-ran as many steps as it held
    samples, 1.5 s of a 2.5 s log, and called every channel different)."""
    chunks = [r for r in _records(ride["raw"]) if r[2] == 0x06]
    s, e, _ = chunks[2]
    write(tmp_path / "ride.mcap", _flipped(ride["raw"], (s + e) // 2, 3)[:chunks[3][1] + 100])
    attempt(CLS, "a killed log with a chunk mid-ride: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd,
            tmp_path, Expect(0, ("1 corrupt chunk(s) skipped",), stderr_lines=0, quiet_ok=True), extra_roots=())
    assert forksim.log.read(tmp_path / "fixed.mcap").completion is None

    def kept_samples_identical(r):
        verify = json.loads(r.out)["verify"]
        bad = [f"{k}: {v['detail']}" for k, v in verify.items() if not v["identical"]]
        if bad:
            return "; ".join(bad)
        if "of the re-run's 2500 to its last" not in verify["/fork"]["detail"]:
            return verify["/fork"]["detail"]
        return None

    attempt(CLS, "a killed salvage with a gap: replay --verify", ["replay", "fixed.mcap", "--verify", "--json",
                                                                "--no-progress", "--allow-incomplete"], capfd,
            tmp_path, Expect(0, check=kept_samples_identical), extra_roots=())


def test_issue_a_corrupt_attachment_fails_replay_verify_and_is_not_rewritten(ride, tmp_path, capfd):
    """Issue 13: attachment CRCs were not checked: a corrupt attachment passed `replay --verify`
    and `recover` rewrote it under a fresh CRC."""
    att = [r for r in _records(ride["raw"]) if r[2] == 0x09]
    write(tmp_path / "ride.mcap", _flipped(ride["raw"], att[0][1] - 100, 0))   # inside the first one's data
    attempt(CLS, "issue: a corrupt attachment: replay --verify", ["replay", "ride.mcap", "--verify", "--no-progress"],
            capfd, tmp_path, Expect(1, ("ride.mcap", "attachment", "corrupt")))
    attempt(CLS, "issue: a corrupt attachment: recover", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd, tmp_path,
            Expect(0, ("corrupt attachment",), stderr_lines=0,
                   check=lambda r: None if len(forksim.log.read(tmp_path / "fixed.mcap").attachments) == len(att) - 1
                   else "the corrupt attachment was copied"), extra_roots=())
    # the ride's record is whole without it: replay says what was skipped and the ride's outcome stands
    attempt(CLS, "a recovered log without a corrupt attachment: replay", ["replay", "fixed.mcap", "--json"], capfd,
            tmp_path, Expect(0, ("fixed.mcap", "1 corrupt attachment(s) skipped"), stderr_lines=1, quiet_ok=True,
                             check=lambda r: None if '"outcome": "finished"' in r.out else r.out[-300:]))
    assert fmt.MODEL_ATTACHMENT not in forksim.log.read(tmp_path / "fixed.mcap").attachments  # the first one
    # the SST holds only the travel: written whole, the unknown head angle said once (it was refused)
    from forksim.export import sst

    def sst_of_the_travel(r):
        counts = sst.read(tmp_path / "x.SST").front
        fork = forksim.log.read(tmp_path / "fixed.mcap").channels["/fork"]["travel_m"]
        if counts.size != fork.size or counts.max() == 0:
            return f"{counts.size} counts for {fork.size} travel samples"
        return None if "head angle         unknown" in r.out else r.out[-300:]

    attempt(CLS, "a recovered log without its model: export", ["export", "sufni", "fixed.mcap", "-o", "x.SST"],
            capfd, tmp_path, Expect(0, (fmt.MODEL_ATTACHMENT, "skipped by forksim recover", "head angle is unknown"),
                                    stderr_lines=1, quiet_ok=True, check=sst_of_the_travel))


def test_issue_recover_exits_non_zero_when_it_recovers_nothing(ride, tmp_path, capfd):
    """Issue 13: `recover` exited 0 when it recovered nothing."""
    chunks = [r for r in _records(ride["raw"]) if r[2] == 0x06]
    write(tmp_path / "ride.mcap", ride["raw"][:chunks[1][0] + 1000])    # set-up only, no telemetry
    attempt(CLS, "issue: recover of a log with no telemetry", ["recover", "ride.mcap", "-o", "fixed.mcap"], capfd,
            tmp_path, Expect(1, ("nothing to recover",)))
    assert not (tmp_path / "fixed.mcap").exists()


# -- a sweep cache entry --------------------------------------------------------------------------
SWEEP = ('[sweep]\nname = "flips"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
         '[parameters]\n"damper.damping_n_s_m" = { values = [400.0, 800.0, 1200.0] }\n')


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """An intact sweep: its spec, cache and tables."""
    import contextlib
    import io

    from forksim.cli.main import main as cli

    d = tmp_path_factory.mktemp("flip_sweep")
    write(d / "spec.toml", SWEEP)
    with contextlib.chdir(d), contextlib.redirect_stdout(io.StringIO()):
        assert cli(["sweep", "spec.toml", "--out", "out", "--no-plots", "--no-progress", "--json"]) == 0
    entry = sorted((d / "out" / "cache").glob("??/*.json"))[1]
    return {"dir": d, "entry": entry.relative_to(d / "out" / "cache"), "raw": entry.read_bytes(),
            "cases": (d / "out" / "cases.csv").read_bytes(), "designs": (d / "out" / "designs.csv").read_bytes()}


@pytest.mark.parametrize("i", range(N_FLIPS))
def test_a_flipped_bit_in_a_sweep_cache_entry(sweep, tmp_path, capfd, i):
    offset, bit, _ = _flips(sweep["raw"], None, SEED + 2)[i]
    write(tmp_path / "spec.toml", SWEEP)
    shutil.copytree(sweep["dir"] / "out" / "cache", tmp_path / "cache")
    entry = tmp_path / "cache" / sweep["entry"]
    entry.write_bytes(_flipped(sweep["raw"], offset, bit))

    def same_tables(r):
        summary = json.loads(r.out)
        warned = [line for line in r.lines if ": warning: " in line]
        if any(str(entry.relative_to(tmp_path)) not in line for line in warned) or len(warned) > 1:
            return f"warnings {warned}"
        if summary["computed"] != len(warned):
            return f"{summary['computed']} recomputed with {len(warned)} warning(s)"
        for table in ("cases", "designs"):
            if (tmp_path / "out" / f"{table}.csv").read_bytes() != sweep[table]:
                return f"{table}.csv differs from the intact sweep's"
        return None

    attempt(CLS, f"sweep cache entry, bit {bit} of byte {offset}",
            ["sweep", "spec.toml", "--out", "out", "--cache", "cache", "--no-plots", "--no-progress", "--json"],
            capfd, tmp_path, Expect(0, stderr_lines=None, quiet_ok=True, check=same_tables, good="recomputed",
                                    may_change=frozenset({str(entry)})))


# -- TOML files -----------------------------------------------------------------------------------
def _key_paths(doc, prefix=()) -> set[tuple]:
    out = set()
    for k, v in doc.items():
        out.add((*prefix, k))
        if isinstance(v, dict):
            out |= _key_paths(v, (*prefix, k))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for j, x in enumerate(v):
                out |= _key_paths(x, (*prefix, k, j))
    return out


def _as_parsed(raw: bytes):
    """The flipped file as TOML, or None when it is not UTF-8 TOML any more."""
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None


PARAMS = "# a user's tuned set, from the bike's\n" + dump_params(BIKE)


@pytest.mark.parametrize("i", range(N_FLIPS))
def test_a_flipped_bit_in_a_params_toml(tmp_path, capfd, i):
    raw = PARAMS.encode()
    offset, bit, _ = _flips(raw, None, SEED + 3)[i]
    flipped = _flipped(raw, offset, bit)
    write(tmp_path / "p.toml", flipped)
    original, now = tomllib.loads(PARAMS), _as_parsed(flipped)

    def the_files_values(r):
        if now is None:
            return "a file that is not UTF-8 TOML any more was accepted"
        if _key_paths(now) != _key_paths(original):
            return "a file with a changed key was accepted"
        printed = tomllib.loads(r.out)
        wrong = [k for k in now if printed.get(k) != now[k]]
        return f"printed values differ from the file's for {wrong}" if wrong else None

    attempt(CLS, f"params TOML, bit {bit} of byte {offset}", ["params", "--set", "p.toml"], capfd, tmp_path,
            Expect((0, 1), ("p.toml",), check=lambda r: the_files_values(r) if r.code == 0 else None))


def _terrain_text() -> str:
    return resources.preset_path("terrains", "rock-garden").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def terrain_json(tmp_path_factory):
    import contextlib
    import io

    from forksim.cli.main import main as cli

    d = tmp_path_factory.mktemp("flip_terrain")
    write(d / "t.toml", _terrain_text())
    out = io.StringIO()
    with contextlib.chdir(d), contextlib.redirect_stdout(out):
        assert cli(["terrain", "t.toml", "--json"]) == 0
    return json.loads(out.getvalue())


@pytest.mark.parametrize("i", range(N_FLIPS))
def test_a_flipped_bit_in_a_terrain_toml(terrain_json, tmp_path, capfd, i):
    raw = _terrain_text().encode()
    offset, bit, _ = _flips(raw, None, SEED + 4)[i]
    flipped = _flipped(raw, offset, bit)
    write(tmp_path / "t.toml", flipped)
    original, now = tomllib.loads(raw.decode()), _as_parsed(flipped)

    def the_files_course(r):
        if now is None:
            return "a file that is not UTF-8 TOML any more was accepted"
        if _key_paths(now) != _key_paths(original):
            return "a file with a changed key was accepted"
        printed = json.loads(r.out)
        if now == original and printed != terrain_json:
            return "the same course (a flip in a comment) printed other values"
        if not np.isclose(printed["length_m"], now["length_m"]):
            return f"length {printed['length_m']} m printed for a file saying {now['length_m']} m"
        return None

    attempt(CLS, f"terrain TOML, bit {bit} of byte {offset}", ["terrain", "t.toml", "--json"], capfd, tmp_path,
            Expect((0, 1), ("t.toml",), check=lambda r: the_files_course(r) if r.code == 0 else None))
