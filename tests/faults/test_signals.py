"""Signals: SIGINT, SIGTERM and SIGHUP at chosen moments. Inside a ride, a damper signals its own
process at a chosen simulated time (tests/log/killer.py): the first step, mid-second, the last step
of a second, the flush itself, later seconds. From outside, counted from the moment the CLI has its
handlers: while the verb's libraries import (MuJoCo's C extension among them), mid-fit, mid-sweep,
mid re-simulation, mid-ride, and twice in a row. The oracle: exit 128 + the signal, one stderr
line, no traceback, every file that was there unchanged, and a ride's log closed under its
partial name with an "interrupted" completion marker holding every step done; a closed pipe on
stdout is exit 141 and quiet."""

from __future__ import annotations

import json
import signal

import numpy as np
import pytest

import forksim.log
from faults_oracle import FORKSIM, HERE, Expect, Job, attempt, env_with_path, judge, run_jobs, snapshot, write
from forksim.log.writer import partial_path

CLS = "signals"
DT_S = 0.001
KILLER = HERE.parent / "log"
WORDS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated (SIGTERM)", signal.SIGHUP: "terminated (SIGHUP)"}

#: In-ride signals: (signal, simulated time)
IN_RIDE = [(sig, at) for sig in (signal.SIGINT, signal.SIGTERM) for at in (0.001, 0.5, 0.999, 1.0, 1.6, 2.999)]
IN_RIDE += [(signal.SIGHUP, 0.5), (signal.SIGHUP, 1.3)]

SPEC = ('[sweep]\nname = "sig"\nevaluator = "dyno"\nsampler = "grid"\n[base]\n"dyno.amplitude_m" = 0.0125\n'
        '"dyno.frequency_hz" = 4.0\n[parameters]\n"damper.cn.preload_n" = { min = 2.63, max = 10.52, n = 8 }\n'
        '"damper.cn.open_area_table.1.1" = { values = [4.5e-6, 9.0e-6, 18.0e-6] }\n')
PY = " ".join(FORKSIM)
#: A ride that cannot finish before its signals land: 1900 s on a 5 km flat course at 2.5 m/s with
#: the two-stage fork (the coupling's Python mode), over a minute of CPU. 230 s on the 600 m flat
#: preset (~10 s of wall time) was once found finished, and renamed, when its SIGTERM came, in a
#: fresh clone's run; 110 s with the auto fork took ~3 s once the ride got faster.
LONG_COURSE = 'name = "long-flat"\nlength_m = 5000.0\nrun_in_m = 10.0\nrun_out_m = 10.0\n'
MID_RIDE = ["ride", "--terrain", "long.toml", "--fork", "two-stage", "--speed-m-s", "2.5", "--duration-s", "1900",
            "--no-progress"]
