"""The alignment laws on their own: zero at alignment, the paper's terms (eqs. 5–8) on simple
offsets, the tip servo's lever-arm mapping by integrating the end effector, the limits."""

import numpy as np
import pinocchio as pin
import pytest
from control_harness import socket_frame, tip_in_ee

from service.control.alignment import PaperPd, TipServo, deviation, limit_twist, pre_insert_pose
from service.control.config import AlignConfig
from service.control.euler import matrix_from_rpy


def _pose(rpy, p):
    T = np.eye(4)
    T[:3, :3] = matrix_from_rpy(rpy)
    T[:3, 3] = p
    return T


T_WORLD_EE = _pose([np.pi, 0.1, -np.pi / 2], [0.1, -0.3, 0.35])


@pytest.mark.parametrize("law", [PaperPd, TipServo])
def test_zero_twist_when_aligned(law):
    T_ee_ct = tip_in_ee("power")
    twist, scaled = law(AlignConfig()).twist(T_WORLD_EE, T_ee_ct, T_ee_ct, 0.0)
    np.testing.assert_allclose(twist, 0.0, atol=1e-12)
    assert not scaled


def test_paper_translation_term_is_kp_delta_over_dt_in_ee_frame():
    cfg = AlignConfig(kp=2.0, kd=0.2, execution_time_s=1.0)
    T_ee_ct = tip_in_ee("power")
    T_ee_pre = T_ee_ct.copy()
    T_ee_pre[:3, 3] += [0.01, -0.02, 0.005]
    twist, _ = PaperPd(cfg).twist(T_WORLD_EE, T_ee_pre, T_ee_ct, 0.0)
    np.testing.assert_allclose(
        twist[:3], T_WORLD_EE[:3, :3] @ (2.0 * np.array([0.01, -0.02, 0.005]))
    )
    np.testing.assert_allclose(twist[3:], 0.0, atol=1e-12)


def test_paper_rotation_term_about_one_axis():
    """A yaw offset Δγ alone: E(0, 0) = I, so ω_ee = Kp Δγ ẑ_ee (eq. 7)."""
    cfg = AlignConfig()
    T_ee_ct = _pose([0, 0, 0], [0.2, 0, 0])
    T_ee_pre = _pose([0, 0, 0.1], [0.2, 0, 0])
    twist, _ = PaperPd(cfg).twist(np.eye(4), T_ee_pre, T_ee_ct, 0.0)
    np.testing.assert_allclose(twist, [0, 0, 0, 0, 0, 0.2], atol=1e-12)


def test_paper_derivative_term_uses_filtered_difference():
    cfg = AlignConfig(kp=0.0, kd=1.0, derivative_filter_s=0.0)
    law = PaperPd(cfg)
    T_ee_ct = _pose([0, 0, 0], [0.2, 0, 0])
    law.twist(np.eye(4), _pose([0, 0, 0], [0.2, 0.0, 0]), T_ee_ct, 0.0)
    twist, _ = law.twist(np.eye(4), _pose([0, 0, 0], [0.2, 0.01, 0]), T_ee_ct, 0.1)
    np.testing.assert_allclose(twist[:3], [0, 0.1, 0], atol=1e-12)  # ė = 0.01 m / 0.1 s


@pytest.mark.parametrize("seed", range(10))
def test_tip_servo_moves_the_tip_straight_through_the_lever_arm(seed):
    """Integrate the end effector by the commanded twist for a short time and look at where the
    rigidly held tip went: it moved along e_p and rotated about R_ct·log(R_ct_pre)."""
    rng = np.random.default_rng(seed)
    cfg = AlignConfig(
        tip_kp_linear=1.0, tip_kp_angular=1.0, tip_kd=0.0, max_linear_mps=100, max_angular_radps=100
    )
    T_ee_ct = tip_in_ee("hdmi")
    T_world_ct = T_WORLD_EE @ T_ee_ct
    T_world_pre = T_world_ct @ _pose(rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.1, 0.1, 3))
    T_ee_pre = np.linalg.inv(T_WORLD_EE) @ T_world_pre
    twist, _ = TipServo(cfg).twist(T_WORLD_EE, T_ee_pre, T_ee_ct, 0.0)
    h = 1e-5
    T_next = np.eye(4)
    T_next[:3, :3] = pin.exp3(twist[3:] * h) @ T_WORLD_EE[:3, :3]
    T_next[:3, 3] = T_WORLD_EE[:3, 3] + twist[:3] * h
    tip_next = T_next @ T_ee_ct
    v_tip = (tip_next[:3, 3] - T_world_ct[:3, 3]) / h
    np.testing.assert_allclose(v_tip, T_world_pre[:3, 3] - T_world_ct[:3, 3], atol=1e-4)
    w_tip = pin.log3(tip_next[:3, :3] @ T_world_ct[:3, :3].T) / h
    want = T_world_ct[:3, :3] @ pin.log3(T_world_ct[:3, :3].T @ T_world_pre[:3, :3])
    np.testing.assert_allclose(w_tip, want, atol=1e-4)


@pytest.mark.parametrize("seed", range(10))
def test_limit_twist_scales_whole_vector(seed):
    rng = np.random.default_rng(seed)
    tw = rng.normal(size=6) * 3
    out, scaled = limit_twist(tw, 1.5, 0.6)
    assert np.linalg.norm(out[:3]) <= 1.5 + 1e-12 and np.linalg.norm(out[3:]) <= 0.6 + 1e-12
    assert scaled == (np.linalg.norm(tw[:3]) > 1.5 or np.linalg.norm(tw[3:]) > 0.6)
    np.testing.assert_allclose(out / np.linalg.norm(out), tw / np.linalg.norm(tw))


def test_pre_insert_is_in_front_of_the_socket_pointing_into_the_wall():
    S = socket_frame(0.1, 0.35)
    P = pre_insert_pose(S, 0.05)
    np.testing.assert_allclose(P[:3, 3], S[:3, 3] + [0, 0.05, 0])
    np.testing.assert_allclose(P[:3, 0], [0, -1, 0], atol=1e-12)
    assert abs(P[2, 1]) < 1e-12 and P[2, 2] > 0  # y horizontal, z up
    dev = deviation(np.linalg.inv(P) @ P)
    assert dev.position_error_m == 0 and dev.rotation_error_rad == 0
