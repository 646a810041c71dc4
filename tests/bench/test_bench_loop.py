"""`bench loop`'s figures from known stamps (the run itself is a benchmark, not a test)."""

from __future__ import annotations

import pytest

from service.bench.loop import spacing_figures, stamp_figures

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
