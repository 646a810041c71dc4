"""Planned joint motions: IK in a worker thread, then a Ruckig trajectory from where the arm is.

While the IK runs the loop commands zero (the arm holds); when it ends, the trajectory starts
from the joints measured at that tick, so a goal that replaced a moving one starts from rest
where the arm actually stopped.

A pose has several IK solutions (the JACO's elbow and wrist branches, the continuous joints'
turns). The joints nearest the current ones are not the fastest to reach: the move's duration
is set by the slowest joint against its own limit (the wrist joints are faster than 1–3). So
:func:`fastest_solution` descends from every seed of the IK and keeps the solution whose Ruckig
trajectory from the current joints is shortest, among those that leave the joints room to move
on (a pre-grasp with a wrist joint at its limit cannot descend).
"""

from __future__ import annotations

import asyncio

import numpy as np

from service.control.config import TrajectoryConfig
from service.control.ik import IkResult, PoseIk
from service.control.motions import JointMotion, Motion, MotionState, Step, Tick
from service.control.trajectory import JointTrajectory, TrajectoryError
from service.kinematics.jaco import ArmModel


class JointGoalMotion(Motion):
    """A Ruckig trajectory to fixed joints (``move_joints``), planned at the first tick."""

    def __init__(self, q_goal: np.ndarray, model: ArmModel, cfg: TrajectoryConfig) -> None:
        q = np.asarray(q_goal, dtype=float)
        if q.shape != (6,) or not np.isfinite(q).all():
            raise ValueError(f"expected 6 finite goal joints [rad], got {q_goal!r}")
        if not model.within_limits(q):
            raise ValueError(
                f"goal joints {np.round(q, 4).tolist()} outside the limits "
                f"[{np.round(model.lower_rad, 3).tolist()}, "
                f"{np.round(model.upper_rad, 3).tolist()}]"
            )
        self.q_goal = q
        self.model = model
        self.cfg = cfg
        self.inner: JointMotion | None = None

    def step(self, tick: Tick) -> Step:
        if self.inner is None:
            try:
                traj = JointTrajectory(
                    tick.q_rad, self.q_goal, self.model.velocity_limits_radps, self.cfg
                )
            except TrajectoryError as e:
                return Step(MotionState.FAILED, reason=str(e))
            self.inner = JointMotion(traj, self.cfg)
        return self.inner.step(tick)


class _FromSeedIk(PoseIk):
    """The pose IK descending from one given seed only (``solve(T, seed)``)."""

    def seeds(self, q_current: np.ndarray) -> list[np.ndarray]:
        return [np.clip(q_current, self.lo, self.hi)]


def unwrap_towards(q: np.ndarray, q_ref: np.ndarray, ik: PoseIk) -> np.ndarray:
    """``q`` with each continuous joint moved by whole turns to the angle nearest ``q_ref``
    that stays within the IK's limits (the same pose, the shortest turn)."""
    q = q.copy()
    for i in np.flatnonzero(ik.continuous):
        turns = np.round((q_ref[i] - q[i]) / (2 * np.pi)) + np.array([0.0, -1.0, 1.0])
        cands = [c for c in q[i] + 2 * np.pi * turns if ik.lo[i] <= c <= ik.hi[i]]
        if cands:
            q[i] = min(cands, key=lambda c: abs(c - q_ref[i]))
    return q


def turn_variants(q: np.ndarray, q_ref: np.ndarray, ik: PoseIk) -> list[np.ndarray]:
    """The same pose: ``q`` unwrapped towards ``q_ref``, then each continuous joint one turn
    either way where the limits allow."""
    base = unwrap_towards(q, q_ref, ik)
    out = [base]
    for i in np.flatnonzero(ik.continuous):
        for turn in (-2 * np.pi, 2 * np.pi):
            if ik.lo[i] <= base[i] + turn <= ik.hi[i]:
                out.append(base.copy())
                out[-1][i] += turn
    return out


def headroom_rad(q: np.ndarray, ik: PoseIk) -> float:
    """The smallest distance of any joint to its limit (the IK's, margin included) [rad]."""
    return float(np.min(np.minimum(q - ik.lo, ik.hi - q)))


def fastest_solution(
    T: np.ndarray, q_now: np.ndarray, ik: PoseIk, model: ArmModel, cfg: TrajectoryConfig
) -> IkResult:
    """The IK solution reached soonest from ``q_now`` that leaves every joint
    ``ik.cfg.headroom_rad`` inside its limits (room for the lines and the alignment that
    follow; the continuous joints' ±2π of the model are limits to the controller too).

    Each seed of ``ik`` descends alone; each solution within tolerance is tried with its
    continuous joints' turns (:func:`turn_variants`). Order: enough headroom first, then the
    shortest Ruckig trajectory, then fewer radians. Without any, ``ik.solve``'s answer (its
    failure and best residual)."""
    single = _FromSeedIk(ik.arm, ik.cfg)
    best: tuple[tuple[bool, float, float], IkResult] | None = None
    for seed in ik.seeds(q_now):
        r = single.solve(T, seed)
        if not r.success:
            continue
        for q in turn_variants(r.q_rad, q_now, ik):
            try:
                duration = JointTrajectory(q_now, q, model.velocity_limits_radps, cfg).duration_s
            except TrajectoryError:
                continue
            cramped = headroom_rad(q, ik) < ik.cfg.headroom_rad
            key = (cramped, round(duration, 3), float(np.sum(np.abs(q - q_now))))
            if best is None or key < best[0]:
                best = (key, IkResult(True, q, r.position_error_m, r.rotation_error_rad, 1))
    return best[1] if best is not None else ik.solve(T, q_now)


class PoseGoalMotion(Motion):
    """IK to an end-effector pose (worker thread), then a :class:`JointGoalMotion`."""

    def __init__(
        self, T_world_target: np.ndarray, ik: PoseIk, model: ArmModel, cfg: TrajectoryConfig
    ) -> None:
        T = np.asarray(T_world_target, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ValueError(f"expected a finite (4, 4) target pose, got shape {T.shape}")
        self.T = T
        self.ik = ik
        self.model = model
        self.cfg = cfg
        self.task: asyncio.Task[IkResult] | None = None
        self.inner: JointGoalMotion | None = None

    def step(self, tick: Tick) -> Step:
        if self.inner is not None:
            return self.inner.step(tick)
        if self.task is None:
            self.task = asyncio.ensure_future(
                asyncio.to_thread(
                    fastest_solution, self.T, tick.q_rad, self.ik, self.model, self.cfg
                )
            )
        if not self.task.done():
            return Step(MotionState.RUNNING, reason="planning")
        if self.task.exception() is not None:
            return Step(MotionState.FAILED, reason=f"IK raised: {self.task.exception()}")
        result = self.task.result()
        if not result.success:
            return Step(
                MotionState.FAILED,
                reason=result.reason,
                position_error_m=result.position_error_m,
                rotation_error_rad=result.rotation_error_rad,
            )
        self.inner = JointGoalMotion(result.q_rad, self.model, self.cfg)
        return self.inner.step(tick)

    def cancel(self) -> None:
        if self.task is not None and not self.task.done():
            self.task.cancel()
