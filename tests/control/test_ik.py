"""Pose IK: reachable targets are reached (checked by forward kinematics), unreachable ones
are reported as failures, never as a bad solution."""

import numpy as np
import pytest

from service.control.config import IkConfig
from service.control.ik import PoseIk
from service.kinematics.jaco import HOME_RAD, ArmModel

MODEL = ArmModel()


def _rot_err(Ra, Rb):
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("seed", range(15))
def test_reachable_targets_are_reached_within_limits(seed):
    rng = np.random.default_rng(seed)
    q_true = np.clip(
        HOME_RAD + rng.uniform(-1.0, 1.0, 6), MODEL.lower_rad + 0.1, MODEL.upper_rad - 0.1
    )
    T = MODEL.forward_kinematics(q_true)
    res = PoseIk(ArmModel(), IkConfig()).solve(T, HOME_RAD)
    assert res.success, res.reason
    T_got = MODEL.forward_kinematics(res.q_rad)
    assert np.linalg.norm(T_got[:3, 3] - T[:3, 3]) < 1e-4
    assert _rot_err(T_got[:3, :3], T[:3, :3]) < 1e-3
    assert MODEL.within_limits(res.q_rad)


def test_current_joints_seed_gives_the_nearby_solution():
    q = HOME_RAD + 0.05
    res = PoseIk(ArmModel(), IkConfig()).solve(MODEL.forward_kinematics(q), HOME_RAD)
    assert res.success
    np.testing.assert_allclose(res.q_rad, q, atol=1e-3)


@pytest.mark.parametrize("target", [(2.0, 0.0, 0.5), (0.0, 0.0, -1.5), (0.0, 1.3, 0.2)])
def test_unreachable_target_is_a_failure(target):
    T = np.eye(4)
    T[:3, 3] = target
    res = PoseIk(ArmModel(), IkConfig()).solve(T, HOME_RAD)
    assert not res.success
    assert res.position_error_m > 1e-4
    assert "no solution" in res.reason
    # what it reports is the truth about its best attempt
    got = MODEL.forward_kinematics(res.q_rad)[:3, 3]
    assert np.linalg.norm(got - np.array(target)) > 0.1


def test_bad_target_raises():
    with pytest.raises(ValueError, match="finite"):
        PoseIk(ArmModel(), IkConfig()).solve(np.full((4, 4), np.nan), HOME_RAD)
