"""`bench series`: two tasks in a row on one service, judged by the simulator's truth (the plug
goes to the empty socket and back), and the series' truth rule."""

from __future__ import annotations

import pytest

from service.bench.series import run_series, series_truth
from service.bus.loopback import free_port, loopback_config
from service.config import ServiceConfig
from sim.harness.trials import KEPT_PACE, trial_config


def test_the_truth_of_a_series_task_is_the_other_socket():
    assert series_truth("source", "target") and series_truth("target", "source")
    assert not series_truth("target", "target")  # back where it started: not plugged anew
    assert not series_truth("source", None)  # dropped or held
    assert series_truth(None, "target")  # no socket at the start: any socket is the goal


def _lagged(rows) -> bool:
    """A failed task whose loops fell behind the clock (a host short of CPU)."""
    return any(not r["success"] and (r["keep_up"] or 1.0) < KEPT_PACE for r in rows)


@pytest.mark.slow
@pytest.mark.timeout(600)
async def test_two_tasks_in_a_row_on_one_service_move_the_plug_there_and_back():
    # At clock x1. A series that fails runs once more on a fresh service: slower when its loops
    # fell behind the clock (a host short of CPU), at x1 otherwise (the task fails about 1 in 20
    # on this scene). Two failed series fail the test.
    rows, first = [], None
    for attempt in range(2):
        speed = 0.4 if attempt and _lagged(rows) else 1.0
        cfg = trial_config(
            ServiceConfig(bus=loopback_config(free_port())), 3, "power", "random", speed=speed
        )
        rows = await run_series(cfg, 2, timeout_s=60.0)
        if all(r["success"] for r in rows):
            break
        first = [(r["success"], r.get("failure_reason"), r["keep_up"]) for r in rows]
    assert len(rows) == 2
    for r in rows:
        assert r["success"] and r["truth_success"] and not r["false_success"], (r, first)
        assert r["limit_violations"] == 0, r
    assert rows[0]["seated_before"] == "source"
    for a, b in zip(rows, rows[1:], strict=False):
        assert b["seated_before"] == a["seated_after"]  # one world: the next task starts there
