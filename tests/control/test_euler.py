"""The paper's Euler convention and rate matrix (eq. 7) against finite differences."""

import numpy as np
import pytest

from service.control.euler import euler_rate_matrix, matrix_from_rpy, rpy_from_matrix, wrap_angle


def _axis_rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


@pytest.mark.parametrize("seed", range(20))
def test_convention_is_rz_ry_rx_and_round_trips(seed):
    rng = np.random.default_rng(seed)
    rpy = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
    R = _axis_rot(2, rpy[2]) @ _axis_rot(1, rpy[1]) @ _axis_rot(0, rpy[0])
    np.testing.assert_allclose(matrix_from_rpy(rpy), R, atol=1e-12)
    np.testing.assert_allclose(rpy_from_matrix(R), rpy, atol=1e-9)


@pytest.mark.parametrize("seed", range(20))
def test_rate_matrix_gives_body_angular_velocity(seed):
    """ω_body = vee(Rᵀ Ṙ), with Ṙ from a central difference along the rpy rates."""
    rng = np.random.default_rng(100 + seed)
    rpy = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi])
    rates = rng.normal(size=3)
    h = 1e-6
    R = matrix_from_rpy(rpy)
    R_dot = (matrix_from_rpy(rpy + h * rates) - matrix_from_rpy(rpy - h * rates)) / (2 * h)
    W = R.T @ R_dot
    omega_body = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(euler_rate_matrix(rpy[0], rpy[1]) @ rates, omega_body, atol=1e-6)


def test_wrap_angle():
    np.testing.assert_allclose(
        wrap_angle([3 * np.pi / 2, -3 * np.pi / 2, 0.1]), [-np.pi / 2, np.pi / 2, 0.1], atol=1e-12
    )
