"""q̇ = J⁻¹ẋ: the Jacobian's reference frame against finite differences of FK, damping only
near singularities, whole-vector velocity scaling, and the joint position-limit rule."""

import numpy as np
import pinocchio as pin
import pytest

from service.control.config import DiffIkConfig
from service.control.diff_ik import DiffIk, damped_pseudoinverse
from service.kinematics.jaco import HOME_RAD, ArmModel

MODEL = ArmModel()
DT = 0.01


def _random_q(rng):
    return np.clip(
        HOME_RAD + rng.uniform(-0.8, 0.8, 6), MODEL.lower_rad + 0.1, MODEL.upper_rad - 0.1
    )


@pytest.mark.parametrize("seed", range(10))
def test_jacobian_is_world_aligned_at_ee_origin(seed):
    """[v; ω] in world axes: v = d p_world / dt, ω = vee(Ṙ Rᵀ), by central differences."""
    rng = np.random.default_rng(seed)
    q, qd = _random_q(rng), rng.normal(size=6)
    h = 1e-6
    Tp, Tm = MODEL.forward_kinematics(q + h * qd), MODEL.forward_kinematics(q - h * qd)
    v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
    w = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)
    np.testing.assert_allclose(MODEL.jacobian_world(q) @ qd, np.concatenate([v, w]), atol=1e-5)


@pytest.mark.parametrize("seed", range(10))
def test_exact_inverse_away_from_singularities(seed):
    rng = np.random.default_rng(seed)
    q = _random_q(rng)
    J = MODEL.jacobian_world(q)
    if np.linalg.svd(J, compute_uv=False)[-1] < 0.05:
        pytest.skip("near a singularity")
    ik = DiffIk(MODEL, DiffIkConfig(limit_margin_rad=0.0, limit_horizon_s=0.0), DT)
    twist = rng.normal(size=6) * [0.02, 0.02, 0.02, 0.05, 0.05, 0.05]
    cmd = ik.solve(q, twist)
    assert not cmd.scaled and cmd.limited == ()
    np.testing.assert_allclose(J @ cmd.qdot_radps, twist, atol=1e-9)


def test_damping_grows_only_as_sigma_falls():
    s0, lam = 0.1, 0.05
    for sigma, expect_exact in ((0.2, True), (0.1, True), (0.05, False), (0.0, False)):
        J = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, sigma])
        pinv, smin = damped_pseudoinverse(J, s0, lam)
        assert smin == pytest.approx(sigma)
        gain = pinv[5, 5]
        if expect_exact:
            assert gain == pytest.approx(1.0 / sigma)
        else:
            lam2 = lam**2 * (1 - (sigma / s0) ** 2)
            assert gain == pytest.approx(sigma / (sigma**2 + lam2))
            assert gain <= 1.0 / (2 * np.sqrt(lam2)) + 1e-9  # bounded: max of σ/(σ²+λ²)


def test_near_singular_arm_stays_bounded():
    """Stretched straight up (joints 2, 3 at π) the Jacobian loses rank: the command stays
    finite and within limits."""
    q = HOME_RAD.copy()
    q[1], q[2] = np.pi, np.pi
    ik = DiffIk(MODEL, DiffIkConfig(), DT)
    cmd = ik.solve(q, np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0]))
    assert np.isfinite(cmd.qdot_radps).all()
    assert np.all(np.abs(cmd.qdot_radps) <= MODEL.velocity_limits_radps + 1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_velocity_scaling_keeps_direction(seed):
    rng = np.random.default_rng(seed)
    q = _random_q(rng)
    cfg = DiffIkConfig(limit_margin_rad=0.0, limit_horizon_s=0.0)
    ik = DiffIk(MODEL, cfg, DT)
    twist = rng.normal(size=6) * 3.0
    cmd = ik.solve(q, twist)
    vmax = MODEL.velocity_limits_radps * 0.95
    assert np.all(np.abs(cmd.qdot_radps) <= vmax + 1e-12)
    assert cmd.scaled
    if cmd.limited == ():
        pinv, _ = damped_pseudoinverse(
            MODEL.jacobian_world(q), cfg.sigma_threshold, cfg.max_damping
        )
        unscaled = pinv @ twist
        cos = (
            cmd.qdot_radps @ unscaled / (np.linalg.norm(cmd.qdot_radps) * np.linalg.norm(unscaled))
        )
        assert cos == pytest.approx(1.0, abs=1e-9)
        assert np.max(np.abs(cmd.qdot_radps) / vmax) == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(30))
def test_never_crosses_a_position_limit_within_a_period(seed):
    """Joints placed at or near their limits, random large twists: q + q̇·dt stays inside."""
    rng = np.random.default_rng(seed)
    cfg = DiffIkConfig()
    q = _random_q(rng)
    for i in rng.choice(6, size=2, replace=False):
        edge = MODEL.upper_rad[i] if rng.random() < 0.5 else MODEL.lower_rad[i]
        q[i] = edge - np.sign(edge) * rng.uniform(0.0, 0.05)
        q[i] = np.clip(q[i], MODEL.lower_rad[i], MODEL.upper_rad[i])
    ik = DiffIk(MODEL, cfg, DT)
    for _ in range(5):
        cmd = ik.solve(q, rng.normal(size=6))
        q_next = q + cmd.qdot_radps * DT
        inside = (q_next <= MODEL.upper_rad) & (q_next >= MODEL.lower_rad)
        # a joint already inside the margin may only move back towards the middle
        assert inside.all() or np.all(np.abs(q_next - q)[~inside] < 1e-12)
        assert np.all(np.abs(cmd.qdot_radps) <= MODEL.velocity_limits_radps)


def test_joint_at_limit_gets_no_velocity_towards_it_others_still_work():
    q = HOME_RAD.copy()
    q[1] = MODEL.upper_rad[1]
    ik = DiffIk(MODEL, DiffIkConfig(), DT)
    J = MODEL.jacobian_world(q)
    twist = J @ np.array([0.0, 0.3, 0.1, 0.0, 0.0, 0.0])  # asks joint 2 to go up
    cmd = ik.solve(q, twist)
    assert cmd.qdot_radps[1] <= 0.0
    assert 1 in cmd.limited
    assert np.linalg.norm(J @ cmd.qdot_radps) > 0.0
