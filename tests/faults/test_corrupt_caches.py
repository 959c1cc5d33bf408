"""Corrupt caches: a sweep's case cache edited by hand or damaged (a metric made a better number, a
string, {}, null, NaN; the result or its checksum edited; the file cut, emptied, binary, a folder,
another case's), the shipped files the cache key covers edited (models/bike/bike.xml, a terrain
preset, a scenario), and numba's compiled-code cache under NUMBA_CACHE_DIR damaged (in entries
`paper` loads inside their callers, and in entries a ride's Python code calls directly).

The oracle: the sweep exits 0 and its tables are byte for byte the intact sweep's (a bad entry is
never reused: it is recomputed with one warning line naming it, and rewritten valid); after an
edit of a shipped file every case is recomputed (a stale result is never reused) and, the edit
undone, the old entries are found again; a damaged numba cache is recompiled with no line on
stderr and the same numbers (a well-formed pickle of the wrong thing: one line naming the cache
folder, never the damper). No other file is touched."""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import pathlib
import shutil

import pytest

import forksim
from faults_oracle import LEDGER, Expect, Job, attempt, env_with_path, judge, run_jobs, snapshot, write
from forksim.cli.main import main as cli
from forksim.sweep import cases as C
from forksim.sweep.cache import checksum

CLS = "corrupt caches"
SWEEP = ('[sweep]\nname = "cc"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
         '[parameters]\n"damper.damping_n_s_m" = { values = [400.0, 800.0, 1200.0] }\n')
ARGV = ["sweep", "spec.toml", "--out", "out", "--cache", "cache", "--no-plots", "--no-progress", "--json"]


def _sweep_quietly(d: pathlib.Path, *extra: str) -> dict:
    out = io.StringIO()
    with contextlib.chdir(d), contextlib.redirect_stdout(out):
        assert cli([*ARGV, *extra]) == 0
    return json.loads(out.getvalue())


@pytest.fixture(scope="module")
def intact(tmp_path_factory):
    """The intact sweep: its cache and its tables; `entry` the cache file the edits damage (the
    case the edit would make best: the lowest damping's)."""
    d = tmp_path_factory.mktemp("cc")
    write(d / "spec.toml", SWEEP)
    _sweep_quietly(d)
    entries = sorted((d / "cache").glob("??/*.json"))
    entry = min(entries, key=lambda p: json.loads(p.read_text())["config"]["damper"]["damping_n_s_m"])
    return {"dir": d, "entry": entry.relative_to(d), "other": next(p for p in entries if p != entry).relative_to(d),
            "cases": (d / "out" / "cases.csv").read_bytes(), "designs": (d / "out" / "designs.csv").read_bytes()}


def _metric(doc, value):
    doc["result"]["metrics"]["peak_force_n"] = value
    return doc


def _doc_edit(edit):
    """An edit of the entry's JSON document, the checksum left as it was (a hand edit)."""
    def apply(path: pathlib.Path, intact) -> None:
        doc = json.loads(path.read_text())
        path.write_text(json.dumps(edit(doc)))
    return apply


def _raw(data: bytes | None = None, cut: float | None = None):
    def apply(path: pathlib.Path, intact) -> None:
        raw = path.read_bytes()
        path.write_bytes(data if data is not None else raw[:int(len(raw) * cut)])
    return apply


def _folder(path: pathlib.Path, intact) -> None:
    path.unlink()
    path.mkdir()


def _other_case(path: pathlib.Path, intact) -> None:
    shutil.copyfile(intact["dir"] / intact["other"], path)


def _forged_checksum_on_other_config(path: pathlib.Path, intact) -> None:
    """A metric edited, the checksum recomputed, the config changed: its hash no longer matches."""
    doc = _metric(json.loads(path.read_text()), 1.0)
    doc["config"]["damper"]["damping_n_s_m"] = 1.0
    doc["checksum"] = checksum(doc)
    path.write_text(json.dumps(doc))


def _older_environment(path: pathlib.Path, intact) -> None:
    """An entry from another numba (a stale result), checksum made consistent."""
    doc = json.loads(path.read_text())
    doc["environment"]["dependencies"]["numba"] = "0.50.0"
    doc["checksum"] = checksum(doc)
    path.write_text(json.dumps(doc))


