"""The judging rules of the experiments, on constructed records and analytic geometry (no
service): truth verdicts, false successes, limit sums, true alignment errors, speed policy."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from schemas.base import Header
from schemas.geometry import frame_from_x_axis
from schemas.messages import TaskResult
from service.bench.meta import AUTO_MAX, AUTO_MIN, SpeedPolicy
from service.config import ServiceConfig
from service.experiments.plug import summarize
from service.experiments.runs import initial_for
from sim.harness.trials import Trial, make_trial
from sim.harness.verdicts import (
    is_false_success,
    true_alignment_error,
    true_capture_offsets,
    truth_verdict,
)


def _rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _target() -> np.ndarray:
    """A target socket on the wall y = -0.6, facing +y (ARCHITECTURE.md conventions)."""
    return frame_from_x_axis(np.array([0.0, 1.0, 0.0]), np.array([0.1, -0.6, 0.35]))


def _truth(plug_state="held", holding=True, tip=None, vel=0, pos=0, stale=0):
    T_t = _target()
    tip = frame_from_x_axis(-T_t[:3, 0], T_t[:3, 3]) if tip is None else tip
    counters = SimpleNamespace(
        velocity_limit_hits=vel, position_limit_hits=pos, stale_steps=stale, stall_limit_steps=0
    )
    return SimpleNamespace(
        plug_state=SimpleNamespace(value=plug_state),
        gripper_holding=holding,
        T_world_target=T_t,
        T_world_plug_tip=tip,
        counters=counters,
        tip_mass_kg=0.0,
    )


def _result(success: bool, phase="done") -> TaskResult:
    return TaskResult(
        header=Header(stamp_ns=1),
        task_id=1,
        success=success,
        final_phase=phase,
        total_s=12.5 if success else 30.0,
        phase_durations_s={"grasp": 3.0},
        retries={"grasp": 1},
    )


def test_truth_verdict_per_stop_after():
    assert truth_verdict(None, "target", False) is True
    assert truth_verdict(None, "held", True) is False
    assert truth_verdict("insert", "source", False) is False
    assert truth_verdict("grasp", "source", True) is True
    assert truth_verdict("grasp", "source", False) is False
    assert truth_verdict("unplug", "held", True) is True
    assert truth_verdict("unplug", "source", True) is False
    assert truth_verdict("pre_insert", "held", True, 0.004, 5.0) is True
    assert truth_verdict("pre_insert", "held", True, 0.006, 5.0) is False  # off the axis
    assert truth_verdict("pre_insert", "held", True, 0.004, 9.0) is False  # too steep
    assert truth_verdict("pre_insert", "free", False, 0.0, 0.0) is False  # dropped
    assert truth_verdict("initialize", "source", False) is None


def test_false_success_rule():
    assert is_false_success(True, False)
    assert not is_false_success(True, True)
    assert not is_false_success(False, False)
    assert not is_false_success(True, None)  # no truth to contradict it


def test_capture_offsets_against_geometry():
    """A tip 3 mm beside the axis, yawed 5 degrees: radial 3 mm, angle 5 degrees."""
    T_t = _target()
    tip = frame_from_x_axis(_rot_z(5.0) @ -T_t[:3, 0], T_t[:3, 3] + [0.003, 0.02, 0.0])
    radial, angle = true_capture_offsets(_truth(tip=tip))
    assert radial == pytest.approx(0.003, abs=1e-9)
    assert angle == pytest.approx(5.0, abs=1e-6)


def test_alignment_error_against_geometry():
    """The tip at the pre_insert origin (5 cm out) shifted 1 cm up and yawed 10 degrees."""
    T_t = _target()
    origin = T_t[:3, 3] + 0.05 * T_t[:3, 0] + [0, 0, 0.01]
    tip = frame_from_x_axis(_rot_z(10.0) @ -T_t[:3, 0], origin)
    pos, rot = true_alignment_error(_truth(tip=tip), 0.05)
    assert pos == pytest.approx(0.01, abs=1e-9)
    assert rot == pytest.approx(math.radians(10.0), abs=1e-6)


def test_make_trial_counts_a_false_success():
    """The service says done, the truth has the plug still in the hand: a false success."""
    cfg = ServiceConfig()
    t = make_trial(cfg, None, _result(True), _truth("held", vel=3, pos=2, stale=7), None, 1.0, {})
    assert t.success and t.truth_success is False and t.false_success
    assert t.limit_violations == 5 and t.stale_steps == 7
    ok = make_trial(cfg, None, _result(True), _truth("target"), None, 1.0, {})
    assert ok.truth_success and not ok.false_success


def _trial(seed, success, plug_state, vel=0, pos=0, total_s=10.0, failed_phase=None):
    verdict = truth_verdict(None, plug_state, False)
    return Trial(
        seed=seed,
        cable="power",
        initial="middle",
        stop_after=None,
        success=success,
        truth_success=verdict,
        false_success=is_false_success(success, verdict),
        final_phase="done" if success else "failed",
        failed_phase=failed_phase,
        failure_reason="" if success else "x",
        total_s=total_s,
        phase_durations_s={"grasp": total_s / 2},
        phase_start_s={},
        retries={"grasp": 1} if seed % 2 else {},
        velocity_limit_hits=vel,
        position_limit_hits=pos,
        stale_steps=0,
        plug_state=plug_state,
        gripper_holding=False,
        tip_mass_kg=0.0,
        true_tip_radial_m=None,
        true_tip_angle_deg=None,
        wall_s=1.0,
        speed=2.0,
        timing={
            "world_ticks": 90,
            "world_overruns": 10,
            "control_ticks": 80,
            "control_overruns": 20,
        },
    )


def test_summary_of_constructed_trials():
    trials = [
        _trial(0, True, "target", total_s=10.0),
        _trial(1, True, "held", vel=2, total_s=14.0),
        _trial(2, False, "held", pos=1, total_s=30.0, failed_phase="insert"),
        _trial(3, False, "target", total_s=40.0, failed_phase="insert"),
    ]
    s = summarize(trials)
    assert s["trials"] == 4 and s["successes"] == 2
    assert s["truth_successes"] == 2 and s["false_successes"] == 1
    assert s["missed_successes"] == 1  # the service failed, the plug is seated anyway
    assert s["completion_s"]["min"] == 10.0 and s["completion_s"]["max"] == 14.0
    assert s["completion_s"]["mean"] == pytest.approx(12.0)
    assert s["limit_violations"] == 3 and s["failures_by_phase"] == {"insert": 2}
    assert s["retries"] == {"grasp": 2} and s["trials_with_retries"] == 2
    assert s["keep_up"]["min"] == pytest.approx(0.8)  # the slower loop (control: 80 of 100)
    assert summarize([t.to_dict() for t in trials]) == s  # dicts (the JSON) give the same


def test_speed_policy():
    fixed = SpeedPolicy("1.5")
    fixed.update(0.1)
    assert fixed.speed == 1.5
    auto = SpeedPolicy("auto")
    start = auto.speed
    auto.update(0.45)  # half the target keep-up: half the speed
    assert auto.speed == pytest.approx(start * 0.5, rel=0.02)
    for _ in range(20):
        auto.update(0.01)
    assert auto.speed == AUTO_MIN
    for _ in range(40):
        auto.update(1.0)
    assert auto.speed == AUTO_MAX
    assert auto.starved(0.3) and not auto.starved(0.7) and not fixed.starved(0.1)
    for bad in ("fast", "0", "-1", "200"):
        with pytest.raises(SystemExit):
            SpeedPolicy(bad)


def test_initial_policy_cycles():
    assert [initial_for("cycle", i) for i in range(4)] == ["left", "middle", "right", "left"]
    assert initial_for("random", 5) == "random"
