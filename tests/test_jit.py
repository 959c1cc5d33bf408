"""forksim.jit: the numba cache lives in one digest-named directory under NUMBA_CACHE_DIR (or the
user's or the system's cache), survives two processes compiling at once, sets a damaged entry
aside and compiles it afresh, a read-only system (even one with no usable temporary directory)
compiles in memory without a word, and a second install sharing the folder is not taken for the
first (the ride's "kernels compiled" stamp is keyed to install_key)."""

import os
import pathlib
import pickle
import random
import resource
import shutil
import subprocess
import sys
import textwrap
import time

import pytest

from forksim import jit

# A child that compiles and runs two of forksim's compiled functions (small ones: quick to build)
# and reports where they were cached and whether they came from the cache.
CHILD = textwrap.dedent("""
    import json, os, sys, tempfile
    if os.environ.get("TEST_TEMPDIR"):       # a system temporary directory that cannot be written
        tempfile.tempdir = os.environ["TEST_TEMPDIR"]
    import numpy as np
    from forksim import jit
    from forksim.fork.springs import CoilSpring, spring_law
    from forksim.bike import tire
    law = CoilSpring(rate_n_m=9000.0, preload_n=80.0).compiled_law()
    f, k, ok = spring_law(law, 0.03)
    area = tire._invert_area(0.5, np.linspace(0.0, 1.0, 11), np.linspace(0.0, 0.1, 11))
    hits = sum(sum(d.stats.cache_hits.values()) for d in (spring_law, tire._invert_area))
    misses = sum(sum(d.stats.cache_misses.values()) for d in (spring_law, tire._invert_area))
    print(json.dumps(dict(where=jit.cache_location(), f=f, k=k, ok=ok, area=area, hits=hits, misses=misses)))
""")


def _child(env_extra: dict, cwd, code: str = CHILD, preexec=None) -> subprocess.Popen:
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    env.update(env_extra)
    return subprocess.Popen([sys.executable, "-c", code], env=env, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=preexec)


def _result(p: subprocess.Popen) -> tuple[dict, str]:
    import json
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1]), err


def test_two_processes_compiling_at_once_leave_a_cache_a_third_loads(tmp_path):
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "nb"), "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    a, b = _child(env, tmp_path), _child(env, tmp_path)       # both start on an empty cache
    ra, _ = _result(a)
    rb, _ = _result(b)
    for r in (ra, rb):
        assert r["where"] == str(tmp_path / "nb" / f"forksim-{jit.sources_digest()}")
        assert r["ok"] and r["f"] == 80.0 + 9000.0 * 0.03 and r["k"] == 9000.0
        assert r["area"] == pytest.approx(0.05)
    where = pathlib.Path(ra["where"])
    files = [p.name for p in where.rglob("*") if p.is_file()]
    assert any(f.endswith(".nbi") for f in files) and any(f.endswith(".nbc") for f in files)
    assert not [f for f in files if ".tmp." in f]              # nothing half-written left behind
    rc, _ = _result(_child(env, tmp_path))
    assert rc["hits"] == 2 and rc["misses"] == 0               # the third process compiles nothing
    assert (rc["f"], rc["area"]) == (ra["f"], ra["area"])


def test_an_unwritable_numba_cache_dir_falls_back_to_a_writable_one(tmp_path):
    # /proc cannot hold directories, even for root: a read-only location without chmod
    env = {"NUMBA_CACHE_DIR": "/proc/forksim-test-cache", "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    r, err = _result(_child(env, tmp_path))
    assert r["where"] == str(tmp_path / "xdg" / "forksim" / f"forksim-{jit.sources_digest()}")
    assert r["misses"] == 2 and err == ""


def test_with_nowhere_to_write_it_compiles_in_memory_silently(tmp_path):
    env = {"NUMBA_CACHE_DIR": "/proc/forksim-a", "XDG_CACHE_HOME": "/proc/forksim-b",
           "TEST_TEMPDIR": "/proc/forksim-c"}
    r, err = _result(_child(env, tmp_path))
    assert r["where"] is None and r["ok"] and r["f"] == 350.0
    assert err == ""


def _no_file_can_grow() -> None:
    """In the child: RLIMIT_FSIZE 0, so no file anywhere can be written, even by root: tempfile then
    finds no usable temporary directory (it writes a few bytes to each candidate to tell)."""
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))


def test_with_no_usable_temporary_directory_it_compiles_in_memory_silently(tmp_path):
    """A hostile user's finding: as `nobody` with no home and /tmp, /var/tmp and the working folder
    read-only, cache_location() raised tempfile's "No usable temporary directory found"."""
    env = {"NUMBA_CACHE_DIR": "/proc/forksim-a", "XDG_CACHE_HOME": "/proc/forksim-b", "HOME": "/proc/forksim-c",
           "TMPDIR": "/proc/forksim-d"}
    probe = _child(env, tmp_path, "import tempfile; tempfile.gettempdir()", _no_file_can_grow)
    _, err = probe.communicate(timeout=60)
    assert probe.returncode != 0 and "No usable temporary directory" in err     # the condition holds
    r, err = _result(_child(env, tmp_path, preexec=_no_file_can_grow))
    assert r["where"] is None and r["ok"] and r["f"] == 350.0 and r["area"] == pytest.approx(0.05)
    assert err == ""


