"""ControlNode on the kinematic stand-in (tests/control/control_harness.py): goals end done,
failed or cancelled; stale or invalid input gives zero within one period; no command exceeds a
velocity limit or crosses a joint limit (the simulator arm's own counters)."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from control_harness import (
    START_NS,
    KinematicDriver,
    ManualClock,
    RigidCable,
    alignment_start,
    make_model,
    start_joints,
    step_periods,
    tip_in_ee,
)

from schemas.base import Header, Pose
from schemas.messages import ControlGoal, ControlStatus, GoalKind, GoalState
from service.control.alignment import deviation
from service.control.config import ControlConfig
from service.control.node import ControlNode
from service.kinematics.jaco import HOME_RAD, ArmModel
from sim.arm import KinematicArm

MODEL = ArmModel()


@pytest.fixture
def rig(memory_bus):
    def make(q0=HOME_RAD, cfg=None):
        clock = ManualClock(start_ns=START_NS)
        drv = KinematicDriver(KinematicArm(model=ArmModel(), q_rad=np.array(q0)), clock)
        node = ControlNode(cfg or ControlConfig(), memory_bus, clock, drv, ArmModel())
        return node, drv, clock

    return make


def goal(clock, gid, kind, **kw) -> ControlGoal:
    return ControlGoal.of(Header(stamp_ns=clock.now_ns()), gid, kind, **kw)


def ended(node):
    return lambda: node.active.goal is not None and node.active.state is not GoalState.RUNNING


def assert_no_limit_violations(drv):
    c = drv.arm.counters
    assert c.velocity_limit_hits == 0 and c.position_limit_hits == 0, c
    assert all(np.all(np.abs(q) <= MODEL.velocity_limits_radps) for q in drv.commands)


@pytest.mark.parametrize("profile", ["power", "hdmi"])
@pytest.mark.parametrize("law", ["paper_pd", "tip_servo"])
async def test_alignment_converges_from_seeded_starts(rig, profile, law):
    seeds = range(20) if law == "tip_servo" else range(0, 20, 4)
    for seed in seeds:
        T_pre, T_tip0 = alignment_start(seed, profile)
        T_ee_ct = tip_in_ee(profile)
        node, drv, clock = rig(start_joints(MODEL, T_tip0 @ np.linalg.inv(T_ee_ct)))
        cable = RigidCable(MODEL, T_ee_ct)
        node.cable = cable
        node.submit(goal(clock, 1, GoalKind.ALIGN, T_world_pre=Pose.from_matrix(T_pre), law=law))
        await step_periods(node, drv, 800, cable, until=ended(node))
        st = node.last_status
        assert st.state is GoalState.DONE, (seed, st)
        assert st.elapsed_s < 6.0
        true = deviation(np.linalg.inv(T_pre) @ cable.true_tip(drv.arm.q_rad))
        assert true.position_error_m < 0.0101 and true.rotation_error_rad < 0.02, (seed, true)
        assert_no_limit_violations(drv)


async def test_stale_model_gives_zero_within_one_period_and_resumes(rig):
    T_pre, T_tip0 = alignment_start(3, "power")
    T_ee_ct = tip_in_ee("power")
    node, drv, clock = rig(start_joints(MODEL, T_tip0 @ np.linalg.inv(T_ee_ct)))
    cable = RigidCable(MODEL, T_ee_ct)
    node.cable = cable
    node.submit(goal(clock, 1, GoalKind.ALIGN, T_world_pre=Pose.from_matrix(T_pre)))
    await step_periods(node, drv, 30, cable)
    assert np.any(drv.commands[-1] != 0)
    # the model stops arriving: zero once it is older than the align's model deadline, not later
    last = cable.latest.cloud_stamp_ns
    deadline_ns = int(node.cfg.align.model_deadline_s * 1e9)
    for _ in range(deadline_ns // 10_000_000 + 10):
        await node.step_once()
        drv.integrate()
        age = clock.now_ns() - 10_000_000 - last  # the age the node saw in that period
        if age > deadline_ns + 10_000_000:
            assert np.all(drv.commands[-1] == 0)
    assert node.active.state is GoalState.RUNNING and node.stale_periods > 0
    await step_periods(node, drv, 10, cable)  # fresh again: it moves again
    assert np.any(drv.commands[-1] != 0)


async def test_invalid_model_never_moves_the_arm(rig):
    T_pre, T_tip0 = alignment_start(5, "hdmi")
    T_ee_ct = tip_in_ee("hdmi")
    node, drv, clock = rig(start_joints(MODEL, T_tip0 @ np.linalg.inv(T_ee_ct)))
    cable = RigidCable(MODEL, T_ee_ct, valid=False)
    node.cable = cable
    node.submit(goal(clock, 1, GoalKind.ALIGN, T_world_pre=Pose.from_matrix(T_pre)))
    await step_periods(node, drv, 40, cable)
    assert all(np.all(c == 0) for c in drv.commands)
    assert "invalid" in node.last_status.reason


async def test_stale_arm_state_gives_zero(rig):
    node, drv, clock = rig()
    q_goal = HOME_RAD + 0.3
    node.submit(goal(clock, 1, GoalKind.MOVE_JOINTS, joints_rad=tuple(q_goal)))
    await step_periods(node, drv, 20)
    assert np.any(drv.commands[-1] != 0)
    drv.state_delay_ns = 150_000_000
    await step_periods(node, drv, 1)
    assert np.all(drv.commands[-1] == 0)


async def test_move_joints_and_move_pose_reach_their_goals(rig):
    node, drv, clock = rig()
    q_goal = HOME_RAD + np.array([0.3, -0.2, 0.25, 0.4, -0.3, 0.5])
    node.submit(goal(clock, 1, GoalKind.MOVE_JOINTS, joints_rad=tuple(q_goal)))
    await step_periods(node, drv, 800, until=ended(node))
    assert node.last_status.state is GoalState.DONE
    np.testing.assert_allclose(drv.arm.q_rad, q_goal, atol=0.01)
    T = MODEL.forward_kinematics(HOME_RAD + np.array([-0.2, 0.1, -0.15, 0.2, 0.2, -0.3]))
    node.submit(goal(clock, 2, GoalKind.MOVE_POSE, T_world_ee_target=Pose.from_matrix(T)))
    for _ in range(800):
        await step_periods(node, drv, 1)
        if ended(node)() and node.active.goal.goal_id == 2:
            break
        ik = getattr(node.active.motion, "task", None)  # the IK runs in a worker thread:
        if ik is not None and not ik.done():  # wait for it in wall time, not in periods
            await asyncio.wait_for(asyncio.shield(ik), timeout=30.0)
    assert node.last_status.state is GoalState.DONE, node.last_status
    T_got = MODEL.forward_kinematics(drv.arm.q_rad)
    assert np.linalg.norm(T_got[:3, 3] - T[:3, 3]) < 0.005
    assert_no_limit_violations(drv)


async def _run_until_ended(node, drv, guard_s=60.0):
    """Step periods until the goal ends, leaving the IK's worker thread 10 ms of wall time per
    10 ms period (the goal's own timeout then stays in step with the wall; a loaded machine
    plans slower). The guard is a deadlock bound, not a speed."""
    import asyncio

    async with asyncio.timeout(guard_s):
        while not ended(node)():
            await step_periods(node, drv, 1)
            await asyncio.sleep(0.01)


async def test_unreachable_pose_fails_cleanly(rig):
    node, drv, clock = rig()
    T = np.eye(4)
    T[:3, 3] = [1.5, 0.0, 0.4]
    node.submit(goal(clock, 1, GoalKind.MOVE_POSE, T_world_ee_target=Pose.from_matrix(T)))
    await _run_until_ended(node, drv)
    st = node.last_status
    assert st.state is GoalState.FAILED and "IK" in st.reason
    assert all(np.all(c == 0) for c in drv.commands)


async def test_invalid_goal_fails_and_joint_goal_outside_limits_fails(rig):
    node, drv, clock = rig()
    node.submit(goal(clock, 1, GoalKind.LINE, direction=(0.0, 0.0, 0.0), distance_m=0.1))
    await step_periods(node, drv, 1)
    assert node.last_status.state is GoalState.FAILED and "direction" in node.last_status.reason
    node.submit(goal(clock, 2, GoalKind.MOVE_JOINTS, joints_rad=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
    await step_periods(node, drv, 1)
    assert node.last_status.state is GoalState.FAILED and "limits" in node.last_status.reason


async def test_new_goal_cancels_the_running_one(rig, memory_bus):
    seen: list[ControlStatus] = []
    node, drv, clock = rig()
    node._pub_status.put = lambda st: seen.append(st) or True  # record what is published
    node.submit(goal(clock, 1, GoalKind.LINE, direction=(0.0, 1.0, 0.0), distance_m=0.1))
    await step_periods(node, drv, 20)
    node.submit(goal(clock, 2, GoalKind.HOLD))
    await step_periods(node, drv, 2)
    states = [(s.goal_id, s.state) for s in seen]
    assert (1, GoalState.CANCELLED) in states and (2, GoalState.RUNNING) in states
    assert np.all(drv.commands[-1] == 0)


async def test_line_moves_straight_and_stops_on_contact(rig):
    node, drv, clock = rig()
    p0 = MODEL.forward_kinematics(HOME_RAD)[:3, 3]
    node.submit(
        goal(clock, 1, GoalKind.LINE, direction=(0.0, 1.0, 0.0), distance_m=0.06, speed_mps=0.05)
    )
    await step_periods(node, drv, 400, until=ended(node))
    assert node.last_status.state is GoalState.DONE and not node.last_status.contact
    T = MODEL.forward_kinematics(drv.arm.q_rad)
    np.testing.assert_allclose(T[:3, 3], p0 + [0, 0.06, 0], atol=0.004)
    # a wall 2 cm ahead along -y: the kinematic arm's stall rule stops it there
    wall_y = T[1, 3] - 0.02
    node.submit(
        goal(
            clock,
            2,
            GoalKind.LINE,
            direction=(0.0, -1.0, 0.0),
            distance_m=0.1,
            stop_on_contact=True,
        )
    )
    for _ in range(600):
        await node.step_once()
        y = MODEL.forward_kinematics(drv.arm.q_rad)[1, 3]
        stall = [np.array([0.0, -1.0, 0.0])] if y <= wall_y else []
        for _ in range(2):
            drv.clock.advance(5_000_000)
            drv.arm.step(0.005, drv.clock.now_ns(), stall)
        if ended(node)():
            break
    st = node.last_status
    assert st.state is GoalState.DONE and st.contact, st
    assert MODEL.forward_kinematics(drv.arm.q_rad)[1, 3] == pytest.approx(wall_y, abs=0.005)


async def test_a_line_waits_for_the_arm_while_its_state_is_stale(rig):
    """The reference of a line pauses while the node commands zero for a stale arm state: the
    arm resumes where it stopped, and the stop is not taken for contact."""
    node, drv, clock = rig()
    p0 = MODEL.forward_kinematics(HOME_RAD)[:3, 3]
    node.submit(
        goal(
            clock,
            1,
            GoalKind.LINE,
            direction=(0.0, 1.0, 0.0),
            distance_m=0.06,
            speed_mps=0.03,
            stop_on_contact=True,
        )
    )
    await step_periods(node, drv, 40)
    moved = MODEL.forward_kinematics(drv.arm.q_rad)[1, 3] - p0[1]
    assert 0.005 < moved < 0.05
    drv.state_delay_ns = 150_000_000  # 0.4 s of stale arm states: zero commands
    await step_periods(node, drv, 40)
    assert all(np.all(c == 0) for c in drv.commands[-40:])
    drv.state_delay_ns = 0
    await step_periods(node, drv, 600, until=ended(node))
    st = node.last_status
    assert st.state is GoalState.DONE and not st.contact, st
    T = MODEL.forward_kinematics(drv.arm.q_rad)
    np.testing.assert_allclose(T[:3, 3], p0 + [0, 0.06, 0], atol=0.004)


async def test_gripper_goal_reports_holding(rig):
    node, drv, clock = rig()
    node.submit(goal(clock, 1, GoalKind.GRIPPER, close=True))
    await step_periods(node, drv, 100, until=ended(node))
    assert drv.closed
    assert node.last_status.state is GoalState.DONE and node.last_status.reason == "holding"


async def test_exception_in_period_fails_goal_and_loop_goes_on(rig):
    node, drv, clock = rig()
    node.submit(goal(clock, 1, GoalKind.LINE, direction=(0.0, 1.0, 0.0), distance_m=0.1))
    await step_periods(node, drv, 5)
    drv.fail_reads = True
    await step_periods(node, drv, 1)
    assert node.last_status.state is GoalState.FAILED and "driver fault" in node.last_status.reason
    assert np.all(drv.commands[-1] == 0)
    drv.fail_reads = False
    node.submit(goal(clock, 2, GoalKind.LINE, direction=(0.0, 1.0, 0.0), distance_m=0.02))
    await step_periods(node, drv, 200, until=ended(node))
    assert node.last_status.goal_id == 2 and node.last_status.state is GoalState.DONE


async def test_goals_over_the_bus_and_stop(rig, memory_bus):
    import asyncio

    node, drv, clock = rig()
    pub = memory_bus.publisher("control/goal", ControlGoal)
    pub.put(goal(clock, 7, GoalKind.GRIPPER, close=False))
    for _ in range(200):
        await step_periods(node, drv, 1)
        if node.active.goal is not None:
            break
        await asyncio.sleep(0.005)
    assert node.active.goal.goal_id == 7
    await node.stop()
    assert np.all(drv.commands[-1] == 0)


def test_make_model_roundtrip():
    m = make_model(5, np.eye(4), 6)
    assert m.valid and m.cloud_stamp_ns == 5


async def test_a_hold_goal_lasts_past_its_timeout_until_replaced(rig):
    """A hold is not a motion that can take too long: it runs until a new goal replaces it."""
    node, drv, clock = rig()
    node.submit(goal(clock, 1, GoalKind.HOLD, timeout_s=0.2))
    await step_periods(node, drv, 100)  # 1 s of service time, five times its timeout
    assert node.active.goal.goal_id == 1 and node.active.state is GoalState.RUNNING
    assert node.last_status.state is GoalState.RUNNING
    assert all(not np.any(c) for c in drv.commands)
    node.submit(goal(clock, 2, GoalKind.LINE, direction=(0.0, 1.0, 0.0), distance_m=0.02))
    await step_periods(node, drv, 2)
    assert node.active.goal.goal_id == 2


class _LateStateDriver(KinematicDriver):
    """The arm's state as it was ``late_ns`` ago (a slow bus or a busy machine), stamped then."""

    late_ns: int = 90_000_000
    history: list[tuple[int, np.ndarray]] | None = None

    async def read_state(self):
        from drivers.protocol import JointState

        now = self.clock.now_ns()
        if self.history is None:
            self.history = []
        self.history.append((now, self.arm.q_rad.copy()))
        stamp, q = next((t, q) for t, q in self.history if t >= now - self.late_ns)
        return JointState(stamp, q.copy(), np.zeros(6))


