"""ControlNode: the 100 Hz loop, the only writer of arm commands.

Every period (``service.clock.Rate``): read the arm state and the fingers, take new goals from
``control/goal`` (a FIFO: none lost; a new goal replaces the running one, which ends
``cancelled``), step the active motion, turn its twist into joint velocities (``DiffIk``) or
limit its joint velocities, send the command, publish ``arm/state`` and ``control/twist``, and
``control/status`` on change and at ``status_rate_hz``.

Zero command when: the arm state is older than ``input_deadline_s`` (or not finite); the motion
reports stale input (align: the CableModel missing, invalid or older than the deadline by its
cloud stamp); an exception in the period (the goal fails with the reason, the loop goes on).
With no goal, or after one ended, the loop holds (zero velocity).
"""

from __future__ import annotations

import logging
from collections import deque

import numpy as np

from drivers.protocol import Arm, GripperState, JointState
from schemas.base import Header, Pose
from schemas.messages import (
    ArmState,
    CableModel,
    ControlGoal,
    ControlStatus,
    GoalKind,
    GoalState,
    GripperGoal,
    GripperInfo,
    Twist,
)
from service.bus import Bus
from service.bus.ratelog import RateLimitedLog
from service.clock import Clock, Rate
from service.control.config import ControlConfig
from service.control.diff_ik import DiffIk, JointCommand
from service.control.goals import ActiveGoal, MotionInputs, build_motion
from service.control.motions import HoldMotion, MotionState, Step, Tick
from service.control.pose_history import PoseHistory
from service.kinematics.jaco import ArmModel

log = logging.getLogger(__name__)
_ZERO = JointCommand(np.zeros(6), False, (), float("nan"))
#: After a stop: the joint speed [rad/s] below which the arm reads at rest, and how long
#: (service time) to wait for it before the final `arm/state` goes out anyway.
STOPPED_RADPS = 1e-3
STOP_SETTLE_S = 0.5

#: Commands kept for :meth:`ControlNode._moved_since`: well over the input deadline's periods.
_SENT_KEPT = 64
_STATE = {MotionState.DONE: GoalState.DONE, MotionState.FAILED: GoalState.FAILED}