#: (name, edit, whether the sweep warns about the entry)
EDITS = [
    ("a metric edited to a better number", _doc_edit(lambda d: _metric(d, 0.001)), True),
    ("a metric edited to a string", _doc_edit(lambda d: _metric(d, "fast")), True),
    ("a metric edited to {}", _doc_edit(lambda d: _metric(d, {})), True),
    ("a metric edited to null", _doc_edit(lambda d: _metric(d, None)), True),
    ("a metric edited to a list", _doc_edit(lambda d: _metric(d, [1.0])), True),
    ("a metric edited to true", _doc_edit(lambda d: _metric(d, True)), True),
    ("a metric edited to NaN", _doc_edit(lambda d: _metric(d, float("nan"))), True),
    ("a metric edited to Infinity", _doc_edit(lambda d: _metric(d, float("inf"))), True),
    ("a metric removed", _doc_edit(lambda d: (d["result"]["metrics"].pop("peak_force_n"), d)[1]), True),
    ("an unknown metric added", _doc_edit(lambda d: (d["result"]["metrics"].update(colour=1.0), d)[1]), True),
    ("the result edited to a number", _doc_edit(lambda d: {**d, "result": 42}), True),
    ("the result edited to a string", _doc_edit(lambda d: {**d, "result": "ok"}), True),
    ("the result edited to {}", _doc_edit(lambda d: {**d, "result": {}}), True),
    ("the result edited to null", _doc_edit(lambda d: {**d, "result": None}), True),
    ("the case turned into a failure", _doc_edit(lambda d: {**d, "result": {**d["result"], "error": "x"}}), True),
    ("the checksum removed", _doc_edit(lambda d: {k: v for k, v in d.items() if k != "checksum"}), True),
    ("the checksum edited", _doc_edit(lambda d: {**d, "checksum": "0" * 64}), True),
    ("a forged checksum over another configuration", _forged_checksum_on_other_config, True),
    ("an entry from another numba version", _older_environment, True),
    ("the entry cut in half", _raw(cut=0.5), True),
    ("the entry emptied", _raw(b""), True),
    ("the entry binary", _raw(bytes(range(256)) * 4), True),
    ("the entry Latin-1 text", _raw('{"r\xe9sultat": 1}'.encode("latin-1")), True),
    ("the entry another case's", _other_case, True),
    ("the entry a folder", _folder, True),
]


@pytest.mark.parametrize("name,edit,warns", EDITS, ids=[e[0] for e in EDITS])
def test_a_damaged_sweep_cache_entry_is_recomputed_never_reused(intact, tmp_path, capfd, name, edit, warns):
    write(tmp_path / "spec.toml", SWEEP)
    shutil.copytree(intact["dir"] / "cache", tmp_path / "cache")
    entry = tmp_path / intact["entry"]
    edit(entry, intact)

    def recomputed_and_rewritten(r):
        summary = json.loads(r.out)
        warned = [line for line in r.lines if ": warning: " in line]
        if len(warned) != int(warns) or any(str(intact["entry"]) not in line for line in warned):
            return f"warnings {warned}"
        if summary["computed"] != 1 or summary["cached"] != summary["cases"] - 1:
            return f"{summary['computed']} computed, {summary['cached']} cached"
        for table in ("cases", "designs"):
            if (tmp_path / "out" / f"{table}.csv").read_bytes() != intact[table]:
                return f"{table}.csv differs from the intact sweep's: the bad entry was used"
        if entry.is_dir():      # a folder where the entry belongs is not forksim's to delete
            return None
        doc = json.loads(entry.read_text())
        return None if doc.get("checksum") == checksum(doc) else "the entry was not rewritten valid"

    attempt(CLS, f"sweep cache: {name}", ARGV, capfd, tmp_path,
            Expect(0, stderr_lines=int(warns), quiet_ok=True, good="recomputed", check=recomputed_and_rewritten,
                   may_change=frozenset({str(entry)})))


def test_stray_files_in_a_sweep_cache_are_left_alone(intact, tmp_path, capfd):
    """A killed sweep's temporary file and a stranger's file: neither read, neither removed."""
    write(tmp_path / "spec.toml", SWEEP)
    shutil.copytree(intact["dir"] / "cache", tmp_path / "cache")
    write(tmp_path / "cache" / intact["entry"].parent.name / ".0123456789ab.x.tmp", '{"half": ')
    write(tmp_path / "cache" / "zz" / "notes.json", '{"mine": true}')
    attempt(CLS, "sweep cache: stray files", ARGV, capfd, tmp_path,
            Expect(0, check=lambda r: None if json.loads(r.out)["cached"] == 3 else r.out[:300]))


# -- shipped files the cache key covers --------------------------------------------------------------
def _resources_copy(root: pathlib.Path) -> dict[str, pathlib.Path]:
    from forksim import resources

    out = {}
    for kind in C.RESOURCE_KINDS:
        try:
            src = resources.folder(kind)
        except forksim.errors.ResourceError:
            continue
        out[kind] = root / kind
        shutil.copytree(src, out[kind])
    return out