async def test_a_late_arm_state_cannot_carry_a_joint_past_its_limit(memory_bus):
    # joint 2 driven at full speed to a goal on its upper limit's margin, with every state
    # 90 ms late (inside the input deadline): the position rule must hold from where the joint
    # is by now, not from where it was, so the joint never enters the margin nor hits the stop
    cfg = ControlConfig()
    margin = cfg.diff_ik.limit_margin_rad
    upper = MODEL.upper_rad[1]
    q0 = HOME_RAD.copy()
    q0[1] = upper - 0.6
    clock = ManualClock(start_ns=START_NS)
    drv = _LateStateDriver(KinematicArm(model=ArmModel(), q_rad=q0.copy()), clock)
    node = ControlNode(cfg, memory_bus, clock, drv, ArmModel())
    q_goal = q0.copy()
    q_goal[1] = upper - 0.001
    node.submit(goal(clock, 1, GoalKind.MOVE_JOINTS, joints_rad=tuple(q_goal)))
    q_max = -np.inf
    for _ in range(300):
        await step_periods(node, drv, 1)
        q_max = max(q_max, drv.arm.q_rad[1])
    assert q_max > upper - 0.1, node.last_status  # it drove up to the limit's neighbourhood
    assert q_max <= upper - margin + 1e-3, upper - q_max
    assert_no_limit_violations(drv)


