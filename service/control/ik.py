"""Pose IK of the end effector: damped least squares on Pinocchio's SE(3) log error.

Each seed iterates dq = Jᵀ (J Jᵀ + λ I)⁻¹ e with e = log₆(T_world_ee(q)⁻¹ T_world_target) (the
body error) and J the ``LOCAL`` frame Jacobian of ``end_effector``; steps are capped and q is
clamped inside the joint limits (by a margin). Seeds: the current joints, HOME, then seeded
random configurations. Among the seeds that reach the tolerance the solution nearest the current
joints wins; when none does, the result says failure and the best residual, never a bad solution.

The continuous joints (1, 4, 5, 6: limits ±2π in the model) are moved by ±2π towards the
current joints where the limits allow, so a planned move never spins a wrist a full turn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from service.control.config import IkConfig
from service.kinematics.jaco import HOME_RAD, ArmModel


@dataclass(frozen=True)
class IkResult:
    """success: within tolerance; q_rad: the solution (the best attempt when not success);
    position_error_m / rotation_error_rad: its residual; seeds_tried: how many seeds ran."""

    success: bool
    q_rad: np.ndarray
    position_error_m: float
    rotation_error_rad: float
    seeds_tried: int

    @property
    def reason(self) -> str:
        if self.success:
            return ""
        return (
            f"IK found no solution within tolerance: best residual {self.position_error_m:.4f} m, "
            f"{self.rotation_error_rad:.4f} rad after {self.seeds_tried} seeds"
        )


class PoseIk:
    """IK for one arm model (not thread-safe: build one per thread)."""

    def __init__(self, model: ArmModel, cfg: IkConfig) -> None:
        self.arm = model
        self.cfg = cfg
        self.lo = model.lower_rad + cfg.limit_margin_rad
        self.hi = model.upper_rad - cfg.limit_margin_rad
        self.continuous = (model.upper_rad - model.lower_rad) >= 4 * np.pi - 1e-6

    def seeds(self, q_current: np.ndarray) -> list[np.ndarray]:
        """The current joints, HOME, then ``random_seeds`` seeded random configurations."""
        rng = np.random.default_rng(self.cfg.seed)
        span_lo = np.where(self.continuous, 0.0, self.lo)
        span_hi = np.where(self.continuous, 2 * np.pi, self.hi)
        out = [np.clip(q_current, self.lo, self.hi), np.clip(HOME_RAD, self.lo, self.hi)]
        out += [rng.uniform(span_lo, span_hi) for _ in range(self.cfg.random_seeds)]
        return out

    def solve(self, T_world_target: np.ndarray, q_current: np.ndarray) -> IkResult:
        """IK to the (4, 4) target pose of ``end_effector``; setup errors raise ValueError."""
        T = np.asarray(T_world_target, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ValueError(f"expected a finite (4, 4) target pose, got shape {T.shape}")
        q_current = np.asarray(q_current, dtype=float)
        target = pin.SE3(T[:3, :3], T[:3, 3])
        best: IkResult | None = None
        winners: list[np.ndarray] = []
        seeds = self.seeds(q_current)
        for n, seed in enumerate(seeds, start=1):
            q, pos_err, rot_err = self._descend(target, seed)
            ok = (
                pos_err < self.cfg.position_tolerance_m
                and rot_err < self.cfg.rotation_tolerance_rad
            )
            if ok:
                winners.append(self._unwrap_towards(q, q_current))
            if best is None or pos_err + rot_err < best.position_error_m + best.rotation_error_rad:
                best = IkResult(ok, q, pos_err, rot_err, n)
            if ok and n == 1:
                break  # the current joints already lead to the target: nearest by construction
        assert best is not None
        if not winners:
            return IkResult(
                False, best.q_rad, best.position_error_m, best.rotation_error_rad, len(seeds)
            )
        q_best = min(winners, key=lambda q: float(np.max(np.abs(q - q_current))))
        pos_err, rot_err = self._residual(target, q_best)
        return IkResult(True, q_best, pos_err, rot_err, n)

    def _residual(self, target: pin.SE3, q: np.ndarray) -> tuple[float, float]:
        m, d = self.arm.model, self.arm.data
        pin.framesForwardKinematics(m, d, q)
        err = pin.log6(d.oMf[self.arm.ee_frame_id].actInv(target)).vector
        return float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))

    def _descend(self, target: pin.SE3, q0: np.ndarray) -> tuple[np.ndarray, float, float]:
        m, d, fid, cfg = self.arm.model, self.arm.data, self.arm.ee_frame_id, self.cfg
        q = q0.copy()
        eye = np.eye(6)
        for _ in range(cfg.max_iterations):
            pin.framesForwardKinematics(m, d, q)
            err = pin.log6(d.oMf[fid].actInv(target)).vector
            if (
                np.linalg.norm(err[:3]) < cfg.position_tolerance_m * 0.1
                and np.linalg.norm(err[3:]) < cfg.rotation_tolerance_rad * 0.1
            ):
                break
            pin.computeJointJacobians(m, d, q)
            J = pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL)
            J = pin.Jlog6(d.oMf[fid].actInv(target)) @ J
            dq = J.T @ np.linalg.solve(J @ J.T + cfg.damping * eye, err)
            step = float(np.max(np.abs(dq)))
            if step > cfg.step_max:
                dq *= cfg.step_max / step
            q = np.clip(q + dq, self.lo, self.hi)
        pos_err, rot_err = self._residual(target, q)
        return q, pos_err, rot_err

    def _unwrap_towards(self, q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
        q = q.copy()
        for i in np.flatnonzero(self.continuous):
            k = np.round((q_ref[i] - q[i]) / (2 * np.pi))
            for cand in (
                q[i] + 2 * np.pi * k,
                q[i] + 2 * np.pi * (k - 1),
                q[i] + 2 * np.pi * (k + 1),
            ):
                if self.lo[i] <= cand <= self.hi[i] and abs(cand - q_ref[i]) < abs(q[i] - q_ref[i]):
                    q[i] = cand
        return q
