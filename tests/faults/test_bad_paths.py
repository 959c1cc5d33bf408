"""Bad paths: every output a verb writes, pointed under a regular file, into read-only system
folders (/proc, /sys: CI runs as root, so chmod proves nothing), at a folder where a file belongs
(or the reverse), at one of the verb's own inputs (directly or through a symlink), at a name too
long for the file system; and full disks (RLIMIT_FSIZE in the verb's process) while a verb
replaces an output that is already there. The oracle: exit 1, one line naming the path, nothing
made and every file that was there unchanged."""

from __future__ import annotations

import resource
import signal

import pytest

from faults_oracle import HERE, Expect, Job, attempt, env_with_path, judge, run_jobs, snapshot, write
from forksim.damper.params import BIKE, dump_params
from forksim.outputs import OUTPUT_MARKER

CLS = "bad paths"
LONG = "x" * 300 + "{ext}"      # past NAME_MAX (255)
#: The outputs whose name must end in their format's suffix (else usage, exit 2, not a path problem).
SUFFIX = {"params --out": ".toml", "calibrate --out": ".toml"}


def _outputs(log: str):
    """(verb/flag, argv with {} for the output, the output is a folder?, inputs it may not land on)."""
    return [
        ("ride --out", ["ride", "--duration-s", "0.2", "--no-progress", "--fork", "linear", "--params", "lin.toml",
                        "--out", "{}"], False, ["lin.toml"]),
        ("params --out", ["params", "--set", "p.toml", "--out", "{}"], False, ["p.toml"]),
        ("calibrate --out", ["calibrate", "--dyno", "d.csv", "--out", "{}"], False, ["d.csv"]),
        ("paper --out", ["paper", "--params", "p.toml", "--out", "{}"], True, ["p.toml"]),
        ("paper --csv", ["paper", "--params", "p.toml", "--csv", "{}"], False, ["p.toml"]),
        ("terrain --plot", ["terrain", "t.toml", "--plot", "{}"], False, ["t.toml"]),
        ("replay --plot", ["replay", log, "--plot", "{}"], True, [log]),
        ("replay --video", ["replay", log, "--video", "{}"], False, [log]),
        ("replay --foxglove-layout", ["replay", log, "--foxglove-layout", "{}"], False, [log]),
        ("export sufni -o", ["export", "sufni", log, "-o", "{}"], False, [log]),
        ("recover -o", ["recover", log, "-o", "{}"], False, [log]),
        ("sweep --out", ["sweep", "s.toml", "--out", "{}"], True, ["s.toml"]),
        ("sweep --cache", ["sweep", "s.toml", "--out", "sw", "--cache", "{}"], True, ["s.toml"]),
        ("compare --out", ["compare", "--scenario", "edge-5cm-3ms", "--damper", "linear", "--seeds", "1",
                           "--out", "{}"], True, []),
        ("validate --plot", ["validate", "bicycle", "--speeds-m-s", "4", "--plot", "{}", "--no-progress"], False, []),
    ]


PLACES = {
    "under a file": ("afile/sub/{name}", "afile is a file"),
    "in /proc": ("/proc/forksim-faults/{name}", "cannot create the folder /proc/forksim-faults"),
    "in /sys": ("/sys/forksim-faults/{name}", "cannot create the folder /sys/forksim-faults"),
    "name too long": (LONG, None),
}


def _cases():
    out = []
    for label, argv, is_dir, inputs in _outputs("ride.mcap"):
        ext = SUFFIX.get(label, ".out")
        name = "out" if is_dir else ("x.png" if "plot" in label or "video" in label else "x" + ext)
        for place, (path, needle) in PLACES.items():
            if place == "name too long" and label in ("replay --video",):
                continue
            out.append((f"{label} {place}", argv, path.format(name=name, ext=ext), needle))
        if is_dir:
            out.append((f"{label} at a file", argv, "afile", "is a file"))
        else:
            out.append((f"{label} at a folder", argv, "adir", "is a folder"))
        for src in inputs:
            out.append((f"{label} onto its input {src}", argv, src, "is the input"))
            if not is_dir:
                out.append((f"{label} through a symlink to {src}", argv, "link-to-input", "is the input"))
    return out


CASES = _cases()


@pytest.fixture
def work(tmp_path, ride_log):
    write(tmp_path / "p.toml", dump_params(BIKE))
    write(tmp_path / "lin.toml", "damping_n_s_m = 1200.0\n")
    write(tmp_path / "t.toml", 'name = "t"\nlength_m = 60.0\n')
    write(tmp_path / "d.csv", "velocity_m_s,force_n\n-1.0,-450\n-0.3,-200\n0.2,150\n0.6,300\n1.2,500\n")
    write(tmp_path / "s.toml", '[sweep]\nname = "s"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n')
    write(tmp_path / "afile", "a file, not a folder\n")
    (tmp_path / "ride.mcap").write_bytes(ride_log.read_bytes())
    (tmp_path / "adir").mkdir()
    (tmp_path / "adir" / "inside.txt").write_text("keep\n")
    return tmp_path