async def test_stop_now_from_another_thread_zeroes_every_period_until_the_loop_stops(rig):
    """``stop_now`` (a Zenoh thread: a node the loop depends on is gone) calls the driver's
    own thread-safe stop at once, and every period from then on sends zero although the joint
    goal still runs, until ``stop()`` on the loop ends the goal; the next goal then moves."""
    import threading

    node, drv, clock = rig()
    stopped_now: list[str] = []
    drv.stop_now = lambda: stopped_now.append(threading.current_thread().name)
    q_goal = HOME_RAD + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    node.submit(goal(clock, 1, GoalKind.MOVE_JOINTS, joints_rad=tuple(q_goal)))
    await step_periods(node, drv, 30)
    assert np.any(drv.commands[-1]), "the goal moves the arm"
    thread = threading.Thread(target=node.stop_now, name="zenoh-callback")
    thread.start()
    thread.join()
    assert stopped_now == ["zenoh-callback"]
    n = len(drv.commands)
    await step_periods(node, drv, 5)
    assert all(not np.any(q) for q in drv.commands[n:])
    assert node.active.state is GoalState.RUNNING  # only the loop ends the goal
    assert np.all(drv.arm.qdot_radps == 0)  # the simulated arm's own integration: at rest
    await node.stop()
    assert node.last_status.state is GoalState.CANCELLED and not node.stop_requested
    node.submit(goal(clock, 2, GoalKind.MOVE_JOINTS, joints_rad=tuple(q_goal)))
    await step_periods(node, drv, 30)
    assert np.any(drv.commands[-1]), "the next goal moves again"
