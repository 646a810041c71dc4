"""From a ControlGoal message to the motion that runs it, and the record of the running goal.

Setup raises (ValueError with what was expected and what came); the node turns that into a
``failed`` status. Defaults: a line goal without ``speed_mps`` runs at ``line.insert_speed_mps``
when ``stop_on_contact`` is set (an insertion), else at ``line.unplug_speed_mps``; an align goal
with ``law`` "" uses ``align.law``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from schemas.messages import (
    AlignGoal,
    CableModel,
    ControlGoal,
    GoalKind,
    GoalState,
    GripperGoal,
    HoldGoal,
    LineGoal,
    MoveJointsGoal,
    MovePoseGoal,
)
from service.control.config import ControlConfig
from service.control.ik import PoseIk
from service.control.motions import (
    AlignMotion,
    GripperMotion,
    HoldMotion,
    LineMotion,
    Motion,
    MotionState,
    Step,
)
from service.control.planned import JointGoalMotion, PoseGoalMotion
from service.control.pose_history import PoseHistory
from service.kinematics.jaco import ArmModel


@dataclass(frozen=True)
class MotionInputs:
    """What a goal's motion reads besides the goal: the control configuration, the arm model,
    the latest cable model (an align goal's feedback) and the end-effector pose history."""

    cfg: ControlConfig
    model: ArmModel
    cable: Callable[[], CableModel | None]
    history: PoseHistory


@dataclass
class ActiveGoal:
    """The goal the loop runs (None: holding since start), its motion and its outcome so far."""

    goal: ControlGoal | None
    motion: Motion
    start_ns: int
    state: GoalState = GoalState.RUNNING
    reason: str = ""
    end_ns: int = 0
    last_step: Step = field(default_factory=lambda: Step(MotionState.RUNNING))
    pending_gripper: bool | None = None

    def cancel(self) -> None:
        cancel = getattr(self.motion, "cancel", None)
        if cancel is not None:
            cancel()


def build_motion(goal: ControlGoal, inputs: MotionInputs) -> Motion:
    """The motion for ``goal`` (ValueError when what it asks for is unusable)."""
    cfg, g = inputs.cfg, goal.goal
    if isinstance(g, HoldGoal):
        return HoldMotion()
    if isinstance(g, MoveJointsGoal):
        return JointGoalMotion(np.array(g.joints_rad), inputs.model, cfg.trajectory)
    if isinstance(g, MovePoseGoal):
        T = g.T_world_ee_target.matrix()
        return PoseGoalMotion(T, PoseIk(ArmModel(), cfg.ik), inputs.model, cfg.trajectory)
    if isinstance(g, LineGoal):
        speed = g.speed_mps or (
            cfg.line.insert_speed_mps if g.stop_on_contact else cfg.line.unplug_speed_mps
        )
        return LineMotion(
            np.array(g.direction), float(g.distance_m), speed, cfg.line, g.stop_on_contact
        )
    if isinstance(g, AlignGoal):
        return AlignMotion(
            g.T_world_pre.matrix(),
            g.law or cfg.align.law,
            cfg.align,
            inputs.cable,
            inputs.history,
            cfg.align.model_deadline_s,
        )
    if isinstance(g, GripperGoal):
        return GripperMotion(g.close, cfg.gripper)
    raise ValueError(
        f"unknown goal {type(g).__name__}; expected one of {[k.value for k in GoalKind]}"
    )
