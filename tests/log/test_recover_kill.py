"""A writer killed mid-ride (SIGKILL), logs cut at many byte offsets, bytes flipped, attachments
damaged: clear errors from the reader, then `recover` keeps every intact chunk and only those."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from numpy.testing import assert_array_equal

import forksim.log
from forksim.cli.main import main as cli
from forksim.errors import LogError
from forksim.log import format as fmt
from forksim.log.format import Completion
from forksim.log.recover import recover
from forksim.log.writer import RideLogWriter, partial_path

import log_synth

HERE = pathlib.Path(__file__).parent
N = 3500


def test_killed_writer_is_recovered(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, str(HERE / "log_synth.py"), str(path)],
                            stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # the writer has committed t = 3 s
        assert line.strip() == "ready", line
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    killed = partial_path(path)
    assert not path.exists() and killed.exists()
    with pytest.raises(LogError, match="truncated"):
        forksim.log.read(killed)
    out = tmp_path / "recovered.mcap"
    report = recover(killed, out)
    with open(out, "rb") as f:  # valid and indexed: mcap's own seeking reader finds the summary
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        n_messages = sum(1 for _ in reader.iter_messages())  # every chunk's CRC checks
    assert summary is not None and len(summary.chunk_indexes) >= 4
    assert n_messages == summary.statistics.message_count
    log = forksim.log.read(out)
    data = log_synth.table(60_000)
    for name, fields in log_synth.CHANNELS.items():
        ch = log.channels[name]
        n = ch["t_ns"].size
        assert n >= 3000 and n % 1000 == 0  # whole committed seconds only, at least [0, 3) s
        assert_array_equal(ch["t_ns"], np.arange(n) * log_synth.DT_NS)
        for j, field in enumerate(fields):
            assert_array_equal(ch[field], data[name][:n, j])
    assert log.config() == {"seed": 7}
    assert log.completion is None and log.recovered["input_complete"] == "False"
    # "up to t = ..." is the last sample kept, as replay reads it (not the last block's first sample)
    last_s = max(float(log.channels[name]["t_ns"][-1]) * 1e-9 for name in log_synth.CHANNELS)
    assert report.end_time_s == pytest.approx(last_s, abs=1e-9)


@pytest.fixture(scope="module")
def whole_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("cut") / "whole.mcap"
    w = RideLogWriter(path, {"ride_config": {"seed": "0"}})
    w.attach(fmt.MODEL_ATTACHMENT, "application/octet-stream", bytes(range(256)) * 40)
    data = log_synth.write_ride(w, N)
    w.close(Completion("finished", N * 1e-3, N))
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    chunks = sorted((c.chunk_start_offset, c.chunk_start_offset + c.chunk_length) for c in summary.chunk_indexes)
    return path, data, chunks, summary


def _write(dst: pathlib.Path, raw: bytes) -> pathlib.Path:
    dst.write_bytes(raw)
    return dst


def _fork(log):
    return log.channels.get("fork", {"t_ns": np.zeros(0, np.int64), "travel_m": np.zeros(0)})


@pytest.mark.parametrize("where", ["in_header", "in_first_chunk", "after_two_chunks", "mid_third_chunk",
                                   "before_footer", "one_byte_short"])
def test_truncated_log_clear_message_then_usable_after_recover(tmp_path, whole_log, capsys, where):
    src, data, chunks, _ = whole_log
    size = src.stat().st_size
    ends = [e for _, e in chunks]  # chunk 0 is the set-up chunk, chunk k >= 1 holds second k - 1
    offset = {"in_header": 20, "in_first_chunk": ends[0] - 100, "after_two_chunks": ends[2] + 3,
              "mid_third_chunk": (ends[2] + ends[3]) // 2, "before_footer": size - 40,
              "one_byte_short": size - 1}[where]
    cut = _write(tmp_path / f"cut_{where}.mcap", src.read_bytes()[:offset])
    assert cli(["replay", str(cut)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(cut) in err[0] and "truncated" in err[0]
    out = tmp_path / "fixed.mcap"
    if where in ("in_header", "in_first_chunk"):
        with pytest.raises(LogError, match="nothing to recover|before the end of its MCAP header"):
            recover(cut, out)
        assert not out.exists()
        return
    report = recover(cut, out)
    seconds = {"after_two_chunks": 2, "mid_third_chunk": 2}.get(where, 4)
    assert report.chunks == seconds + 1 and report.bad_chunks == 0
    n = min(1000 * seconds, N)
    fork = _fork(forksim.log.read(out))
    assert_array_equal(fork["t_ns"], np.arange(n) * log_synth.DT_NS)
    assert_array_equal(fork["travel_m"], data["fork"][:n, 0])


def test_recover_refuses_non_mcap_existing_output_and_same_file(tmp_path, whole_log):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 100)
    with pytest.raises(LogError, match="not an MCAP file"):
        recover(junk, tmp_path / "out.mcap")
    with pytest.raises(LogError, match="is the input"):
        recover(whole_log[0], whole_log[0])
    (tmp_path / "taken.mcap").write_bytes(b"keep me")
    with pytest.raises(LogError, match="exists; recover never replaces a file"):
        recover(whole_log[0], tmp_path / "taken.mcap")
    assert (tmp_path / "taken.mcap").read_bytes() == b"keep me"


def test_nothing_recovered_exits_1(tmp_path, whole_log, capsys):
    src, _, chunks, _ = whole_log
    cut = _write(tmp_path / "setup_only.mcap", src.read_bytes()[:chunks[1][0] + 10])  # the set-up chunk only
    assert cli(["recover", str(cut), "-o", str(tmp_path / "out.mcap")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing to recover" in err[0]
    assert not (tmp_path / "out.mcap").exists()


def test_a_damaged_chunk_is_reported_and_skipped_by_recover(tmp_path, whole_log):
    src, data, chunks, _ = whole_log
    raw = bytearray(src.read_bytes())
    raw[(chunks[2][0] + chunks[2][1]) // 2] ^= 0xFF  # a byte inside the chunk of the second simulated second
    bad = _write(tmp_path / "bad.mcap", bytes(raw))
    with pytest.raises(LogError, match=r"bad\.mcap: corrupt MCAP log"):
        forksim.log.read(bad)
    report = recover(bad, tmp_path / "fixed.mcap")
    assert report.bad_chunks == 1 and report.chunks == len(chunks) - 1 and report.was_complete
    log = forksim.log.read(tmp_path / "fixed.mcap")
    keep = np.r_[0:1000, 2000:N]  # the second simulated second is lost with its chunk
    assert_array_equal(_fork(log)["t_ns"], keep * log_synth.DT_NS)
    assert_array_equal(_fork(log)["travel_m"], data["fork"][keep, 0])
    assert log.completion.outcome == "finished" and log.recovered["bad_chunks"] == "1"


@pytest.mark.parametrize("complete", [True, False], ids=["whole file", "killed file"])
def test_bit_flips_in_the_first_chunk_lose_only_that_chunk(tmp_path, whole_log, complete):
    """50 seeded offsets across the first chunk (its header and length included): every later chunk
    is kept, decoded through the summary's channels (whole file) or the channel table (killed)."""
    src, data, chunks, _ = whole_log
    raw0 = src.read_bytes()
    if not complete:
        raw0 = raw0[:chunks[-1][1]]  # no summary, no footer: as a killed writer leaves it
    start, end = chunks[0]
    rng = np.random.default_rng(11)
    offsets = np.unique(np.r_[start + np.arange(0, 12), rng.integers(start, end, 44)])[:50]
    assert offsets.size == 50
    rebuilt = 0
    for k, off in enumerate(offsets):
        raw = bytearray(raw0)
        raw[int(off)] ^= 1 << int(rng.integers(0, 8))
        bad = _write(tmp_path / f"flip{k}.mcap", bytes(raw))
        out = tmp_path / f"fixed{k}.mcap"
        report = recover(bad, out)
        log = forksim.log.read(out)
        for name, fields in log_synth.CHANNELS.items():  # every second of telemetry survives
            ch = log.channels[name]
            assert_array_equal(ch["t_ns"], np.arange(N) * log_synth.DT_NS, err_msg=f"offset {off}")
            assert_array_equal(ch[fields[0]], data[name][:, 0])
        assert report.chunks >= len(chunks) - 1 and report.undecodable == 0, (off, report)
        if report.bad_chunks and not complete:  # the channels and schemas of the lost chunk were rebuilt
            assert report.rebuilt_schemas >= len(log_synth.CHANNELS)
        rebuilt += report.rebuilt_schemas
        out.unlink()
        bad.unlink()
    assert (rebuilt > 0) == (not complete)  # a whole file has every schema in its summary


