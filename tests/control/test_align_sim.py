"""Alignment on the simulator (elastic rod, stalls, limits with counters): the ControlNode with
the sim arm driver, the model built from the world's truth (30 Hz, 30 ms late), judged on the
TRUE plug pose and on the controller's own estimate. Trials whose cable is too short to reach
the target from the grasp (``cable_slack_m`` < -5 cm: the world stalls the arm) are skipped."""

from __future__ import annotations

import pytest

from sim.harness.align_world import run_sync_trial

EPS_POS_M, EPS_ROT_RAD = 0.01, 0.02


def _check(r):
    assert r.success, r
    assert r.est_position_error_m < EPS_POS_M and r.est_rotation_error_rad < EPS_ROT_RAD
    # the truth, a few periods after the model the controller saw
    assert r.true_position_error_m < EPS_POS_M * 1.05, r
    assert r.true_rotation_error_rad < EPS_ROT_RAD * 1.05, r
    assert r.velocity_limit_hits == 0 and r.position_limit_hits == 0, r


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize("cable", ["power", "hdmi"])
async def test_alignment_converges_on_20_seeded_worlds(memory_bus, cable):
    done, times = 0, []
    for seed in range(40):
        r = await run_sync_trial(seed, cable, bus=memory_bus, timeout_s=8.0, min_slack_m=-0.05)
        if r.state == "infeasible":
            continue
        _check(r)
        times.append(r.time_s)
        done += 1
        if done == 20:
            break
    assert done == 20
    assert sum(times) / len(times) < (3.0 if cable == "power" else 6.0)


@pytest.mark.parametrize(
    "cable,mass_g", [("power", 20), ("power", 100), ("hdmi", 50), ("hdmi", 100)]
)
async def test_converges_with_a_weight_added_at_the_tip(memory_bus, cable, mass_g):
    r = await run_sync_trial(
        2,
        cable,
        bus=memory_bus,
        tip_mass_kg=mass_g / 1000,
        mass_at_s=0.4,
        timeout_s=15.0,
        min_slack_m=-0.05,
    )
    assert r.state != "infeasible"
    _check(r)
