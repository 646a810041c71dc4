"""Ruckig joint trajectories: start and goal at rest, limits held at every sample, velocity
consistent with the positions (finite differences), over seeded random cases."""

import numpy as np
import pytest

from service.control.config import TrajectoryConfig
from service.control.line import LineProfile
from service.control.trajectory import JointTrajectory, TrajectoryError
from service.kinematics.jaco import HOME_RAD, VELOCITY_LIMITS_RADPS, ArmModel

MODEL = ArmModel()


@pytest.mark.parametrize("seed", range(20))
def test_limits_and_boundary_conditions(seed):
    rng = np.random.default_rng(seed)
    cfg = TrajectoryConfig()
    q0 = HOME_RAD + rng.uniform(-1, 1, 6)
    q1 = HOME_RAD + rng.uniform(-1, 1, 6)
    traj = JointTrajectory(q0, q1, VELOCITY_LIMITS_RADPS, cfg)
    assert traj.duration_s > 0
    ts = np.linspace(0.0, traj.duration_s, 400)
    samples = [traj.at(t) for t in ts]
    pos = np.array([s.position_rad for s in samples])
    vel = np.array([s.velocity_radps for s in samples])
    acc = np.array([s.acceleration_radps2 for s in samples])
    assert np.isfinite(pos).all()
    np.testing.assert_allclose(pos[0], q0, atol=1e-9)
    np.testing.assert_allclose(pos[-1], q1, atol=1e-6)
    np.testing.assert_allclose(vel[[0, -1]], 0.0, atol=1e-6)
    assert np.all(np.abs(vel) <= VELOCITY_LIMITS_RADPS * cfg.velocity_scale + 1e-6)
    assert np.all(np.abs(acc) <= np.array(cfg.max_acceleration_radps2) + 1e-6)
    fd = np.gradient(pos, ts, axis=0)
    np.testing.assert_allclose(fd[1:-1], vel[1:-1], atol=2e-3)


def test_time_optimal_single_joint_matches_the_bang_bang_bound():
    """One joint, a long move: duration ≈ distance/v + v/a + a/j (jerk-limited trapezoid)."""
    cfg = TrajectoryConfig()
    q0 = HOME_RAD.copy()
    q1 = q0.copy()
    q1[0] += 2.0
    traj = JointTrajectory(q0, q1, VELOCITY_LIMITS_RADPS, cfg)
    v = VELOCITY_LIMITS_RADPS[0] * cfg.velocity_scale
    a, j = cfg.max_acceleration_radps2[0], cfg.max_jerk_radps3[0]
    assert traj.duration_s == pytest.approx(2.0 / v + v / a + a / j, rel=1e-3)


def test_bad_input_raises():
    with pytest.raises(TrajectoryError):
        JointTrajectory(np.zeros(6), np.full(6, np.nan), VELOCITY_LIMITS_RADPS, TrajectoryConfig())


@pytest.mark.parametrize("dist,speed", [(0.1, 0.05), (0.002, 0.05), (0.0, 0.05)])
def test_line_profile(dist, speed):
    p = LineProfile(dist, speed, 0.2)
    ts = np.linspace(0, p.duration_s, 200)
    s = np.array([p.at(t).s_m for t in ts])
    v = np.array([p.at(t).speed_mps for t in ts])
    assert s[0] == 0 and s[-1] == pytest.approx(dist)
    assert np.all(np.diff(s) >= -1e-12) and np.all(v <= speed + 1e-12)
    if dist > 0:
        np.testing.assert_allclose(np.gradient(s, ts)[1:-1], v[1:-1], atol=2e-3)