#: External signals: (name, argv, [(seconds after the handlers, signal), ...], the signal that ends it);
#: a mid-ride or mid-sweep one counts its seconds from the first file the work writes (READY)
EXTERNAL = [
    ("ride: SIGINT while MuJoCo imports", ["ride", "--duration-s", "20", "--no-progress", "--no-log"],
     [(0.0, signal.SIGINT)], signal.SIGINT),
    ("ride: SIGTERM while MuJoCo imports", ["ride", "--duration-s", "20", "--no-progress", "--no-log"],
     [(0.0, signal.SIGTERM)], signal.SIGTERM),
    ("ride: SIGINT while the libraries import", ["ride", "--duration-s", "20", "--no-progress", "--no-log"],
     [(0.15, signal.SIGINT)], signal.SIGINT),
    ("ride: SIGTERM while the libraries import", ["ride", "--duration-s", "20", "--no-progress", "--no-log"],
     [(0.3, signal.SIGTERM)], signal.SIGTERM),
    ("ride: SIGTERM mid-ride", [*MID_RIDE, "--out", "ride.mcap"], [(1.5, signal.SIGTERM)], signal.SIGTERM),
    # a second signal while the first one's clean-up runs (or the interpreter's exit) is ignored:
    # the log still gets its marker, the exit status is the first signal's
    *((f"ride: SIGINT twice, {gap * 1000:g} ms apart", [*MID_RIDE, "--out", "ride.mcap"],
       [(1.5, signal.SIGINT), (1.5 + gap, signal.SIGINT)], signal.SIGINT) for gap in (0.0005, 0.02, 0.2)),
    ("ride: SIGINT then SIGTERM", [*MID_RIDE, "--out", "ride.mcap"], [(1.5, signal.SIGINT), (1.51, signal.SIGTERM)],
     signal.SIGINT),
    ("ride: SIGTERM then SIGINT", [*MID_RIDE, "--out", "ride.mcap"], [(1.5, signal.SIGTERM), (1.7, signal.SIGINT)],
     signal.SIGTERM),
    ("calibrate: SIGINT mid-fit", ["calibrate", "--max-evaluations", "10000", "--out", "old.toml", "--overwrite"],
     [(4.0, signal.SIGINT)], signal.SIGINT),
    ("calibrate: SIGTERM mid-fit", ["calibrate", "--max-evaluations", "10000", "--out", "old.toml", "--overwrite"],
     [(4.0, signal.SIGTERM)], signal.SIGTERM),
    ("sweep: SIGINT mid-sweep", ["sweep", "spec.toml", "--out", "sw", "--no-plots", "--no-progress"],
     [(0.0, signal.SIGINT)], signal.SIGINT),
    ("sweep: SIGTERM mid-sweep", ["sweep", "spec.toml", "--out", "sw", "--no-plots", "--no-progress"],
     [(0.0, signal.SIGTERM)], signal.SIGTERM),
    # 1.5 s: a quiet machine is re-simulating the 100 s log then (long_log); a busy one is still
    # reading or setting up, which must end as cleanly
    ("replay --verify: SIGINT mid re-simulation", ["replay", "long.mcap", "--verify", "--no-progress"],
     [(1.5, signal.SIGINT)], signal.SIGINT),
    ("replay --verify: SIGTERM mid re-simulation", ["replay", "long.mcap", "--verify", "--no-progress"],
     [(1.5, signal.SIGTERM)], signal.SIGTERM),
    ("paper --integrator reference: SIGTERM mid-run", ["paper", "--integrator", "reference", "--cycles", "50",
                                                      "--out", "paper"], [(3.0, signal.SIGTERM)], signal.SIGTERM),
    # a sweep of 201 speeds (~5x the default 41): a faster linearizer still is mid-sweep at 3 s
    ("validate bicycle: SIGINT mid-sweep", ["validate", "bicycle", "--no-progress", "--speeds-m-s", "0:10:0.05",
                                            "--plot", "old.png", "--overwrite"], [(3.0, signal.SIGINT)], signal.SIGINT),
]
#: stdout closed before the verb writes (`head -n 0` exits at once: `head -1` would race the
#: verb's one write of its summary into the pipe's buffer)
PIPES = [
    ("ride | head -n 0", f"{PY} ride --terrain flat --duration-s 1 --no-log --no-progress | head -n 0; "
                         "exit ${PIPESTATUS[0]}"),
    ("replay | head -n 0", f"{PY} replay long.mcap | head -n 0; exit ${{PIPESTATUS[0]}}"),
    ("replay --json | head -n 0", f"{PY} replay long.mcap --json | head -n 0; exit ${{PIPESTATUS[0]}}"),
    ("params | head -n 0", f"{PY} params --set bike | head -n 0; exit ${{PIPESTATUS[0]}}"),
    ("terrain | head -n 0", f"{PY} terrain rock-garden | head -n 0; exit ${{PIPESTATUS[0]}}"),
]


def _ready(argv, d):
    """When a mid-work signal's clock starts: a ride's partial log, or a sweep's first cached case."""
    from forksim.log.writer import partial_path

    if argv[0] == "ride" and "--out" in argv:
        return lambda: partial_path(d / "ride.mcap").exists()
    if argv[0] == "sweep":
        def cached() -> bool:
            try:
                return any((d / "sw").rglob("*.json"))
            except FileNotFoundError:   # a folder check before the work makes the folder and removes it
                return False
        return cached
    return None


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    """A 100 s ride's log (two-stage fork: the coupling's Python mode): `replay --verify` of it takes
    ~6 s on a quiet machine (60 s: 3.9 s), so a signal 1.5 s in lands inside the re-simulation
    (a 15 s log's verify had finished before it there once the ride got faster)."""
    from forksim.bike.config import RideConfig
    from forksim.bike.ride import run_ride

    path = tmp_path_factory.mktemp("long") / "long.mcap"
    run_ride(RideConfig(terrain="flat", fork="two-stage", duration_s=100.0), log_path=path, progress=False)
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory, long_log):
    jobs, meta = [], []
    for sig, at in IN_RIDE:
        d = tmp_path_factory.mktemp("sig")
        write(d / "sig.toml", f'at_s = {at!r}\nsignal = "{signal.Signals(sig).name}"\ndamping_n_s_m = 1200.0\n')
        write(d / "older.mcap", b"an earlier ride's log\n")
        argv = ["ride", "--terrain", "flat", "--planar", "--duration-s", f"{at + 1:g}", "--fork",
                "killer:SignallingDamper", "--params", "sig.toml", "--out", "ride.mcap", "--no-progress"]
        jobs.append(Job(argv, d, env=env_with_path(KILLER)))
        meta.append((("ride", sig, at), d, snapshot(d)))
    for name, argv, send, _ in EXTERNAL:
        d = tmp_path_factory.mktemp("ext")
        write(d / "old.toml", "# an earlier calibration\n")
        write(d / "old.png", b"an earlier figure\n")
        write(d / "spec.toml", SPEC)
        write(d / "long.toml", LONG_COURSE)
        (d / "long.mcap").write_bytes(long_log.read_bytes())
        jobs.append(Job(argv, d, send=tuple(send), ready=_ready(argv, d)))
        meta.append((name, d, snapshot(d)))
    for name, cmd in PIPES:
        d = tmp_path_factory.mktemp("pipe")
        (d / "long.mcap").write_bytes(long_log.read_bytes())
        jobs.append(Job([cmd], d, shell=True))
        meta.append((name, d, snapshot(d)))
    return {key: (run, d, before) for run, (key, d, before) in zip(run_jobs(jobs), meta)}