def test_a_corrupt_attachment_fails_the_read_and_is_dropped_by_recover(tmp_path, whole_log):
    src, data, _, summary = whole_log
    (index,) = [a for a in summary.attachment_indexes if a.name == fmt.MODEL_ATTACHMENT]
    raw = bytearray(src.read_bytes())
    raw[index.offset + index.length - 100] ^= 0x10  # inside the attachment's data
    bad = _write(tmp_path / "att.mcap", bytes(raw))
    with pytest.raises(LogError, match=r"att\.mcap: attachment 'model\.mjb' is corrupt"):
        forksim.log.read(bad)
    report = recover(bad, tmp_path / "fixed.mcap")
    assert report.bad_attachments == 1 and report.attachments == 0 and report.bad_chunks == 0
    log = forksim.log.read(tmp_path / "fixed.mcap")
    assert fmt.MODEL_ATTACHMENT not in log.attachments
    assert_array_equal(_fork(log)["travel_m"], data["fork"][:, 0])


def test_an_intact_attachment_is_copied_with_a_checked_crc(tmp_path, whole_log):
    report = recover(whole_log[0], tmp_path / "copy.mcap")
    log = forksim.log.read(tmp_path / "copy.mcap")
    assert report.attachments == 1 and log.attachments[fmt.MODEL_ATTACHMENT] == bytes(range(256)) * 40