def _append(path: pathlib.Path, text: str) -> None:
    path.write_text(path.read_text(encoding="utf-8") + text, encoding="utf-8")


SHIPPED_EDITS = [
    ("models/bike/bike.xml: a comment added", lambda c: _append(c["models"] / "bike" / "bike.xml", "<!-- mine -->\n")),
    ("models/bike/bike.xml: the rider 1 kg heavier",
     lambda c: (lambda p: p.write_text(p.read_text().replace('mass="', 'mass="1', 1)))(c["models"] / "bike" / "bike.xml")),
    ("terrains/square-edges.toml edited", lambda c: _append(c["terrains"] / "square-edges.toml", "# mine\n")),
    ("a new scenario added", lambda c: shutil.copyfile(next(c["scenarios"].glob("*.toml")),
                                                       c["scenarios"] / "mine.toml")),
]


@pytest.mark.parametrize("name,edit", SHIPPED_EDITS, ids=[e[0] for e in SHIPPED_EDITS])
def test_an_edited_shipped_file_invalidates_the_sweep_cache(intact, tmp_path, capfd, monkeypatch, name, edit):
    """Issue 13: editing models/bike/bike.xml did not invalidate the cache (only src/ was hashed).
    The installed resource folders are replaced by an edited copy (forksim.resources.folder, the one
    place forksim finds them), so the checkout's own files are never touched."""
    from forksim import resources

    write(tmp_path / "spec.toml", SWEEP)
    shutil.copytree(intact["dir"] / "cache", tmp_path / "cache")
    copy = _resources_copy(tmp_path / "installed")
    edit(copy)
    monkeypatch.setattr(resources, "folder", lambda kind: copy[kind])
    C.environment.cache_clear()
    C.resource_digest.cache_clear()
    try:
        def all_recomputed(r):
            s = json.loads(r.out)
            if s["cached"] != 0 or s["computed"] != s["cases"]:
                return f"{s['cached']} stale result(s) reused after {name}"
            return None if _without_hashes((tmp_path / "out" / "cases.csv").read_bytes()) == \
                _without_hashes(intact["cases"]) else "the recomputed table differs"

        attempt(CLS, f"shipped file: {name}", ARGV, capfd, tmp_path,
                Expect(0, good="recomputed", check=all_recomputed), extra_roots=())
    finally:
        monkeypatch.undo()
        C.environment.cache_clear()
        C.resource_digest.cache_clear()
    # the edit undone: the old entries are valid again (the tables are rewritten)
    attempt(CLS, f"shipped file: {name}, undone", ARGV, capfd, tmp_path,
            Expect(0, check=lambda r: None if json.loads(r.out)["cached"] == 3 else r.out[:300],
                   may_change=frozenset(str(p) for p in (tmp_path / "out").iterdir())))


def _without_hashes(table: bytes) -> list[list[str]]:
    """A cases.csv without its case-hash column (the key changes with the shipped files)."""
    import csv

    rows = list(csv.reader(io.StringIO(table.decode())))
    k = rows[0].index("hash")
    return [row[:k] + row[k + 1:] for row in rows]


# -- numba's cache ----------------------------------------------------------------------------------
PAPER = ["paper", "--cycles", "1", "--json"]


def _numba_subdirs(cache: pathlib.Path) -> list[pathlib.Path]:
    """numba's folders for this installation's compiled sources (numba names each
    <folder>_<sha1 of the folder's path>)."""
    import forksim.jit as jit

    pkg = pathlib.Path(forksim.__file__).parent
    dirs = {os.path.dirname(os.path.abspath(pkg / rel)) for rel in jit.COMPILED_SOURCES}
    return [cache / f"{os.path.basename(d)}_{hashlib.sha1(d.encode()).hexdigest()}" for d in sorted(dirs)]


@pytest.fixture(scope="module")
def numba_cache(tmp_path_factory):
    """A warm NUMBA_CACHE_DIR of its own (this installation's entries copied from the user's cache,
    where earlier tests compiled them), and `forksim paper`'s output from it."""
    import forksim.jit as jit

    base = tmp_path_factory.mktemp("numba") / "cache"
    # paper's kernels compiled into the user's cache first (at most once per install): the copy
    # below is then warm, and so is the fallback when forksim's folder under NUMBA_CACHE_DIR is a file
    (warm,) = run_jobs([Job(PAPER, tmp_path_factory.mktemp("numba_warm"))])
    assert warm.code == 0, warm.err
    here = jit.cache_location()
    mine = base / pathlib.Path(here).name if here else base / f"forksim-{jit.sources_digest()}"
    mine.mkdir(parents=True)
    if here:
        for sub in _numba_subdirs(pathlib.Path(here)):
            if sub.is_dir():
                shutil.copytree(sub, mine / sub.name)
    d = tmp_path_factory.mktemp("numba_ref")
    (run,) = run_jobs([Job(PAPER, d, env={**os.environ, "NUMBA_CACHE_DIR": str(base)})])
    assert run.code == 0, run.err
    LEDGER.note(f"numba cache: the intact cache's paper run took {run.elapsed_s:.1f} s")
    return {"base": base, "mine": mine, "json": json.loads(run.out)}


