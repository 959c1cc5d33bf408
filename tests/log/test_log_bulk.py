"""The vectorised message path (forksim.log.bulk) writes the same file as mcap's add_message."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader

from forksim.log import bulk
from forksim.log.writer import RideLogWriter

import log_synth


def _ride_shaped_log(path, n_steps: int) -> None:
    """Blocks, per-sample copies and poses as the ride hands them over (500-step blocks), and events."""
    data = log_synth.table(n_steps)
    pos, quat = log_synth.poses(n_steps)
    t = np.arange(n_steps, dtype=np.int64) * log_synth.DT_NS
    with RideLogWriter(path, {"config": {"json": "{}"}}, flush_period_s=0.3) as w:
        handles = {name: w.add_channel(name, fields) for name, fields in log_synth.CHANNELS.items()}
        for a in range(0, n_steps, 500):
            b = min(a + 500, n_steps)
            for name, h in handles.items():
                w.write_block(h, t[a:b], data[name][a:b])
            # one pose by add_message, the rest in bulk: /tf mixes both in a chunk
            w.write_poses(int(t[a]), log_synth.BODIES, pos[a], quat[a])
            w.write_poses_many(t[a + 10:b:10], log_synth.BODIES, pos[a + 10:b:10], quat[a + 10:b:10])
            w.event(int(t[a]), "lockout", "lockout engaged")


def test_bulk_messages_write_the_same_bytes_as_add_message(tmp_path, monkeypatch):
    fast, plain = tmp_path / "fast.mcap", tmp_path / "plain.mcap"
    _ride_shaped_log(fast, 2300)
    monkeypatch.setattr(bulk.BulkMessages, "_internals_ok", lambda self: False)
    _ride_shaped_log(plain, 2300)
    assert fast.read_bytes() == plain.read_bytes()
    with open(fast, "rb") as f:  # and it is a valid, indexed file holding every message
        reader = make_reader(f)
        n_indexed = sum(reader.get_summary().statistics.channel_message_counts.values())
        assert n_indexed == sum(1 for _ in reader.iter_messages())


def test_bulk_messages_refuse_mismatched_times(tmp_path):
    with RideLogWriter(tmp_path / "x.mcap", {}) as w:
        h = w.add_channel("fork", ("travel_m",))
        b = bulk.BulkMessages(w._mcap)
        if not b.active:
            pytest.skip("the installed mcap's Writer internals differ: add_many uses add_message")
        with pytest.raises(ValueError, match="2 times for 3 payloads"):
            b.add_many(w._channels[h].sample_id, [0, 1], [b"a", b"b", b"c"])
