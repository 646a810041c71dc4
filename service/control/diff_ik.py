"""From an end-effector twist to joint velocities: q̇ = J⁻¹ẋ (eq. 9) with damping and limits.

The Jacobian is Pinocchio's frame Jacobian of ``end_effector`` in ``LOCAL_WORLD_ALIGNED``
(``ArmModel.jacobian_world``): ẋ = [v; ω] is the linear velocity of the end effector's origin
and its angular velocity, both in world axes.

Limits, in this order:

1. Joint position limits (the rule): a joint's velocity towards its limit is at most
   (distance to the limit − margin) / max(period, horizon), and zero inside the margin. A joint
   that would break that rule is held at the allowed value and the twist is re-solved with the
   remaining joints, so the others still do what they can. With horizon ≥ period no command
   crosses a limit within the next period.
2. Joint velocity limits: the whole vector is scaled by one factor (its direction is kept).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.control.config import DiffIkConfig
from service.kinematics.jaco import ArmModel


@dataclass(frozen=True)
class JointCommand:
    """qdot_radps: shape (6,); scaled: the velocity limits scaled it; limited: joints held by the
    position-limit rule (indices); sigma_min: smallest singular value of J."""

    qdot_radps: np.ndarray
    scaled: bool
    limited: tuple[int, ...]
    sigma_min: float


def damped_pseudoinverse(
    J: np.ndarray, sigma0: float, lambda_max: float
) -> tuple[np.ndarray, float]:
    """J⁺ = V diag(σᵢ / (σᵢ² + λ²)) Uᵀ, with λ² = 0 for σ_min ≥ σ₀ and
    λ² = λ_max² (1 − (σ_min/σ₀)²) below: damping grows only as the smallest singular value falls.
    Returns (J⁺, σ_min)."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    sigma_min = float(s[-1]) if s.size else 0.0
    lam2 = 0.0 if sigma_min >= sigma0 else lambda_max**2 * (1.0 - (sigma_min / sigma0) ** 2)
    denom = s**2 + lam2
    inv = np.divide(s, denom, out=np.zeros_like(s), where=denom > 1e-12)
    return (Vt.T * inv) @ U.T, sigma_min


def velocity_bounds(
    q: np.ndarray, lower: np.ndarray, upper: np.ndarray, period_s: float, cfg: DiffIkConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint (min, max) velocity [rad/s] allowed by the position-limit rule."""
    horizon = max(period_s, cfg.limit_horizon_s)
    up = np.maximum(upper - cfg.limit_margin_rad - q, 0.0) / horizon
    down = np.minimum(lower + cfg.limit_margin_rad - q, 0.0) / horizon
    return down, up


class DiffIk:
    """Twist → joint velocities for one arm model (one instance per thread)."""

    def __init__(self, model: ArmModel, cfg: DiffIkConfig, period_s: float) -> None:
        self.model = model
        self.cfg = cfg
        self.period_s = period_s
        self.vmax = model.velocity_limits_radps * cfg.velocity_scale

    def solve(self, q: np.ndarray, twist_world: np.ndarray) -> JointCommand:
        """q̇ for the twist [v; ω] (world axes, at the end effector's origin), limits applied."""
        J = self.model.jacobian_world(q)
        return self.solve_with_jacobian(q, J, twist_world)

    def solve_with_jacobian(
        self,
        q: np.ndarray,
        J: np.ndarray,
        twist_world: np.ndarray,
        q_ahead: np.ndarray | None = None,
    ) -> JointCommand:
        """As :meth:`solve` with a Jacobian already computed at q. ``q_ahead``: where the
        joints are by now (q measured some time ago, moved on by the command in force); the
        position-limit rule is taken from there (default q)."""
        cfg = self.cfg
        q_lim = q if q_ahead is None else q_ahead
        lo, hi = velocity_bounds(
            q_lim, self.model.lower_rad, self.model.upper_rad, self.period_s, cfg
        )
        qdot = np.zeros(6)
        free = np.ones(6, dtype=bool)
        sigma_min = 0.0
        for _ in range(6):
            residual = twist_world - J[:, ~free] @ qdot[~free]
            pinv, s_min = damped_pseudoinverse(J[:, free], cfg.sigma_threshold, cfg.max_damping)
            if free.all():
                sigma_min = s_min
            qdot[free] = pinv @ residual
            bad = free & ((qdot > hi + 1e-12) | (qdot < lo - 1e-12))
            if not bad.any():
                break
            qdot[bad] = np.clip(qdot[bad], lo[bad], hi[bad])
            free &= ~bad
            if not free.any():
                break
        qdot = np.clip(qdot, lo, hi)
        return self._scale(qdot, tuple(int(i) for i in np.flatnonzero(~free)), sigma_min)

    def limit_joint_velocity(self, q: np.ndarray, qdot: np.ndarray) -> JointCommand:
        """Apply the position rule (per joint clip) and the velocity scaling to a joint-space
        command (for joint trajectories); ``q``: where the joints are by now (see
        :meth:`solve_with_jacobian`'s ``q_ahead``)."""
        lo, hi = velocity_bounds(
            q, self.model.lower_rad, self.model.upper_rad, self.period_s, self.cfg
        )
        clipped = np.clip(qdot, lo, hi)
        limited = tuple(int(i) for i in np.flatnonzero(np.abs(clipped - qdot) > 1e-12))
        return self._scale(clipped, limited, float("nan"))

    def _scale(self, qdot: np.ndarray, limited: tuple[int, ...], sigma_min: float) -> JointCommand:
        if not np.isfinite(qdot).all():
            return JointCommand(np.zeros(6), True, limited, sigma_min)
        ratio = float(np.max(np.abs(qdot) / self.vmax))
        scaled = ratio > 1.0
        if scaled:
            qdot = qdot / ratio
        return JointCommand(qdot, scaled, limited, sigma_min)
