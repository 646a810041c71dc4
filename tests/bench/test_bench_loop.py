"""`bench loop`'s figures from known stamps (the run itself is a benchmark, not a test)."""

from __future__ import annotations

import asyncio
import gc
import time

import pytest

from service.bench.loop import (
    GcPauses,
    LoopTrace,
    late_tick_causes,
    spacing_figures,
    stamp_figures,
)

MS = 1_000_000


def test_stamp_figures_of_a_schedule_with_one_gap_and_one_lost_message() -> None:
    # 100 Hz for 1 s, the loop missing 40..70 ms (one 40 ms period), message seq 5 lost
    stamps = [k * 10 * MS for k in range(101) if not 4 < k < 8]
    seqs = [k for k in range(len(stamps) + 1) if k != 5]
    f = stamp_figures(stamps, seqs)
    assert f["received"] == 98
    assert f["rate_hz"] == pytest.approx(97 / 1.0)
    assert f["max_gap_ms"] == pytest.approx(40.0)
    assert f["gaps_over_30ms"] == 1
    assert f["jitter_p50_ms"] == pytest.approx(0.0)
    assert f["lost"] == 1


def test_spacing_figures_count_points_closer_than_half_a_period() -> None:
    f = spacing_figures([0, 10 * MS, 19 * MS, 21 * MS, 30 * MS])
    assert f["points"] == 5 and f["min_spacing_ms"] == pytest.approx(2.0)
    assert f["under_5ms"] == 1


def test_late_tick_causes_attribute_the_lateness_to_the_callbacks_in_between() -> None:
    # ticks due every 10 ms; the one due at 20 ms starts at 25 ms, after a 3 ms callback
    # (21-24 ms) and one that ended before its due time; the tick at 30 ms is on time
    stamps = [0, 10 * MS + 100_000, 25 * MS, 30 * MS]
    spans = [
        (15 * MS, 19 * MS, "before"),
        (21 * MS, 24 * MS, "task perception"),
        (24 * MS, 25 * MS, "task control"),  # the tick itself: not a cause
    ]
    # spans on a clock 1000 ms behind the service's: the offset puts them on the same grid
    shifted = [(a - 1000 * MS, b - 1000 * MS, n) for a, b, n in spans]
    r = late_tick_causes(stamps, shifted, offset_ns=1000 * MS)
    assert r["late_ticks"] == 1
    assert r["late_ms_total"] == pytest.approx(5.0)
    assert r["covered_by_other_callbacks"] == pytest.approx(3.0 / 5.0)
    assert r["top_ms"] == {"task perception": 3.0}


async def test_loop_trace_records_the_callbacks_longer_than_its_threshold() -> None:
    trace = LoopTrace(min_ns=500_000)
    trace.install()
    try:
        loop = asyncio.get_running_loop()
        loop.call_soon(time.sleep, 0.002)  # 2 ms: kept
        loop.call_soon(lambda: None)  # short: not kept
        await asyncio.sleep(0.01)
    finally:
        trace.uninstall()
    names = [n for _, _, n in trace.spans]
    assert names.count("sleep") == 1 and "<lambda>" not in " ".join(names)
    a, b, _ = trace.spans[names.index("sleep")]
    assert b - a >= 2 * MS


def test_gc_pauses_count_the_collections_of_each_generation() -> None:
    pauses = GcPauses()
    gc.callbacks.append(pauses)
    try:
        gc.collect(1)
        gc.collect(2)
    finally:
        gc.callbacks.remove(pauses)
    assert pauses.count[1] >= 1 and pauses.count[2] >= 1
    assert pauses.max_ms[2] > 0.0