def _cut(data: bytes) -> bytes:
    return data[:len(data) // 2]


def _same_size_garbage(data: bytes) -> bytes:
    return random.Random(8).randbytes(len(data))


@pytest.mark.parametrize("damage", [_cut, _same_size_garbage, lambda data: b""], ids=["cut", "garbage", "empty"])
@pytest.mark.parametrize("suffix", [".nbi", ".nbc"])
def test_a_damaged_entry_is_set_aside_and_compiled_afresh(tmp_path, suffix, damage):
    """spring_law is called from Python, so numba itself reads its entry: damaged, it raised."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "nb"), "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    first, _ = _result(_child(env, tmp_path))
    (entry,) = pathlib.Path(first["where"]).glob(f"*/springs.spring_law-*{suffix}")
    damaged = damage(entry.read_bytes())
    entry.write_bytes(damaged)
    r, err = _result(_child(env, tmp_path))
    assert err == "" and (r["f"], r["k"], r["area"]) == (first["f"], first["k"], first["area"])
    assert r["misses"] == 1 and r["hits"] == 1             # the damaged one compiled again, the other loaded
    (kept,) = entry.parent.glob(f"{entry.name}.damaged-*")  # the damaged file kept, beside
    assert kept.read_bytes() == damaged
    assert jit.whole_pickles(entry.read_bytes())           # and the entry written afresh
    again, _ = _result(_child(env, tmp_path))
    assert again["hits"] == 2 and again["misses"] == 0


def test_whole_pickles_tells_a_cache_entry_from_damage():
    whole = pickle.dumps("0.68.1") + pickle.dumps((b"stamp", {"key": "x.1.nbc"}), protocol=5)
    assert jit.whole_pickles(whole) and jit.whole_pickles(pickle.dumps(None))
    assert not jit.whole_pickles(b"")
    assert not jit.whole_pickles(whole[:-1])                   # cut anywhere: no STOP
    assert not jit.whole_pickles(whole + b"\x00")              # bytes after the last pickle
    assert not jit.whole_pickles(b"." + bytes(20))             # a STOP then garbage
    rng = random.Random(8)
    assert not any(jit.whole_pickles(rng.randbytes(len(whole))) for _ in range(200))


# A child, maybe of another install of forksim: what the ride would say about the kernels in a
# shared cache folder, and whether it would start the second compile process.
RIDE_CHILD = textwrap.dedent("""
    import json
    from forksim.jit import cache_location
    from forksim.bike import ride
    where = cache_location()
    helper = ride.start_fork_compile()
    if helper is not None:
        helper.kill()
        helper.wait()
    print(json.dumps(dict(module=ride.__file__, where=where, note=ride.kernels_note(where),
                          helper=helper is not None)))
""")


def test_a_second_install_sharing_the_cache_folder_compiles_and_says_so(tmp_path):
    """A hostile user's finding: two installs of the same forksim share `forksim-<digest>`, but
    numba's entries depend on the install's path, so the second one's first ride said "loading
    compiled kernels" through its whole compile and never started the second compile process."""
    import forksim
    from forksim.bike import ride

    pkg = pathlib.Path(forksim.__file__).parent
    other = tmp_path / "other-install"
    shutil.copytree(pkg, other / "forksim", ignore=shutil.ignore_patterns("__pycache__"))
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "nb"), "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    folder = tmp_path / "nb" / f"forksim-{jit.sources_digest()}"
    folder.mkdir(parents=True)
    (folder / ride._WARM_STAMP).touch()                        # this install's ride has compiled there
    mine, _ = _result(_child(env, tmp_path, RIDE_CHILD))
    theirs, _ = _result(_child({**env, "PYTHONPATH": str(other)}, tmp_path, RIDE_CHILD))
    assert pathlib.Path(theirs["module"]).is_relative_to(other) and theirs["where"] == mine["where"] == str(folder)
    assert (mine["note"], mine["helper"]) == ("loading compiled kernels", False)
    assert theirs["note"].startswith("compiling kernels: first run after an install") and theirs["helper"]


def test_a_forksim_file_that_compiles_must_be_listed(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "extra.py").write_text("def f(x):\n    return x + 1\n")
    monkeypatch.syspath_prepend(str(pkg))
    import extra
    monkeypatch.setattr(jit, "_package_dir", lambda: pkg.resolve())
    with pytest.raises(RuntimeError, match="extra.py compiles f but is not in"):
        jit.njit(extra.f)


def test_named_indices_are_positions_by_name():
    cols = jit.named_indices("Cols", ("a_m", "b_n"))
    assert (cols.a_m, cols.b_n) == (0, 1) and len(cols) == 2
    with pytest.raises(ValueError, match="repeat"):
        jit.named_indices("Bad", ("a", "a"))


def test_importing_the_damper_leaves_mujoco_out():
    code = "import sys, forksim.damper, forksim.damper.auto, forksim.jit; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


HELPER_PARENT = textwrap.dedent("""
    import time
    from forksim.bike import ride
    helper = ride.start_fork_compile()
    print(helper.pid if helper is not None else -1, flush=True)
    time.sleep(600)
""")


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ", 1)[1][0] != "Z"      # a zombie has exited
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_first_ride_killed_outright_takes_its_compile_helper_with_it(tmp_path):
    """A hostile user's finding: `kill -9` of a first ride left its compile helper (start_fork_compile)
    compiling on for ~20 s, re-parented to init."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "nb"), XDG_CACHE_HOME=str(tmp_path / "xdg"))
    parent = subprocess.Popen([sys.executable, "-c", HELPER_PARENT], env=env, stdout=subprocess.PIPE, text=True)
    try:
        pid = int(parent.stdout.readline())
        assert pid > 0                                         # an empty cache: the helper started
        time.sleep(1.0)                                        # into its imports or its compile
        assert _alive(pid)
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 10.0
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(pid), "the helper outlived the ride killed with SIGKILL"
    finally:
        if parent.poll() is None:
            parent.kill()