def _damper_files(mine: pathlib.Path, suffix: str) -> list[pathlib.Path]:
    files = sorted(p for p in mine.glob(f"damper_*/*{suffix}"))
    assert files, f"no {suffix} files in {mine}"
    return files


def _garbage(p):
    p.write_bytes(b"\x80\x04garbage, not a pickle")


NUMBA_FAULTS = [
    ("an index file garbage", ".nbi", 0, _garbage),
    ("an index file empty", ".nbi", 1, lambda p: p.write_bytes(b"")),
    ("an index file deleted", ".nbi", 2, lambda p: p.unlink()),
    ("a compiled-code file random bytes", ".nbc", 0, lambda p: p.write_bytes(os.urandom(4096))),
    ("a compiled-code file empty", ".nbc", 1, lambda p: p.write_bytes(b"")),
    ("a compiled-code file deleted", ".nbc", 2, lambda p: p.unlink()),
    ("a compiled-code file cut in half", ".nbc", 3, lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])),
    ("one function's index over another's", ".nbi", 3, None),
    ("forksim's cache folder a file", None, 0, None),
]


@pytest.fixture(scope="module")
def numba_runs(numba_cache, tmp_path_factory):
    jobs, meta = [], []
    for name, suffix, k, damage in NUMBA_FAULTS:
        d = tmp_path_factory.mktemp("numba_fault")
        base = d / "cache"
        shutil.copytree(numba_cache["base"], base)
        mine = base / numba_cache["mine"].name
        if suffix is None:                      # the folder forksim's entries live in, a file
            shutil.rmtree(mine)
            mine.write_bytes(b"not a folder\n")
        elif damage is None:                    # a valid index, of another function
            a, b = _damper_files(mine, suffix)[k:k + 2]
            shutil.copyfile(b, a)
        else:
            damage(_damper_files(mine, suffix)[k])
        jobs.append(Job(PAPER, d, env={**os.environ, "NUMBA_CACHE_DIR": str(base)}))
        meta.append((name, d, snapshot(d / "cache") if suffix is None else None))
    return {name: (run, d, before) for run, (name, d, before) in zip(run_jobs(jobs), meta)}


@pytest.mark.parametrize("name", [f[0] for f in NUMBA_FAULTS])
def test_a_damaged_numba_cache_is_recompiled_quietly(numba_cache, numba_runs, name):
    run, d, before = numba_runs[name]
    LEDGER.note(f"numba cache: {name}: recompiled and ran in {run.elapsed_s:.1f} s")

    def same_numbers(r):
        return None if json.loads(r.out) == numba_cache["json"] else "other numbers from a damaged cache"

    judge(CLS, f"numba cache: {name}", run, Expect(0, good="recomputed", check=same_numbers), before,
          [d / "cache"] if before is not None else [])


# -- numba's cache: the entries of functions Python calls directly ------------------------------------
# A hostile user's finding: the cases above only damaged entries `paper` loads indirectly (compiled
# into a caller that loads whole), never read by numba; a damaged entry of a function Python calls
# (damper_force when the auto damper is made, state_into in the registry's probe) raised a 68-line
# UnpicklingError traceback on every ride until the folder was deleted by hand.
RIDE = ["ride", "--duration-s", "2", "--terrain", "square-edges", "--no-log", "--json"]


def _ride_env(base: pathlib.Path) -> dict[str, str]:
    return {**env_with_path(), "NUMBA_CACHE_DIR": str(base)}


