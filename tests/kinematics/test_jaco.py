"""The JACO v2 model against independent derivations: the documented home pose, a hand-rolled
chain of homogeneous transforms from the URDF table, finite differences for the Jacobian."""

import math

import numpy as np
import pytest

from service.kinematics.jaco import HOME_RAD, ArmModel, forward_kinematics


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _T(xyz, rpy, theta=0.0):
    T = np.eye(4)
    T[:3, :3] = _rpy(*rpy)
    T[:3, 3] = xyz
    Rz = np.eye(4)
    Rz[:2, :2] = [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]]
    return T @ Rz


# The URDF joint origins of kinova-ros (j2n6s300.xacro), typed in again independently of the model.
TABLE = [
    ((0, 0, 0.15675), (0, math.pi, 0)),
    ((0, 0.0016, -0.11875), (-math.pi / 2, 0, math.pi)),
    ((0, -0.410, 0), (0, math.pi, 0)),
    ((0, 0.2073, -0.0114), (-math.pi / 2, 0, math.pi)),
    ((0, -0.03703, -0.06414), (math.pi / 3, 0, math.pi)),
    ((0, -0.03703, -0.06414), (math.pi / 3, 0, math.pi)),
]


def _fk_by_hand(q):
    T = np.eye(4)
    for (xyz, rpy), qi in zip(TABLE, q, strict=True):
        T = T @ _T(xyz, rpy, qi)
    return T @ _T((0, 0, -0.16), (math.pi, 0, math.pi / 2))


def test_home_pose_matches_the_documented_end_effector_position():
    T = forward_kinematics(HOME_RAD)
    assert np.allclose(T[:3, 3], [0.213, -0.257, 0.507], atol=2e-3)


def test_fk_matches_a_hand_rolled_chain_on_random_joints():
    rng = np.random.default_rng(1)
    m = ArmModel()
    for _ in range(50):
        q = rng.uniform(m.lower_rad, m.upper_rad)
        assert np.allclose(m.forward_kinematics(q), _fk_by_hand(q), atol=1e-9)


def test_arm_straight_up_reaches_the_documented_height():
    # With joints 2 and 3 at 180° the arm stands straight up: about 1.18 m above the base.
    q = np.array([0.0, math.pi, math.pi, 0.0, 0.0, 0.0])
    z = forward_kinematics(q)[2, 3]
    assert 1.0 < z < 1.25


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    m = ArmModel()
    h = 1e-6
    for _ in range(20):
        q = rng.uniform(m.lower_rad + 0.1, m.upper_rad - 0.1)
        J = m.jacobian_world(q)
        T0 = m.forward_kinematics(q)
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            T1 = m.forward_kinematics(q + dq)
            v = (T1[:3, 3] - T0[:3, 3]) / h
            dR = T1[:3, :3] @ T0[:3, :3].T
            w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (2 * h)
            assert np.allclose(J[:3, i], v, atol=1e-5)
            assert np.allclose(J[3:, i], w, atol=1e-5)


def test_limits_follow_the_reference():
    m = ArmModel()
    assert np.allclose(np.degrees(m.lower_rad[1:3]), [47, 19])
    assert np.allclose(np.degrees(m.upper_rad[1:3]), [313, 341])
    assert np.allclose(np.degrees(m.velocity_limits_radps), [36, 36, 36, 48, 48, 48])


@pytest.mark.parametrize("bad", [np.zeros(5), np.full(6, np.nan), [0, 0, 0, 0, 0, np.inf]])
def test_bad_joint_vectors_are_rejected(bad):
    with pytest.raises(ValueError, match="6 finite joint angles"):
        forward_kinematics(np.asarray(bad, dtype=float))
