"""Time-optimal, jerk-limited joint trajectories (Ruckig): the role MoveIt played in the paper.

A :class:`JointTrajectory` is computed once (offline: ``Ruckig.calculate``) from the current
joints at rest to a goal at rest under per-joint velocity, acceleration and jerk limits
(``TrajectoryConfig``), then sampled by the 100 Hz loop with ``at_time``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ruckig

from service.control.config import TrajectoryConfig


class TrajectoryError(ValueError):
    """Ruckig could not compute the trajectory: the input and Ruckig's result."""


@dataclass(frozen=True)
class JointSample:
    """The reference at one time: positions [rad], velocities [rad/s], accelerations [rad/s²]."""

    position_rad: np.ndarray
    velocity_radps: np.ndarray
    acceleration_radps2: np.ndarray


class JointTrajectory:
    """A Ruckig trajectory from ``q_start`` to ``q_goal`` (both at rest)."""

    def __init__(
        self,
        q_start: np.ndarray,
        q_goal: np.ndarray,
        max_velocity_radps: np.ndarray,
        cfg: TrajectoryConfig,
        qdot_start: np.ndarray | None = None,
    ) -> None:
        q_start = np.asarray(q_start, dtype=float)
        q_goal = np.asarray(q_goal, dtype=float)
        if q_start.shape != (6,) or q_goal.shape != (6,):
            raise TrajectoryError(f"expected 6 joints, got {q_start.shape} and {q_goal.shape}")
        if not (np.isfinite(q_start).all() and np.isfinite(q_goal).all()):
            raise TrajectoryError("start and goal joints must be finite")
        inp = ruckig.InputParameter(6)
        inp.current_position = q_start.tolist()
        inp.current_velocity = (
            np.zeros(6) if qdot_start is None else np.asarray(qdot_start)
        ).tolist()
        inp.current_acceleration = [0.0] * 6
        inp.target_position = q_goal.tolist()
        inp.target_velocity = [0.0] * 6
        inp.target_acceleration = [0.0] * 6
        inp.max_velocity = (np.asarray(max_velocity_radps) * cfg.velocity_scale).tolist()
        inp.max_acceleration = list(cfg.max_acceleration_radps2)
        inp.max_jerk = list(cfg.max_jerk_radps3)
        self._traj = ruckig.Trajectory(6)
        try:
            result = ruckig.Ruckig(6).calculate(inp, self._traj)
        except RuntimeError as e:  # ruckig raises on invalid input
            raise TrajectoryError(f"Ruckig rejected the input: {e}") from None
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise TrajectoryError(f"Ruckig could not plan from {q_start} to {q_goal}: {result}")
        self.q_start = q_start
        self.q_goal = q_goal

    @property
    def duration_s(self) -> float:
        return float(self._traj.duration)

    def at(self, t_s: float) -> JointSample:
        """The reference at ``t_s`` seconds after the start (clamped to [0, duration])."""
        t = min(max(t_s, 0.0), self.duration_s)
        p, v, a = self._traj.at_time(t)
        return JointSample(np.array(p), np.array(v), np.array(a))