def _ids(cases):
    return [f"{signal.Signals(s).name} at {a:g} s" for s, a in cases]


@pytest.mark.parametrize("sig,at_s", IN_RIDE, ids=_ids(IN_RIDE))
def test_a_signal_in_a_ride_closes_its_log_with_every_step_done(runs, capfd, sig, at_s):
    run, d, before = runs[("ride", sig, at_s)]
    name = f"ride: {signal.Signals(sig).name} at {at_s:g} s"
    partial = partial_path(d / "ride.mcap")

    def closed_log(r):
        if (d / "ride.mcap").exists() or not partial.exists():
            return "the interrupted ride's log is not under its partial name alone"
        if partial.name not in r.out:
            return "stdout does not say where the partial log is"
        log = forksim.log.read(partial)   # closed: no recover needed
        c = log.completion
        if c is None or c.outcome != "interrupted" or c.cause != signal.Signals(sig).name:
            return f"completion marker {c}"
        if abs(c.t_end_s - (at_s - DT_S)) > 1e-9:
            return f"t_end {c.t_end_s} s, the signal came in the step ending at {at_s} s"
        fork = log.channels.get("/fork", {}).get("t_s", np.zeros(0))
        if round(at_s / DT_S) > 1 and (fork.size == 0 or abs(fork[-1] - (at_s - DT_S)) > 1e-9):
            return f"/fork ends at {fork[-1] if fork.size else None} s, not at the last step done"
        if not log.events or log.events[-1].kind != "interrupted":
            return "no 'interrupted' event"
        return None

    judge(CLS, name, run, Expect(128 + sig, (WORDS[sig],), good="interrupted cleanly", check=closed_log),
          before, [d])
    # replay tells the truth: exit 1 in one line, and --allow-incomplete accepts it
    attempt(CLS, f"{name}: replay", ["replay", str(partial), "--json"], capfd, d,
            Expect(1, ("did not run as configured", "interrupted"),
                   check=lambda r: None if json.loads(r.out)["outcome"] == "interrupted" else r.out[:200]))


@pytest.mark.parametrize("name,argv,send,ends", EXTERNAL, ids=[e[0] for e in EXTERNAL])
def test_a_signal_from_outside_ends_the_verb_cleanly(runs, capfd, name, argv, send, ends):
    run, d, before = runs[name]
    check = None
    if argv[0] == "ride" and "--out" in argv:
        def check(r):
            log = forksim.log.read(partial_path(d / "ride.mcap"))
            if log.completion is None or log.completion.outcome != "interrupted":
                return f"completion {log.completion}"
            if log.channels["/fork"]["t_s"][-1] != pytest.approx(log.completion.t_end_s):
                return "the log lacks steps the ride did"
            return None
    judge(CLS, name, run, Expect(128 + ends, (WORDS[ends],), good="interrupted cleanly", check=check), before, [d])
    if argv[0] == "sweep":   # it resumes: what it finished is reused, the table is the uninterrupted one's
        attempt(CLS, f"{name}: resumed", ["sweep", "spec.toml", "--out", "sw", "--no-plots", "--no-progress",
                                          "--json"], capfd, d,
                Expect(0, check=_same_table_as_uninterrupted(d)), extra_roots=())


def _same_table_as_uninterrupted(d):
    def check(run):
        from forksim.cli.main import main as cli

        summary = json.loads(run.out)
        if summary["cached"] < 1 or summary["cached"] + summary["computed"] != summary["cases"]:
            return f"resumed with {summary['cached']} cached, {summary['computed']} computed"
        with __import__("contextlib").chdir(d):
            assert cli(["sweep", "spec.toml", "--out", "fresh", "--cache", "fresh-cache", "--no-plots",
                        "--no-progress", "--json"]) == 0
        for table in ("cases.csv", "designs.csv"):
            if (d / "sw" / table).read_bytes() != (d / "fresh" / table).read_bytes():
                return f"the resumed {table} differs from an uninterrupted sweep's"
        return None
    return check


@pytest.mark.parametrize("name,cmd", PIPES, ids=[p[0] for p in PIPES])
def test_stdout_closed_early_is_quiet_141(runs, name, cmd):
    run, d, before = runs[name]
    judge(CLS, name, run, Expect(141, stderr_lines=0, good="interrupted cleanly",
                                 check=lambda r: None if r.out == "" else f"stdout {r.out!r}"),
          before, [d])
