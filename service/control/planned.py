"""Planned joint motions: IK in a worker thread, then a Ruckig trajectory from where the arm is.

While the IK runs the loop commands zero (the arm holds); when it ends, the trajectory starts
from the joints measured at that tick, so a goal that replaced a moving one starts from rest
where the arm actually stopped.
"""

from __future__ import annotations

import asyncio

import numpy as np

from drivers.jaco.model import ArmModel
from service.control.config import TrajectoryConfig
from service.control.ik import IkResult, PoseIk
from service.control.motions import JointMotion, Motion, MotionState, Step, Tick
from service.control.trajectory import JointTrajectory, TrajectoryError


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
            self.task = asyncio.ensure_future(asyncio.to_thread(self.ik.solve, self.T, tick.q_rad))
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
