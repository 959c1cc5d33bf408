"""Faults around the log: a full disk mid-ride, and the log package's own imports."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys

import forksim.log
from forksim.log.recover import recover
from forksim.log.writer import partial_path


def _limit_file_size(limit_bytes: int):
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return preexec


def test_a_full_disk_mid_ride_is_one_line_and_leaves_a_recoverable_log(tmp_path):
    out = tmp_path / "full.mcap"
    older = tmp_path / "older.mcap"
    older.write_bytes(b"an earlier log")
    proc = subprocess.run([sys.executable, "-m", "forksim", "ride", "--terrain", "flat", "--planar", "--fork", "linear",
                           "--duration-s", "10", "--out", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=300, preexec_fn=_limit_file_size(4_000_000),
                          env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})   # no .pyc cut short by the limit
    assert proc.returncode == 1, proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "cannot write the log" in err[0] and str(partial_path(out)) in err[0], proc.stderr
    assert older.read_bytes() == b"an earlier log" and not out.exists()
    report = recover(partial_path(out), tmp_path / "fixed.mcap")  # what reached the disk is still good
    fork = forksim.log.read(tmp_path / "fixed.mcap").channels["/fork"]
    assert report.bad_chunks == 0 and fork["t_s"][-1] >= 1.0


def test_the_log_package_imports_neither_mujoco_nor_numba():
    code = ("import sys, forksim.log, forksim.log.writer, forksim.log.recover, forksim.log.scene;"
            "bad = [m for m in ('mujoco', 'numba', 'forksim.bike', 'forksim.metrics') if m in sys.modules];"
            "print(','.join(bad))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""
