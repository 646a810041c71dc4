"""The paper's angle convention and its Euler-rate matrix (eq. 7).

Convention (the one the matrix of eq. 7 belongs to): roll α, pitch β, yaw γ with

    R = Rz(γ) · Ry(β) · Rx(α)

(rotations about the fixed x, then y, then z axes: ROS / tf "RPY"). For this convention the
angular velocity in the rotated (body) frame is ω = E(α, β) · [α̇, β̇, γ̇]ᵀ with E of eq. 7.
"""

from __future__ import annotations

import math

import numpy as np


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """(α, β, γ) [rad] with R = Rz(γ) Ry(β) Rx(α); β in [−π/2, π/2], α, γ in (−π, π]."""
    R = np.asarray(R, dtype=float)
    beta = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(R[2, 0]) < 1.0 - 1e-9:
        alpha = math.atan2(R[2, 1], R[2, 2])
        gamma = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: only α ∓ γ is defined; put it all in α
        gamma = 0.0
        alpha = math.atan2(-R[1, 2], R[1, 1])
    return np.array([alpha, beta, gamma])


def matrix_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(γ) Ry(β) Rx(α) for (α, β, γ) [rad]."""
    a, b, g = (float(v) for v in rpy)
    ca, sa, cb, sb, cg, sg = (
        math.cos(a),
        math.sin(a),
        math.cos(b),
        math.sin(b),
        math.cos(g),
        math.sin(g),
    )
    return np.array(
        [
            [cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa],
            [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa],
            [-sb, cb * sa, cb * ca],
        ]
    )


def euler_rate_matrix(alpha: float, beta: float) -> np.ndarray:
    """The Euler-rate matrix E of eq. 7 (body angular velocity from RPY rates)::

    ⎡1     0        −sin β    ⎤
    ⎢0   cos α   cos β sin α  ⎥
    ⎣0  −sin α   cos β cos α  ⎦
    """
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return np.array([[1.0, 0.0, -sb], [0.0, ca, cb * sa], [0.0, -sa, cb * ca]])


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)
