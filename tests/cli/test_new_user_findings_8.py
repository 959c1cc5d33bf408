"""An eighth new user's findings (a wheel in a fresh venv, run as a service account would), each
held to what the verb must then do."""

from __future__ import annotations

import os
import subprocess
import sys


def test_a_plot_with_a_home_matplotlib_cannot_write_prints_only_its_own_lines(tmp_path):
    # HOME is a file (a service account's /nonexistent, a read-only home): matplotlib could not make
    # ~/.config/matplotlib and warned on stderr in two lines; the command gives it a folder of its own
    home = tmp_path / "home-is-a-file"
    home.write_text("")
    env = {k: v for k, v in os.environ.items() if k not in ("MPLCONFIGDIR", "XDG_CONFIG_HOME")}
    env["HOME"] = str(home)
    run = subprocess.run([sys.executable, "-m", "forksim", "terrain", "flat", "--plot", str(tmp_path / "flat.png")],
                         env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stderr == "", run.stderr
    assert (tmp_path / "flat.png").stat().st_size > 0


def test_a_users_own_matplotlib_folder_is_kept(tmp_path):
    mine = tmp_path / "mpl"
    mine.mkdir()
    env = dict(os.environ, MPLCONFIGDIR=str(mine))
    code = ("import os, sys; sys.argv = ['forksim', '--version']\n"
            "from forksim.cli._environment import matplotlib_config; matplotlib_config(); "
            "print(os.environ['MPLCONFIGDIR'])")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == str(mine), out.stderr