@pytest.mark.parametrize("name,argv,path,needle", CASES, ids=[c[0] for c in CASES])
def test_an_output_that_cannot_be_written_is_one_line(work, capfd, name, argv, path, needle):
    if path == "link-to-input":
        target = next(a for a in argv if a in ("lin.toml", "p.toml", "d.csv", "t.toml", "ride.mcap", "s.toml"))
        (work / path).symlink_to(work / target)
    args = [a.replace("{}", path) for a in argv]
    shown = path if len(path) < 100 else path[:40]
    attempt(CLS, name, args, capfd, work, Expect(1, tuple(n for n in (shown, needle) if n)), timeout_s=120)
    made = [p for p in work.rglob("*") if p.is_file() and p.parent == work and p.name not in
            ("p.toml", "lin.toml", "t.toml", "d.csv", "s.toml", "afile", "ride.mcap", "link-to-input")]
    made += [p for p in work.rglob("*") if p.is_file() and p.parent != work and p.name != "inside.txt"]
    assert not made, made


#: An output folder holding a file of one of the verb's names that forksim did not write there.
FOREIGN = [
    ("sweep --out", ["sweep", "s.toml", "--out", "mine", "--no-plots", "--no-progress"], "cases.csv"),
    ("replay --plot", ["replay", "ride.mcap", "--plot", "mine"], "traces.png"),
    ("paper --out", ["paper", "--cycles", "0.5", "--out", "mine"], "fig9.png"),
    ("compare --out", ["compare", "--quick", "--scenario", "climb-seated", "--damper", "linear", "--no-dyno",
                       "--no-progress", "--out", "mine"], "report.md"),
    # names that follow the spec or the scenarios: a sweep's metric plot, the report's figures folder
    ("sweep --out, a scenario's plot", ["sweep", "s.toml", "--out", "mine", "--no-progress"], "metrics_base.png"),
    ("compare --out, a figure", ["compare", "--quick", "--scenario", "climb-seated", "--damper", "linear",
                                 "--no-dyno", "--no-progress", "--out", "mine"], "figures/climb-seated_hist.png"),
]


@pytest.mark.parametrize("name,argv,theirs", FOREIGN, ids=[f[0] for f in FOREIGN])
def test_an_output_folder_with_the_users_own_file_of_that_name_is_refused(work, capfd, name, argv, theirs):
    write(work / "mine" / theirs, "the user's own file, not forksim's\n")
    attempt(CLS, f"{name} into a folder with the user's {theirs}", argv, capfd, work,
            Expect(1, ("mine", theirs.split("/")[0], "did not write")))
    assert (work / "mine" / theirs).read_text() == "the user's own file, not forksim's\n"


def test_a_sweep_rewrites_its_own_tables_in_its_folder(work, capfd):
    argv = ["sweep", "s.toml", "--out", "sw", "--no-plots", "--no-progress"]
    write(work / "s.toml", '[sweep]\nname = "s"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
                           '[parameters]\n"damper.damping_n_s_m" = { values = [400.0, 800.0] }\n')
    attempt(CLS, "sweep into a new folder", argv, capfd, work, Expect(0), extra_roots=())
    assert (work / "sw" / OUTPUT_MARKER).exists()
    attempt(CLS, "sweep again into its own folder", argv, capfd, work, Expect(0, may_change=frozenset(
        str(p) for p in (work / "sw").rglob("*") if p.is_file())))


# ---- full disks while an output that exists is replaced -------------------------------------------

def _file_size_limit(limit: int):
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


#: (name, argv, the output that exists before, the size limit): each verb's write must fail, in one
#: line naming the output, and the output that was there must be left whole.
FULL = [
    ("params --out over an older file", ["params", "--set", "bike", "--out", "old.toml", "--overwrite"], "old.toml", 900),
    ("calibrate --out over an older file", ["calibrate", "--dyno", "d.csv", "--max-evaluations", "2", "--force",
                                            "--out", "old.toml", "--overwrite"], "old.toml", 900),
    ("paper --csv over an older file", ["paper", "--cycles", "0.5", "--csv", "old.csv", "--out", ".", "--overwrite"], "old.csv",
     20_000),
    ("paper --out over an older figure", ["paper", "--cycles", "0.5", "--out", "figs"], "figs/fig9.png", 20_000),
    ("terrain --plot over an older figure", ["terrain", "square-edges", "--plot", "old.png", "--overwrite"], "old.png", 20_000),
    ("replay --plot over older figures", ["replay", "ride.mcap", "--plot", "plots"], "plots/traces.png", 20_000),
    ("replay --foxglove-layout over an older layout", ["replay", "ride.mcap", "--foxglove-layout", "old.json", "--overwrite"],
     "old.json", 2_000),
    ("export sufni over an older SST", ["export", "sufni", "ride.mcap", "-o", "old.SST", "--overwrite"], "old.SST", 2_000),
    ("recover into a full disk", ["recover", "ride.mcap", "-o", "fixed.mcap"], None, 100_000),
    ("ride into a full disk beside an older log", ["ride", "--terrain", "flat", "--fork", "linear", "--planar",
                                                   "--duration-s", "3", "--no-progress", "--out", "new.mcap"],
     "older.mcap", 1_500_000),
    ("sweep tables over older tables", ["sweep", "s.toml", "--out", "sw", "--no-plots", "--no-progress"],
     "sw/cases.csv", 600),
    ("validate --plot over an older figure", ["validate", "bicycle", "--speeds-m-s", "3:6:1", "--plot", "old.png",
                                              "--no-progress", "--overwrite"], "old.png", 20_000),
]


