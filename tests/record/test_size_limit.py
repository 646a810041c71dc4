"""A recording that reaches ``max_size_mb`` is closed as a valid file; the rest is counted."""

from __future__ import annotations

import asyncio

import numpy as np
from mcap.reader import make_reader

from schemas.base import Header
from schemas.messages import CableCloud
from service.record.config import RecordConfig
from service.record.recorder import Recorder


async def test_the_file_is_closed_readable_at_its_limit_and_later_messages_counted(
    bus, tmp_path
) -> None:
    pub = bus.publisher("perception/cable_cloud", CableCloud)
    path = tmp_path / "limited.mcap"
    opts = RecordConfig(max_size_mb=1.0)
    rec = Recorder(bus, bus.clock, ["perception/**"], path=path, options=opts).start()
    pts = np.random.default_rng(0).random((20_000, 3), dtype=np.float32)  # 240 kB a message
    n = 40
    for i in range(n):
        pub.put(CableCloud(header=Header(stamp_ns=i), found=True, points_m=pts))
        await asyncio.sleep(0.03)
    stats = rec.close()
    assert stats["received"] == n
    assert stats["dropped_size"] > 0 and stats["written"] + stats["dropped_size"] == n
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    counts = summary.statistics.channel_message_counts
    raw = [cid for cid, ch in summary.channels.items() if ch.topic == "perception/cable_cloud"]
    assert counts[raw[0]] == stats["per_key"]["perception/cable_cloud"] < n