class ControlNode:
    """See the module docstring. ``model``: the arm model (a new one when None)."""

    def __init__(
        self, cfg: ControlConfig, bus: Bus, clock: Clock, arm: Arm, model: ArmModel | None = None
    ) -> None:
        self.cfg = cfg
        self.bus = bus
        self.clock = clock
        self.arm = arm
        self.model = model or ArmModel()
        # on the clock's grid (phase 0): the simulated world ticks in between (sim/world.py)
        self.rate = Rate(clock, cfg.rate_hz, phase_ns=0)
        self.diff_ik = DiffIk(self.model, cfg.diff_ik, self.rate.period_s)
        self.history = PoseHistory(size=int(cfg.rate_hz))
        self._ratelog = RateLimitedLog(log, cfg.log_interval_s)
        self._pub_state = bus.publisher("arm/state", ArmState)
        self._pub_twist = bus.publisher("control/twist", Twist)
        self._pub_status = bus.publisher("control/status", ControlStatus)
        self._goals = bus.subscribe("control/goal", ControlGoal, maxsize=256)
        self.cable = bus.latest("model/cable", CableModel)
        # the cable reader is looked up at each call, so a replaced reader is the one read
        self._motion_inputs = MotionInputs(cfg, self.model, lambda: self.cable.get(), self.history)
        self.active = ActiveGoal(None, HoldMotion(), 0)
        self.last_status: ControlStatus | None = None
        self._status_due_ns = 0
        self.periods = 0
        self.stale_periods = 0
        self.stale_arm_periods = 0  # of which the arm state itself was too old
        self.errors = 0
        self.last_qdot = np.zeros(6)
        self.last_tick_ns: int | None = None
        self._sent: deque[tuple[int, np.ndarray]] = deque(maxlen=_SENT_KEPT)
        self._local_goals: deque[ControlGoal] = deque()
        self._seen_goal_ids: deque[int] = deque(maxlen=256)
        self._J = np.zeros((6, 6))
        self.halted = False  # shutting down: goals are no longer taken
        # set by stop_now (any thread): zero from now until the loop's stop() has run
        self.stop_requested = False

    def submit(self, goal: ControlGoal) -> None:
        """Queue a goal from this process (same FIFO as ``control/goal``; taken next period)."""
        self._local_goals.append(goal)

    # -- the loop ------------------------------------------------------------------------------

    async def run(self) -> None:
        """Run until cancelled; zero velocity on the way out. (The process declares the
        node's ``health/control`` token while this runs.)"""
        try:
            while True:
                await self.rate.tick()
                await self.step_once()
        finally:
            await self.stop()

    def stop_now(self) -> None:
        """Any thread (a Zenoh callback: a node this loop depends on is gone): zero velocity
        at once, without waiting for the event loop. From now on every period sends zero
        (also one whose command was composed before this call: it is followed by a zero) until
        :meth:`stop` runs on the loop; the driver's thread-safe ``stop_now``, where it has
        one, sends the zero command now."""
        self.stop_requested = True
        stop_now = getattr(self.arm, "stop_now", None)
        if stop_now is None:
            return
        try:
            stop_now()
        except Exception as e:  # noqa: BLE001 - the loop's next period zeroes anyway
            log.error("control: could not stop the arm at once: %s", e)

    async def stop(self, final: bool = False) -> None:
        """Zero velocity now (shutdown, a crashed node): the running goal ends cancelled, the
        loop holds, and once the arm reads back at rest (or after ``STOP_SETTLE_S``) a final
        `arm/state` is published from that reading, so a watcher sees that the arm stopped.
        ``final`` (shutdown): from now on the loop takes no goal, it only holds."""
        self.halted = self.halted or final
        self.last_qdot = np.zeros(6)
        now = self.clock.now_ns()
        self._sent.append((now, self.last_qdot))
        if self.active.goal is not None and self.active.state is GoalState.RUNNING:
            self._end(now, GoalState.CANCELLED, "arm stopped", Step(MotionState.RUNNING))
        self.active.motion = HoldMotion()
        self.stop_requested = False  # the loop holds from here: the request is served
        try:
            await self.arm.send_velocity(np.zeros(6))
            await self.arm.stop()
        except Exception as e:  # noqa: BLE001
            log.error("control: could not stop the arm: %s", e)
            return
        await self._publish_at_rest()

    async def _publish_at_rest(self) -> None:
        """Read the arm until its joint velocities are below ``STOPPED_RADPS`` (at most
        ``STOP_SETTLE_S`` of service time), then publish that state with a zero command."""
        deadline = self.clock.now_ns() + int(STOP_SETTLE_S * 1e9)
        try:
            while True:
                state = await self.arm.read_state()
                at_rest = bool(np.all(np.abs(state.velocity_radps) < STOPPED_RADPS))
                if at_rest or self.clock.now_ns() >= deadline:
                    break
                await self.clock.sleep(self.rate.period_s)
            gripper = await self.arm.gripper_state()
            q = np.asarray(state.position_rad, dtype=float)
            T_world_ee = self.model.forward_kinematics(q)
            self._J = self.model.jacobian_world(q)
            self._publish(self.clock.now_ns(), state, gripper, _ZERO, T_world_ee, False)
        except Exception as e:  # noqa: BLE001 - the bus may be closed, the driver gone
            log.warning("control: no final arm state after the stop: %s", e)
            return
        if not at_rest:
            log.warning(
                "control: the arm still reads %.3f rad/s %.1f s after the stop",
                float(np.max(np.abs(state.velocity_radps))),
                STOP_SETTLE_S,
            )

    async def step_once(self) -> None:
        """One period (public so tests can step the loop synchronously)."""
        now = self.clock.now_ns()
        self.periods += 1
        self._take_goals(now)
        try:
            if self.active.pending_gripper is not None:
                closed, self.active.pending_gripper = self.active.pending_gripper, None
                await self.arm.set_gripper(closed)
            state = await self.arm.read_state()
            gripper = await self.arm.gripper_state()
            cmd, step, T_world_ee, stale = self._compute(now, state, gripper)
            qdot = _ZERO.qdot_radps if self.stop_requested else cmd.qdot_radps
            await self.arm.send_velocity(qdot)
            if self.stop_requested and np.any(qdot):  # stop_now came while this was sent
                qdot = _ZERO.qdot_radps
                await self.arm.send_velocity(qdot)
        except Exception as e:  # noqa: BLE001 - the loop must go on
            await self._fail_period(now, e)
            return
        self.last_qdot = qdot
        self._sent.append((now, qdot))
        self.last_tick_ns = now  # the watchdog's evidence that the loop commands the arm
        self._publish(now, state, gripper, cmd, T_world_ee, stale)
        self._report(now, step)

    def _compute(
        self, now: int, state: JointState, gripper: GripperState
    ) -> tuple[JointCommand, Step, np.ndarray, bool]:
        q = np.asarray(state.position_rad, dtype=float)
        age_s = (now - state.stamp_ns) * 1e-9
        if q.shape != (6,) or not np.isfinite(q).all():
            raise ValueError(f"arm state has no 6 finite joint angles: {state.position_rad!r}")
        T_world_ee = self.model.forward_kinematics(q)
        self._J = self.model.jacobian_world(q)
        self.history.append(state.stamp_ns, T_world_ee)
        if age_s > self.cfg.input_deadline_s:
            self.stale_periods += 1
            self.stale_arm_periods += 1
            self._ratelog.warning("arm", f"control: arm state {age_s:.3f} s old: zero velocity")
            return (
                _ZERO,
                Step(MotionState.RUNNING, reason="arm state stale", stale=True),
                T_world_ee,
                True,
            )
        step = self.active.motion.step(Tick(now, q, T_world_ee, gripper))
        if step.stale:
            self.stale_periods += 1
        if step.state is not MotionState.RUNNING or step.stale:
            return _ZERO, step, T_world_ee, step.stale
        # the joints have moved on under the commands sent since the state was measured: the
        # position-limit rule is taken from there, so a late state cannot carry a joint past
        # its limit's margin
        q_ahead = q + self._moved_since(state.stamp_ns, now)
        return self._to_joints(q, q_ahead, step), step, T_world_ee, False

    def _moved_since(self, stamp_ns: int, now: int) -> np.ndarray:
        """How far the commands sent over [stamp_ns, now] move the joints [rad] (each in force
        until the next; the arm follows joint-velocity commands)."""
        moved = np.zeros(6)
        end = now
        for t, qdot in reversed(self._sent):
            if end <= stamp_ns:
                break
            moved += qdot * (end - max(t, stamp_ns)) * 1e-9
            end = t
        return moved

    def _to_joints(self, q: np.ndarray, q_ahead: np.ndarray, step: Step) -> JointCommand:
        if step.qdot_radps is not None:
            return self.diff_ik.limit_joint_velocity(q_ahead, step.qdot_radps)
        if step.twist_world is not None:
            return self.diff_ik.solve_with_jacobian(q, self._J, step.twist_world, q_ahead)
        return _ZERO

    async def _fail_period(self, now: int, e: Exception) -> None:
        self.errors += 1
        self._ratelog.warning("loop", f"control: period failed: {type(e).__name__}: {e}")
        self.last_qdot = np.zeros(6)
        self._sent.append((now, self.last_qdot))
        try:
            await self.arm.send_velocity(np.zeros(6))
        except Exception as e2:  # noqa: BLE001
            self._ratelog.warning("zero", f"control: zero command failed too: {e2}")
        if self.active.goal is not None and self.active.state is GoalState.RUNNING:
            self._end(now, GoalState.FAILED, f"{type(e).__name__}: {e}", Step(MotionState.FAILED))

    # -- goals ---------------------------------------------------------------------------------

    def _take_goals(self, now: int) -> None:
        while (goal := self._next_goal()) is not None:
            if self.halted:
                continue  # the service stops: the arm holds whatever is asked
            if goal.goal_id in self._seen_goal_ids:
                continue  # a re-sent goal (the task re-puts until acknowledged): run it once
            self._seen_goal_ids.append(goal.goal_id)
            if self.active.goal is not None and self.active.state is GoalState.RUNNING:
                self._end(
                    now,
                    GoalState.CANCELLED,
                    f"replaced by goal {goal.goal_id}",
                    Step(MotionState.RUNNING),
                )
            self.active.cancel()
            try:
                motion = build_motion(goal, self._motion_inputs)
            except (ValueError, TypeError) as e:
                self.active = ActiveGoal(goal, HoldMotion(), now)
                self._end(now, GoalState.FAILED, f"invalid goal: {e}", Step(MotionState.FAILED))
                continue
            self.active = ActiveGoal(goal, motion, now)
            self._emit(self._status(now, GoalState.RUNNING, "", Step(MotionState.RUNNING)))
            if isinstance(goal.goal, GripperGoal):
                self.active.pending_gripper = goal.goal.close

    def _next_goal(self) -> ControlGoal | None:
        if self._local_goals:
            return self._local_goals.popleft()
        return self._goals.get_nowait()

    def _report(self, now: int, step: Step) -> None:
        goal = self.active.goal
        if goal is None:
            return
        if self.active.state is GoalState.RUNNING:
            elapsed = (now - self.active.start_ns) * 1e-9
            if step.state in _STATE:
                self._end(now, _STATE[step.state], step.reason, step)
                return
            # a hold lasts until a new goal replaces it (or the task cancels): no timeout
            if goal.kind is not GoalKind.HOLD and elapsed > goal.timeout_s:
                self._end(now, GoalState.FAILED, f"timeout after {goal.timeout_s} s", step)
                return
            self.active.last_step = step
        if now >= self._status_due_ns:
            st = self.active.state
            self._emit(
                self._status(
                    now,
                    st,
                    self.active.reason
                    if st is not GoalState.RUNNING
                    else self.active.last_step.reason,
                    self.active.last_step,
                )
            )

    def _end(self, now: int, state: GoalState, reason: str, step: Step) -> None:
        self.active.state, self.active.reason, self.active.last_step = state, reason, step
        self.active.end_ns = now
        self.active.cancel()
        self.active.motion = HoldMotion()
        goal = self.active.goal
        if state is not GoalState.DONE and goal is not None:
            log.info("control: goal %d (%s) %s: %s", goal.goal_id, goal.kind, state, reason)
        self._emit(self._status(now, state, reason, step))

    def _status(self, now: int, state: GoalState, reason: str, step: Step) -> ControlStatus:
        goal = self.active.goal
        if goal is None:  # statuses are of goals; holding since start has none
            raise RuntimeError("control: a status without a goal")
        end = self.active.end_ns if state is not GoalState.RUNNING and self.active.end_ns else now
        return ControlStatus(
            header=Header(stamp_ns=now),
            goal_id=goal.goal_id,
            kind=goal.kind,
            state=state,
            reason=reason,
            elapsed_s=(end - self.active.start_ns) * 1e-9,
            position_error_m=step.position_error_m,
            rotation_error_rad=step.rotation_error_rad,
            contact=step.contact,
        )

    def _emit(self, status: ControlStatus) -> None:
        self.last_status = status
        self._status_due_ns = status.header.stamp_ns + int(1e9 / self.cfg.status_rate_hz)
        self._pub_status.put(status)

    # -- publishing ----------------------------------------------------------------------------

    def _publish(
        self,
        now: int,
        state: JointState,
        gripper: GripperState,
        cmd: JointCommand,
        T_world_ee: np.ndarray,
        stale: bool,
    ) -> None:
        qdot = cmd.qdot_radps
        goal_id = self.active.goal.goal_id if self.active.goal is not None else 0
        header = Header(stamp_ns=now)
        self._pub_state.put(
            ArmState(
                header=header,
                position_rad=np.asarray(state.position_rad, dtype=float),
                velocity_radps=np.asarray(state.velocity_radps, dtype=float),
                command_radps=qdot,
                T_world_ee=Pose.from_matrix(T_world_ee),
                gripper=GripperInfo(
                    closed=gripper.closed, holding=gripper.holding, moving=gripper.moving
                ),
                goal_id=goal_id,
                stale_input=stale,
            )
        )
        xdot = self._J @ qdot
        self._pub_twist.put(
            Twist(
                header=header,
                linear_mps=tuple(float(v) for v in xdot[:3]),
                angular_radps=tuple(float(v) for v in xdot[3:]),
                command_radps=qdot,
                scaled=cmd.scaled,
                goal_id=goal_id,
            )
        )