@pytest.fixture(scope="module")
def full_disk_runs(tmp_path_factory, ride_log):
    jobs, dirs = [], []
    for name, argv, existing, limit in FULL:
        d = tmp_path_factory.mktemp("full")
        write(d / "d.csv", "velocity_m_s,force_n\n-1.0,-450\n-0.3,-200\n0.2,150\n0.6,300\n1.2,500\n")
        write(d / "s.toml", '[sweep]\nname = "s"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
                            '[parameters]\n"damper.damping_n_s_m" = { values = [400.0, 800.0, 1600.0] }\n')
        (d / "ride.mcap").write_bytes(ride_log.read_bytes())
        if existing:
            write(d / existing, b"an earlier result the user keeps\n" * 5)
            if "/" in existing:     # an earlier run's output folder: forksim's own files
                write(d / existing.split("/")[0] / OUTPUT_MARKER, "an earlier run's marker\n")
        before = snapshot(d)
        # no bytecode: a write past the limit is cut short, not refused, and Python's bytecode writer
        # does not check the count, so the child would leave a truncated .pyc of each module it is
        # the first to import (every later import of it then fails: seen on a fresh clone)
        jobs.append(Job(argv, d, timeout_s=300, preexec=_file_size_limit(limit),
                        env={**env_with_path(HERE), "PYTHONDONTWRITEBYTECODE": "1"}))
        dirs.append((d, before))
    return dict(zip([f[0] for f in FULL], zip(run_jobs(jobs), dirs)))


@pytest.mark.parametrize("name,argv,existing,limit", FULL, ids=[f[0] for f in FULL])
def test_a_full_disk_is_one_line_and_leaves_what_was_there(full_disk_runs, name, argv, existing, limit):
    run, (d, before) = full_disk_runs[name]
    needle = "cannot write the log" if argv[0] == "ride" else "File too large"   # the MCAP writer's own words
    judge(CLS, f"full disk: {name}", run, Expect(1, (needle,)), before, [d])
    leftovers = [p.name for p in d.rglob("*") if p.is_file() and str(p) not in before
                 and not p.name.endswith(".partial.mcap") and "cache" not in p.parts and p.name != OUTPUT_MARKER]
    assert not leftovers, leftovers       # no temporary file left behind


def test_a_report_folder_is_written_again_by_the_next_comparison(work, capfd):
    # its figures folder is the report's own: the marker lists it as soon as the first figure lands
    argv = ["compare", "--quick", "--scenario", "climb-seated", "--damper", "linear", "--no-dyno", "--no-progress",
            "--out", "rep"]
    attempt(CLS, "compare into a new folder", argv, capfd, work, Expect(0), extra_roots=())
    assert "figures" in (work / "rep" / OUTPUT_MARKER).read_text().splitlines()
    for name in ("report.html", "report.md", "results.json"):   # as a kill after the figures leaves it
        (work / "rep" / name).unlink()
    attempt(CLS, "compare again into the folder its figures are in", argv, capfd, work,
            Expect(0, may_change=frozenset(str(p) for p in (work / "rep").rglob("*") if p.is_file())))


def test_a_folder_another_verb_marked_still_keeps_the_users_file_of_this_verbs_name(work, capfd):
    # `paper --out mine` marks the folder for its fig9.png; the user's own report.md beside it is
    # not forksim's, and `compare --out mine` must not replace it (the marker lists what it covers).
    attempt(CLS, "paper into a new folder", ["paper", "--cycles", "0.5", "--out", "mine"], capfd, work, Expect(0),
            extra_roots=())
    assert "fig9.png" in (work / "mine" / OUTPUT_MARKER).read_text().splitlines()
    write(work / "mine" / "report.md", "the user's own notes\n")
    attempt(CLS, "compare into the folder paper marked, beside the user's report.md",
            ["compare", "--quick", "--scenario", "climb-seated", "--damper", "linear", "--no-dyno", "--no-progress",
             "--out", "mine"], capfd, work, Expect(1, ("mine", "report.md", "does not list it")))
    assert (work / "mine" / "report.md").read_text() == "the user's own notes\n"
    # and paper writes its own figure there again
    attempt(CLS, "paper again into its own folder", ["paper", "--cycles", "0.5", "--out", "mine"], capfd, work,
            Expect(0, may_change=frozenset({str(work / "mine" / "fig9.png")})))
