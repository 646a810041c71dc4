"""Planned pose moves: the IK solution reached soonest among those with headroom to the joint
limits. Checked by forward kinematics (the same pose), against a brute-force search over many
more seeds (no solution with headroom it finds is reached notably sooner), and against the
nearest-joints solution (never slower when that one has headroom)."""

import numpy as np
import pytest

from service.control.config import IkConfig, TrajectoryConfig
from service.control.ik import PoseIk
from service.control.planned import (
    fastest_solution,
    headroom_rad,
    turn_variants,
    unwrap_towards,
)
from service.control.trajectory import JointTrajectory
from service.kinematics.jaco import HOME_RAD, ArmModel

MODEL = ArmModel()
CFG = TrajectoryConfig()


class _FromSeed(PoseIk):
    def seeds(self, q_current):
        return [np.clip(q_current, self.lo, self.hi)]


def _duration(q0, q1):
    return JointTrajectory(q0, q1, MODEL.velocity_limits_radps, CFG).duration_s


def _rot_err(Ra, Rb):
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))


def _target(seed):
    """A pose with the hand turned far from HOME's (like HOME -> pre-grasp: wrist joints move)."""
    rng = np.random.default_rng(seed)
    dq = rng.uniform(-0.6, 0.6, 6)
    dq[3:] = rng.choice([-1, 1], 3) * rng.uniform(1.5, 2.8, 3)
    q = np.clip(HOME_RAD + dq, MODEL.lower_rad + 0.1, MODEL.upper_rad - 0.1)
    return MODEL.forward_kinematics(q)


@pytest.mark.parametrize("seed", range(6))
def test_fastest_solution_reaches_the_pose_no_slower_than_any_other_found(seed):
    T = _target(seed)
    ik = PoseIk(ArmModel(), IkConfig())
    res = fastest_solution(T, HOME_RAD, ik, MODEL, CFG)
    assert res.success, res.reason
    T_got = MODEL.forward_kinematics(res.q_rad)
    assert np.linalg.norm(T_got[:3, 3] - T[:3, 3]) < 1e-4
    assert _rot_err(T_got[:3, :3], T[:3, :3]) < 1e-3
    assert MODEL.within_limits(res.q_rad)
    best = _duration(HOME_RAD, res.q_rad)
    roomy = headroom_rad(res.q_rad, ik) >= ik.cfg.headroom_rad
    nearest = ik.solve(T, HOME_RAD).q_rad
    if headroom_rad(nearest, ik) >= ik.cfg.headroom_rad:
        assert roomy and best <= _duration(HOME_RAD, nearest) + 1e-6
    # a much wider search (80 seeds of another seed sequence, every turn of the continuous
    # joints) finds no solution with headroom notably sooner, and none with headroom when the
    # choice has none
    wide = PoseIk(ArmModel(), IkConfig(random_seeds=80, seed=seed + 100))
    single = _FromSeed(ArmModel(), IkConfig())
    for r in (single.solve(T, s) for s in wide.seeds(HOME_RAD)[2:]):
        if not r.success:
            continue
        for q in turn_variants(r.q_rad, HOME_RAD, wide):
            if headroom_rad(q, wide) >= ik.cfg.headroom_rad:
                assert roomy
                assert best <= _duration(HOME_RAD, q) + 0.35, (best, _duration(HOME_RAD, q))


def test_unwrap_keeps_the_pose_and_takes_the_short_turn():
    ik = PoseIk(ArmModel(), IkConfig())
    q = HOME_RAD.copy()
    q[[0, 3, 5]] -= 2 * np.pi * np.array([1, 1, 0]) - np.array([0.3, -0.2, 0.0])
    u = unwrap_towards(q, HOME_RAD, ik)
    np.testing.assert_allclose(MODEL.forward_kinematics(u), MODEL.forward_kinematics(q), atol=1e-9)
    assert np.all(np.abs(u - HOME_RAD)[ik.continuous] <= np.pi)
    np.testing.assert_allclose(u[~ik.continuous], q[~ik.continuous])


def test_an_unreachable_pose_is_a_failure_not_a_bad_solution():
    T = np.eye(4)
    T[:3, 3] = (2.0, 0.0, 0.5)
    res = fastest_solution(T, HOME_RAD, PoseIk(ArmModel(), IkConfig(random_seeds=2)), MODEL, CFG)
    assert not res.success and res.position_error_m > 0.5


def test_a_solution_at_a_joint_limit_gives_way_to_one_with_room_to_move_on():
    """The nearest solution has a continuous joint a few tenths of a radian from the model's
    2π: the choice is another turn or branch with every joint ``headroom_rad`` inside."""
    ik = PoseIk(ArmModel(), IkConfig())
    q = HOME_RAD.copy()
    q[3] = MODEL.upper_rad[3] - 0.2
    T = MODEL.forward_kinematics(q)
    nearest = ik.solve(T, HOME_RAD).q_rad
    assert headroom_rad(nearest, ik) < ik.cfg.headroom_rad  # the trap is real
    res = fastest_solution(T, HOME_RAD, ik, MODEL, CFG)
    assert res.success and headroom_rad(res.q_rad, ik) >= ik.cfg.headroom_rad
    np.testing.assert_allclose(MODEL.forward_kinematics(res.q_rad), T, atol=1e-4)
