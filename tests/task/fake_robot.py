"""A scripted stand-in for perception, modelling and control on the bus, for testing the phase
machine alone: a rigid plug that moves with the goals the task sends.

Its own truth is simple kinematics: the plug tip starts seated in the source socket; a pull line
moves it out along +y while the fingers hold it; an align goal puts the tip at T_world_pre; an
insert line carries it to the target socket (``align_offset``: where an align leaves the tip
from the goal, like a servo that stops inside its tolerance). ``fail_kinds`` makes goals of
those kinds fail,
``stall`` delays goals so a test can act while one runs.
"""

from __future__ import annotations

import asyncio
import typing

import numpy as np

from schemas.base import Header, Pose
from schemas.geometry import frame_from_x_axis
from schemas.messages import (
    ArmState,
    CableModel,
    ControlGoal,
    ControlStatus,
    GoalKind,
    GoalState,
    GripperInfo,
    SocketPose,
)
from service.task.config import TaskConfig

WALL_Y = -0.6
SOURCE = np.array([-0.1, WALL_Y, 0.35])
TARGET = np.array([0.15, WALL_Y, 0.35])


class FakeRobot:
    def __init__(self, bus, clock, fail_kinds=(), goal_time_s: float = 0.05) -> None:
        self.bus, self.clock = bus, clock
        self.fail_kinds = set(fail_kinds)
        self.goal_time_s = goal_time_s
        self.tip = SOURCE.copy()
        self.closed = False
        self.goals: list[ControlGoal] = []
        self.align_offset = np.zeros(3)  # where an align goal leaves the tip, from T_world_pre
        self.tips: dict[int, np.ndarray] = {}  # goal id -> the tip after that goal
        # the next ``insert_misses`` insertions stop at TARGET + ``miss_offset`` (on the face)
        self.insert_misses = 0
        self.miss_offset = np.zeros(3)
        # the next ``hidden_retreats`` moves of the open hand leave the cable out of view (the
        # raised hand hides it): models are invalid until the hand moves again
        self.hidden_retreats = 0
        self.model_visible = True
        # the next ``hidden_aligns`` align goals end with the cable out of view (models invalid
        # until the next goal starts)
        self.hidden_aligns = 0
        self.released = False
        # after the release the model's tip is this far off while perception's measured plug tip
        # (``plug_tip_m``, published when ``publish_plug``) stays on the plug
        self.model_error_after_release = np.zeros(3)
        self.publish_plug = True
        # the next ``stuck_pulls`` pulls leave the plug in its socket (the fingers slide along
        # the cable); as the simulated arm does, a joint move with the fingers closed on a
        # plug still in its socket stalls (the cable pulls back) and fails to settle
        self.stuck_pulls = 0
        # after each align goal, the models are invalid for this long [s] (a loaded perception
        # or a view that needs a few frames), then valid again
        self.late_model_s = 0.0
        # after the next ``lagging_pulls`` pulls the model's tip stays where it was before the
        # pull (a model that missed the plug's move) until the next align goal; perception's
        # measured plug tip follows the plug
        self.lagging_pulls = 0
        # after the next ``unmodelled_pulls`` pulls the cable cannot be modelled (its models are
        # invalid) while perception still measures the plug (``plug_tip_m`` on the invalid
        # models), until the next align goal
        self.unmodelled_pulls = 0
        self._unmodelled = False
        self._model_tip: np.ndarray | None = None
        self._invalid_until_ns = 0
        # the joints: at the observation pose until a motion goal moves the arm elsewhere
        self.q = np.asarray(TaskConfig().observe_joints_rad, dtype=float)
        self._status = bus.publisher("control/status", ControlStatus)
        self._model = bus.publisher("model/cable", CableModel)
        self._socket = bus.publisher("perception/socket", SocketPose)
        self._arm = bus.publisher("arm/state", ArmState)
        self._goal_sub = bus.subscribe("control/goal", ControlGoal, maxsize=64)
        self._current: asyncio.Task | None = None

    def _hdr(self) -> Header:
        return Header(stamp_ns=self.clock.now_ns())

    def empty_socket(self) -> np.ndarray:
        """The socket perception reports: the hole the plug is not in (the farther one)."""
        return max((SOURCE, TARGET), key=lambda s: float(np.linalg.norm(self.tip - s)))

    def publish_inputs(self) -> None:
        now = self.clock.now_ns()
        T_sock = frame_from_x_axis(np.array([0.0, 1.0, 0.0]), self.empty_socket())
        self._socket.put(
            SocketPose(
                header=self._hdr(),
                found=True,
                pose=Pose.from_matrix(T_sock),
                normal=(0.0, 1.0, 0.0),
                confidence=0.9,
                inlier_ratio=0.9,
            )
        )
        model_tip = self.tip + (self.model_error_after_release if self.released else 0.0)
        if self._model_tip is not None:
            model_tip = self._model_tip
        T_tip = frame_from_x_axis(np.array([0.0, -1.0, 0.0]), model_tip)
        samples = self.tip + np.outer(np.linspace(0.0, 0.3, 10), [0.0, 1.0, 0.0])
        grasp = samples[8]
        T_ee_grasp = np.eye(4)
        T_ee_grasp[:3, 0], T_ee_grasp[:3, 1], T_ee_grasp[:3, 2] = [0, -1, 0], [-1, 0, 0], [0, 0, -1]
        T_ee_grasp[:3, 3] = grasp
        if not self.model_visible or now < self._invalid_until_ns or self._unmodelled:
            self._model.put(
                CableModel(
                    header=self._hdr(),
                    valid=False,
                    cloud_stamp_ns=now,
                    samples_m=np.zeros((0, 3)),
                    arc_lengths_m=np.zeros(0),
                    reason="36 cable points after the pass-through filter",
                    plug_tip_m=tuple(self.tip) if self._unmodelled else None,
                )
            )
        else:
            self._model.put(
                CableModel(
                    header=self._hdr(),
                    valid=True,
                    cloud_stamp_ns=now,
                    samples_m=samples,
                    arc_lengths_m=np.linspace(0.0, 0.3, 10),
                    T_world_tip=Pose.from_matrix(T_tip),
                    grasp_index=8,
                    T_world_ee_grasp=Pose.from_matrix(T_ee_grasp),
                    T_world_grasp=Pose.from_matrix(T_ee_grasp),
                    # held, perception always identifies the plug (its held clouds need it)
                    plug_tip_m=tuple(self.tip) if self.publish_plug or self.closed else None,
                )
            )
        T_ee = np.eye(4)
        T_ee[:3, 3] = grasp
        self._arm.put(
            ArmState(
                header=self._hdr(),
                position_rad=self.q.copy(),
                velocity_radps=np.zeros(6),
                command_radps=np.zeros(6),
                T_world_ee=Pose.from_matrix(T_ee),
                gripper=GripperInfo(closed=self.closed, holding=self.closed, moving=False),
            )
        )

    def _in_socket(self) -> bool:
        return any(np.linalg.norm(self.tip - s) < 1e-6 for s in (SOURCE, TARGET))

    async def run(self) -> None:
        async def inputs() -> None:
            while True:
                self.publish_inputs()
                await self.clock.sleep(0.02)

        feeder = asyncio.create_task(inputs())
        try:
            async for goal in self._goal_sub:
                if any(g.goal_id == goal.goal_id for g in self.goals):
                    continue  # a re-sent goal: like the control loop, run it once
                self.goals.append(goal)
                self._status.put(
                    ControlStatus(
                        header=self._hdr(),
                        goal_id=goal.goal_id,
                        kind=goal.kind,
                        state=GoalState.RUNNING,
                    )
                )
                if self._current is not None and not self._current.done():
                    self._current.cancel()
                if not self.released:
                    self.model_visible = True  # a hidden_aligns view lasts until the next goal
                self._current = asyncio.create_task(self._execute(goal))
        finally:
            feeder.cancel()
            if self._current is not None:
                self._current.cancel()

    async def _execute(self, goal: ControlGoal) -> None:
        state, reason = GoalState.DONE, ""
        try:
            if goal.kind == GoalKind.HOLD:
                return
            await self.clock.sleep(self.goal_time_s)
            if goal.kind in self.fail_kinds:
                state, reason = GoalState.FAILED, f"scripted failure of {goal.kind.value}"
            elif goal.kind == GoalKind.MOVE_JOINTS and self.closed and self._in_socket():
                state, reason = GoalState.FAILED, "joints did not settle: the held cable pulls"
            else:
                self._apply(goal)
        except asyncio.CancelledError:
            state, reason = GoalState.CANCELLED, "replaced"
        self._status.put(
            ControlStatus(
                header=self._hdr(), goal_id=goal.goal_id, kind=goal.kind, state=state, reason=reason
            )
        )

    def _apply(self, goal: ControlGoal) -> None:
        g: typing.Any = goal.goal  # the kind's own model: its fields
        if goal.kind == GoalKind.MOVE_JOINTS:
            self.q = np.asarray(g.joints_rad, dtype=float)
        elif goal.kind in (GoalKind.MOVE_POSE, GoalKind.LINE, GoalKind.ALIGN):
            self.q = self.q + 0.05  # anywhere but the observation pose
        if goal.kind == GoalKind.GRIPPER:
            # released once the closed fingers open; a new grasp (closing) holds the plug again
            self.released = (self.released or (self.closed and not g.close)) and not g.close
            self.closed = bool(g.close)
        elif goal.kind == GoalKind.LINE and self.closed and self.stuck_pulls > 0:
            self.stuck_pulls -= 1
        elif goal.kind == GoalKind.LINE and self.closed:
            if self.lagging_pulls > 0:
                self.lagging_pulls -= 1
                self._model_tip = self.tip.copy()
            if self.unmodelled_pulls > 0:
                self.unmodelled_pulls -= 1
                self._unmodelled = True
            self.tip = self.tip + np.asarray(g.direction) * g.distance_m
            for socket in (SOURCE, TARGET):
                if np.linalg.norm(self.tip - socket) < 0.02:
                    self.tip = socket.copy()
                    if self.insert_misses > 0:
                        self.insert_misses -= 1
                        self.tip = socket + self.miss_offset
        elif goal.kind in (GoalKind.LINE, GoalKind.MOVE_JOINTS) and self.released:
            # the open hand moves after the release
            self.model_visible = self.hidden_retreats <= 0
            self.hidden_retreats -= 1
        elif goal.kind == GoalKind.ALIGN:
            self.tip = np.asarray(g.T_world_pre.position_m) + self.align_offset
            self._invalid_until_ns = self.clock.now_ns() + int(self.late_model_s * 1e9)
            self._model_tip = None
            self._unmodelled = False
            if self.hidden_aligns > 0:
                self.hidden_aligns -= 1
                self.model_visible = False
        self.tips[goal.goal_id] = self.tip.copy()
