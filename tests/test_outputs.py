"""forksim.outputs: an output path that is an input, sits under a file, or cannot be written is
refused before any work; a name from a spec stays inside its output root; an output is replaced
whole or not at all."""

from __future__ import annotations

import os

import pytest

from forksim import outputs
from forksim.errors import OutputError


def test_an_output_that_is_an_input_is_refused_through_links(tmp_path):
    src = tmp_path / "in.toml"
    src.write_text("x = 1\n")
    (tmp_path / "soft").symlink_to(src)
    os.link(src, tmp_path / "hard")
    for out in (src, tmp_path / "soft", tmp_path / "hard", tmp_path / "." / "in.toml"):
        with pytest.raises(OutputError, match="is the input"):
            outputs.output_file(out, inputs=[src])
    assert src.read_text() == "x = 1\n"
    assert outputs.output_file(tmp_path / "new" / "out.mcap", inputs=[src, None]).parent.is_dir()


def test_a_folder_whose_files_would_overwrite_an_input_is_refused(tmp_path):
    log = tmp_path / "ride.mcap"
    log.write_bytes(b"x")
    with pytest.raises(OutputError, match="would overwrite the input"):
        outputs.output_dir(tmp_path, inputs=[log], files=["ride.mcap"])
    with pytest.raises(OutputError, match="is the input"):
        outputs.output_dir(log, inputs=[log])
    assert outputs.output_dir(tmp_path / "plots", inputs=[log], files=["a.png"]).is_dir()


def test_file_and_folder_mix_ups_and_unwritable_places(tmp_path):
    f = tmp_path / "f"
    f.write_text("")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        outputs.output_file(f / "x" / "y.toml")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        outputs.output_dir(f)
    with pytest.raises(OutputError, match="is a folder; give a file path"):
        outputs.output_file(tmp_path)
    for where in ("/proc/forksim-x/y", "/sys/y"):
        with pytest.raises(OutputError, match="cannot create"):
            outputs.output_file(where)
    assert not list(tmp_path.glob(".forksim-probe-*"))


@pytest.mark.parametrize("name", ["../up", "a/b", "/abs", ".hidden", "..", "", "a b", "c:\\x"])
def test_a_spec_name_cannot_leave_its_root(tmp_path, name):
    with pytest.raises(OutputError, match="sweep.name: must be a plain name"):
        outputs.child(tmp_path, name, what="sweep.name")


def test_plain_names_are_kept():
    assert outputs.child("logs/sweeps", "spool-preload_v2.1", what="x").name == "spool-preload_v2.1"


def test_an_output_is_replaced_whole_or_not_at_all(tmp_path):
    import errno
    import stat

    from forksim.outputs import replacing, write_text

    old = tmp_path / "table.csv"
    old.write_text("the earlier table\n")
    try:
        with replacing(old) as tmp:
            assert tmp.parent == tmp_path and tmp.suffix == ".csv" and tmp != old
            tmp.write_text("half of the new")
            raise OSError(errno.ENOSPC, "No space left on device")
    except OSError as e:
        assert e.filename == str(old) and e.errno == errno.ENOSPC   # named as the output, not the temporary
    assert old.read_text() == "the earlier table\n" and [p.name for p in tmp_path.iterdir()] == ["table.csv"]
    write_text(old, "the new table\n")
    assert old.read_text() == "the new table\n" and [p.name for p in tmp_path.iterdir()] == ["table.csv"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(old.stat().st_mode) == 0o666 & ~umask


def test_a_figure_name_must_end_in_a_type_matplotlib_writes_and_the_type_follows_the_name(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from forksim.errors import UsageError

    with pytest.raises(UsageError, match=r"--plot: '.*x\.sst': a figure's name ends in one of .*\.png"):
        outputs.figure_file(tmp_path / "x.sst", flag="--plot")
    with pytest.raises(UsageError):
        outputs.figure_file(tmp_path / "noext", flag="--plot")
    assert not any(tmp_path.iterdir())                      # refused before anything was written
    fig = plt.figure()
    outputs.save_figure(fig, outputs.figure_file(tmp_path / "f.pdf", flag="--plot"))
    plt.close(fig)
    assert (tmp_path / "f.pdf").read_bytes()[:5] == b"%PDF-"  # the name's type, not the temporary file's