@pytest.fixture(scope="module")
def ride_cache(tmp_path_factory):
    """A warm NUMBA_CACHE_DIR with this installation's ride kernels (copied from the user's cache,
    where they are compiled at most once per install), and the ride's summary from it."""
    import forksim.jit as jit

    (warm,) = run_jobs([Job(RIDE, tmp_path_factory.mktemp("ride_warm"))])
    assert warm.code == 0, warm.err
    here = jit.cache_location()
    assert here is not None, "no writable numba cache folder to copy"
    base = tmp_path_factory.mktemp("ride_numba") / "cache"
    mine = base / pathlib.Path(here).name
    mine.mkdir(parents=True)
    for sub in _numba_subdirs(pathlib.Path(here)):
        if sub.is_dir():
            shutil.copytree(sub, mine / sub.name)
    for stamp in pathlib.Path(here).glob("*.ok"):      # the ride's "kernels compiled" stamps, as a user has
        shutil.copyfile(stamp, mine / stamp.name)
    (run,) = run_jobs([Job(RIDE, tmp_path_factory.mktemp("ride_ref"), env=_ride_env(base))])
    assert run.code == 0, run.err
    return {"base": base, "mine": mine, "json": json.loads(run.out)}


def _cut(data: bytes) -> bytes:
    return data[: len(data) // 2]


def _same_size_garbage(data: bytes) -> bytes:
    import random

    return random.Random(8).randbytes(len(data))


def _wrong_index(data: bytes) -> bytes:
    """Well-formed pickles of the wrong thing (what no check of the bytes can see): numba unpacks
    its index as (stamp, overloads)."""
    import pickle

    import numba

    return pickle.dumps(numba.__version__) + pickle.dumps("not an index")


DAMPER_FORCE_INDEX = "damper_*/model.damper_force-*.nbi"
STATE_INTO_DATA = "damper_*/auto.state_into-*.nbc"
STATE_INTO_INDEX = "damper_*/auto.state_into-*.nbi"
#: (name, the entry's glob under forksim's folder, the damage, whether it is recompiled quietly)
RIDE_FAULTS = [
    ("damper_force's index cut in half", DAMPER_FORCE_INDEX, _cut, True),
    ("damper_force's index same-size garbage", DAMPER_FORCE_INDEX, _same_size_garbage, True),
    ("state_into's compiled code cut in half", STATE_INTO_DATA, _cut, True),
    ("state_into's compiled code same-size garbage", STATE_INTO_DATA, _same_size_garbage, True),
    ("state_into's index cut in half", STATE_INTO_INDEX, _cut, True),
    ("damper_force's index a pickle of the wrong thing", DAMPER_FORCE_INDEX, _wrong_index, False),
    ("state_into's index a pickle of the wrong thing", STATE_INTO_INDEX, _wrong_index, False),
]


@pytest.fixture(scope="module")
def ride_runs(ride_cache, tmp_path_factory):
    jobs, meta = [], []
    for name, pattern, damage, _ in RIDE_FAULTS:
        d = tmp_path_factory.mktemp("ride_numba_fault")
        base = d / "cache"
        shutil.copytree(ride_cache["base"], base)
        (entry,) = (base / ride_cache["mine"].name).glob(pattern)
        damaged = damage(entry.read_bytes())
        entry.write_bytes(damaged)
        jobs.append(Job(RIDE, d, env=_ride_env(base)))
        meta.append((name, d, entry, damaged, snapshot(base)))
    return {name: (run, d, entry, damaged, before) for run, (name, d, entry, damaged, before) in
            zip(run_jobs(jobs), meta)}


@pytest.mark.parametrize("name,pattern,damage,quiet", RIDE_FAULTS, ids=[f[0] for f in RIDE_FAULTS])
def test_a_damaged_entry_a_ride_calls_directly_is_recompiled_or_named(ride_cache, ride_runs, name, pattern, damage,
                                                                       quiet):
    """Damaged bytes: set aside (kept beside, `.damaged-<random>`), compiled afresh, the same numbers,
    quietly. Well-formed pickles of the wrong thing: one line naming forksim's cache folder and what
    to do, exit 1, the damper not blamed, nothing touched."""
    import forksim.jit as jit

    run, d, entry, damaged, before = ride_runs[name]
    folder = str(d / "cache" / ride_cache["mine"].name)

    def recompiled_and_kept(r):
        if json.loads(r.out) != ride_cache["json"]:
            return "other numbers from a damaged cache"
        kept = list(entry.parent.glob(f"{entry.name}.damaged-*"))
        if len(kept) != 1 or kept[0].read_bytes() != damaged:
            return f"the damaged entry was not kept beside it: {kept}"
        return None if jit.whole_pickles(entry.read_bytes()) else "the entry was not written afresh"

    def damper_not_blamed(r):
        return "the damper was blamed for numba's cache" if "damper" in r.forksim_lines[0] else None

    if quiet:
        judge(CLS, f"numba cache, ride: {name}", run, Expect(0, good="recomputed", check=recompiled_and_kept))
    else:
        judge(CLS, f"numba cache, ride: {name}", run, Expect(1, needles=(folder, "delete"), check=damper_not_blamed),
              before, [d / "cache"])
