"""The phase machine against a scripted robot on the memory bus (the Bus's own code, the client a
second session): transitions, verdicts, refusals, malformed requests, cancel, bounded retries,
the status stream."""

from __future__ import annotations

import asyncio

import numpy as np
import numpy.ma  # noqa: F401  (numpy loads it on first use: here, not while statuses are timed)
import pytest
from fake_robot import SOURCE, TARGET, FakeRobot

from schemas.base import Header
from schemas.messages import GoalKind, Phase, TaskRequest, TaskResult, TaskStatus
from service.bus import MemoryBus, MemoryNetwork, QueryError
from service.clock import ScaledClock
from service.task.config import TaskConfig
from service.task.node import TaskNode

SPEED = 4.0


@pytest.fixture
async def rig(request):
    fail_kinds = getattr(request, "param", ())
    clock = ScaledClock(SPEED)
    net = MemoryNetwork()  # the server's and the client's sessions meet on it
    server = MemoryBus.open(robot="t", clock=clock, network=net)
    client = MemoryBus.open(robot="t", clock=clock, network=net)
    cfg = TaskConfig(settle_s=0.05)
    node = TaskNode(cfg, server, clock)
    robot = FakeRobot(server, clock, fail_kinds=fail_kinds)
    tasks = [asyncio.create_task(node.run()), asyncio.create_task(robot.run())]
    await asyncio.sleep(0.5)
    try:
        yield node, robot, client, clock
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        client.close()
        server.close()


def _request(timeout_s: float = 60.0) -> TaskRequest:
    return TaskRequest(header=Header(stamp_ns=0), cable_profile="power", timeout_s=timeout_s)


async def test_a_task_runs_all_phases_and_succeeds_from_its_own_sensing(rig):
    node, robot, client, _ = rig
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    assert result.final_phase == Phase.DONE
    assert list(result.phase_durations_s) == [
        "initialize",
        "grasp",
        "unplug",
        "pre_insert",
        "insert",
    ]
    assert np.allclose(robot.tip, TARGET)  # the fake's truth: the plug ended in the target
    kinds = [g.kind for g in robot.goals]
    assert kinds.index(GoalKind.ALIGN) < max(i for i, k in enumerate(kinds) if k == GoalKind.LINE)


async def test_a_second_request_while_running_is_refused(rig):
    node, robot, client, _ = rig
    robot.goal_time_s = 0.5
    first = asyncio.create_task(client.query("task/run", _request(), TaskResult, timeout_s=60))
    await asyncio.sleep(0.5)
    with pytest.raises(QueryError, match="is running"):
        await client.query("task/run", _request(), TaskResult, timeout_s=10)
    await client.query("task/cancel", None, TaskStatus, timeout_s=10)
    assert (await first).final_phase == Phase.CANCELLED


async def test_a_malformed_request_gets_an_error_reply_naming_the_problem(rig):
    node, robot, client, _ = rig

    def ask_raw() -> list[str]:  # a raw session query, off the loop that serves it
        replies = client.session.get(client.key("task/run"), payload=b"\x93not-a-map", timeout=5)
        return [r.err.payload.to_bytes().decode() for r in replies if r.err is not None]

    errs = await asyncio.to_thread(ask_raw)
    assert errs and "bad request" in errs[0]
    # and the service still answers
    st = await client.query("task/cancel", None, TaskStatus, timeout_s=10)
    assert st.running is False


async def test_an_empty_run_request_is_refused_with_the_reason_and_nothing_moves(rig):
    node, robot, client, _ = rig

    def ask_empty() -> tuple[list[str], int]:  # a raw Zenoh query without any payload
        replies = list(client.session.get(client.key("task/run"), timeout=5))
        errs = [r.err.payload.to_bytes().decode() for r in replies if r.err is not None]
        return errs, sum(r.ok is not None for r in replies)

    errs, oks = await asyncio.to_thread(ask_empty)
    assert oks == 0 and len(errs) == 1 and "empty task/run request" in errs[0], errs
    await asyncio.sleep(0.5)
    assert robot.goals == [] and not node.busy  # no goal reached the (fake) control loop
    assert node.results == []


async def test_task_after_task_takes_the_plug_from_where_the_last_one_left_it(rig):
    """The second task starts with the arm where the first ended (near the target) and the plug
    seated in the target: it returns to the observation pose first, takes the empty hole (the
    first task's source) as its target and plugs the cable back there."""
    node, robot, client, _ = rig
    first = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert first.success, first.failure_reason
    assert np.allclose(robot.tip, TARGET)
    observe = np.asarray(node.cfg.observe_joints_rad)
    assert not np.allclose(robot.q, observe)  # the first task left the arm elsewhere
    n_first = len(robot.goals)
    second = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert second.success, second.failure_reason
    assert np.allclose(robot.tip, SOURCE)  # the fake's truth: back in the first socket
    goals = robot.goals[n_first:]
    assert goals[0].kind == GoalKind.MOVE_JOINTS
    assert np.allclose(goals[0].goal.joints_rad, observe)


async def test_a_plug_that_did_not_come_out_is_let_go_before_the_arm_returns_to_look(rig):
    """The pull left the plug in its socket: the grasp is tried again from the observation
    pose, and the closed fingers open before the arm moves there (dragging the anchored cable
    stalls the arm short of the pose); the second grasp pulls the plug out."""
    node, robot, client, _ = rig
    robot.stuck_pulls = 1
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    assert result.retries.get("unplug") == 1 and not result.retries.get("grasp")
    assert np.allclose(robot.tip, TARGET)
    kinds = [g.kind for g in robot.goals]
    second_look = kinds.index(GoalKind.MOVE_JOINTS, 1)
    assert robot.goals[second_look - 1].kind == GoalKind.GRIPPER
    assert not robot.goals[second_look - 1].goal.close


async def test_a_plug_measured_out_of_its_socket_is_out_whatever_the_models_tip(rig):
    """After the pull the model's tip is still at the wall (it missed the plug's move) while
    perception measures the plug out: the rigid plug, measured on its own, decides; the task
    goes on holding it instead of letting go of a plug that is out."""
    node, robot, client, _ = rig
    robot.lagging_pulls = 1
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    assert not result.retries.get("unplug")
    opens = sum(g.kind == GoalKind.GRIPPER and not g.goal.close for g in robot.goals)
    assert opens == 2  # before the grasp and at the release: the held plug never let go


async def test_a_plug_measured_out_is_out_though_the_held_cable_cannot_be_modelled(rig):
    """After the pull the held cable's models are invalid (too steep or too short to fit) but
    perception measures the plug out of its socket: the unplug check takes the measured plug,
    and the task goes on with one pull, never a second one for want of a model."""
    node, robot, client, _ = rig
    robot.unmodelled_pulls = 1
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    assert not result.retries.get("unplug")
    pulls = [
        g for g in robot.goals if g.kind == GoalKind.LINE and g.goal.direction == (0.0, 1.0, 0.0)
    ]
    assert len(pulls) == 1


async def test_a_model_with_the_plug_at_the_target_socket_is_refused(rig):
    """Perception's target must be the empty hole: a plug tip at the socket it found means it
    took the occupied socket, and the task does not grasp from that."""
    node, robot, client, _ = rig
    robot.empty_socket = lambda: robot.tip.copy()  # the "target" is where the plug sits
    req = TaskRequest(header=Header(stamp_ns=0), cable_profile="power", timeout_s=30)
    result = await client.query("task/run", req, TaskResult, timeout_s=40)
    assert not result.success and result.failed_phase == Phase.INITIALIZE
    assert "holds the plug" in result.failure_reason
    assert GoalKind.GRIPPER not in [g.kind for g in robot.goals]


async def test_cancel_stops_the_arm_and_ends_cancelled(rig):
    node, robot, client, clock = rig
    robot.goal_time_s = 2.0  # every goal takes a while: cancel lands mid-goal
    run = asyncio.create_task(client.query("task/run", _request(), TaskResult, timeout_s=60))
    await asyncio.sleep(1.0)
    n_before = len(robot.goals)
    st = await client.query("task/cancel", None, TaskStatus, timeout_s=10)
    result = await run
    assert result.final_phase == Phase.CANCELLED and not result.success
    assert st.running is False
    assert GoalKind.HOLD in [g.kind for g in robot.goals[n_before:]]


@pytest.mark.parametrize("rig", [(GoalKind.ALIGN,)], indirect=True)
async def test_retries_are_bounded_then_the_task_fails_with_phase_and_reason(rig):
    node, robot, client, _ = rig
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert not result.success
    assert result.failed_phase == Phase.PRE_INSERT
    assert "alignment did not converge" in result.failure_reason
    assert result.retries["pre_insert"] == node.cfg.retries.pre_insert
    assert sum(g.kind == GoalKind.ALIGN for g in robot.goals) == node.cfg.retries.pre_insert + 1


async def test_status_is_published_at_10_hz_or_more_while_running(rig):
    node, robot, client, clock = rig
    robot.goal_time_s = 0.3
    sub = client.subscribe("task/status", TaskStatus, maxsize=512)
    run = asyncio.create_task(client.query("task/run", _request(), TaskResult, timeout_s=60))
    t0 = clock.now_ns()
    stamps = []
    async for st in sub:
        if st.running:
            stamps.append(st.header.stamp_ns)
        if clock.now_ns() - t0 > 2e9:
            break
    await client.query("task/cancel", None, TaskStatus, timeout_s=10)
    await run
    # 10 Hz on the event loop's schedule: about 20 in the 2 s; on a busy machine a tick may
    # come a period late, so a gap of up to three periods is a late tick, a longer one a
    # publisher that stopped
    gaps_s = np.diff(stamps) / 1e9
    assert len(stamps) >= 18 and gaps_s.max() <= 0.3, gaps_s


async def test_stop_after_runs_only_the_phases_asked_for(rig):
    node, robot, client, _ = rig
    req = TaskRequest(
        header=Header(stamp_ns=0), cable_profile="power", timeout_s=60, stop_after="grasp"
    )
    result = await client.query("task/run", req, TaskResult, timeout_s=60)
    assert result.success and list(result.phase_durations_s) == ["initialize", "grasp"]
    assert robot.closed and GoalKind.ALIGN not in [g.kind for g in robot.goals]


async def test_a_lost_goal_is_sent_again_and_run_once(rig):
    node, robot, client, _ = rig
    real_put = node.control._pub.put
    dropped = []

    def lossy_put(msg):  # the first put of every goal is lost on the wire
        if msg.goal_id not in dropped:
            dropped.append(msg.goal_id)
            return False
        return real_put(msg)

    node.control._pub.put = lossy_put
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    ids = [g.goal_id for g in robot.goals]
    assert len(ids) == len(set(ids)) and node.control.resends >= len(ids)


async def test_an_unknown_target_socket_is_refused_and_nothing_moves(rig):
    node, robot, client, _ = rig
    req = TaskRequest(
        header=Header(stamp_ns=0), target_socket="kitchen", cable_profile="power", timeout_s=10
    )
    with pytest.raises(QueryError, match="unknown target socket 'kitchen'"):
        await client.query("task/run", req, TaskResult, timeout_s=10)
    assert robot.goals == []


async def test_the_alignment_residual_across_the_socket_axis_is_removed_before_insertion(rig):
    node, robot, client, _ = rig
    robot.align_offset = np.array([0.008, 0.004, -0.006])  # 1 cm off the axis, 4 mm along it
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    i_align = max(i for i, g in enumerate(robot.goals) if g.kind == GoalKind.ALIGN)
    centring, push = robot.goals[i_align + 1], robot.goals[i_align + 2]
    assert centring.kind == GoalKind.LINE and not centring.goal.stop_on_contact
    assert abs(centring.goal.direction[1]) < 1e-9  # across the socket axis (world y) only
    assert centring.goal.distance_m == pytest.approx(0.01, abs=1e-6)
    assert push.kind == GoalKind.LINE and push.goal.stop_on_contact
    assert not np.allclose(robot.tips[robot.goals[i_align].goal_id][[0, 2]], TARGET[[0, 2]])
    assert np.allclose(robot.tips[centring.goal_id][[0, 2]], TARGET[[0, 2]], atol=1e-6)


async def test_a_residual_beyond_center_max_realigns_instead_of_moving(rig):
    node, robot, client, _ = rig
    robot.align_offset = np.array([0.03, 0.0, 0.0])  # the estimate disagrees with the servo
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert not result.success and result.failed_phase == Phase.PRE_INSERT
    assert "off the socket axis" in result.failure_reason
    assert [g.kind for g in robot.goals].count(GoalKind.ALIGN) == 1 + node.cfg.retries.pre_insert


@pytest.mark.parametrize(("offset_m", "reinserts"), [(0.010, 1), (0.005, 0)])
async def test_the_gripper_lets_go_only_of_a_tip_within_the_seated_tolerance(
    rig, offset_m, reinserts
):
    """10 mm off the socket centre after the push (on the face, beyond the 8 mm tolerance):
    withdraw and push again, never open the fingers there; 5 mm (a seated plug seen with the
    model's error): let go."""
    node, robot, client, _ = rig
    robot.insert_misses, robot.miss_offset = 1, np.array([offset_m, 0.0, 0.0])
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    assert result.retries.get("insert", 0) == reinserts
    i_push = next(
        i for i, g in enumerate(robot.goals) if g.kind == GoalKind.LINE and g.goal.stop_on_contact
    )
    opens = [g for g in robot.goals[i_push:] if g.kind == GoalKind.GRIPPER and not g.goal.close]
    first_open_tip = robot.tips[opens[0].goal_id]
    assert np.linalg.norm(first_open_tip - TARGET) == pytest.approx(
        0.0 if reinserts else offset_m, abs=1e-9
    )


async def test_a_hidden_cable_after_release_gets_a_second_look_from_the_observation_pose(rig):
    """The raised open hand hides the cable (invalid models) after the retreat: the task looks
    again from the observation pose and confirms the seated plug from there."""
    node, robot, client, _ = rig
    robot.hidden_retreats = 1
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    i_open = max(
        i for i, g in enumerate(robot.goals) if g.kind == GoalKind.GRIPPER and not g.goal.close
    )
    after = [g.kind for g in robot.goals[i_open + 1 :] if g.kind != GoalKind.HOLD]
    assert after == [GoalKind.LINE, GoalKind.MOVE_JOINTS]  # retreat, look; observe, look


async def test_a_plug_gone_after_release_fails_after_the_second_look(rig):
    node, robot, client, _ = rig
    robot.hidden_retreats = 5  # never seen again
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert not result.success and result.failed_phase == Phase.INSERT
    assert "after release" in result.failure_reason
    i_open = max(
        i for i, g in enumerate(robot.goals) if g.kind == GoalKind.GRIPPER and not g.goal.close
    )
    after = [g.kind for g in robot.goals[i_open + 1 :] if g.kind != GoalKind.HOLD]
    assert after == [GoalKind.LINE, GoalKind.MOVE_JOINTS]


@pytest.mark.parametrize("publish_plug", [True, False])
async def test_after_release_the_measured_plug_decides_over_a_bent_model(rig, publish_plug):
    """After the release the freed cable hangs from the plug and its model's tip lands 9.6 cm
    off (seen with the HDMI cable) while perception still measures the plug in the socket: the
    measured plug decides. Without a measured plug the model's tip is all there is: failed."""
    node, robot, client, _ = rig
    robot.model_error_after_release = np.array([0.0, 0.04, -0.087])
    robot.publish_plug = publish_plug
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success is publish_plug, result.failure_reason
    if not publish_plug:
        assert "after release: model: tip 87.0 mm off the socket axis" in result.failure_reason


async def test_a_model_a_second_after_the_alignment_is_waited_for_not_realigned(rig):
    """The arm holds where the alignment stopped while perception and modelling catch up (a
    loaded machine, a close view that needs a few frames): a valid model that arrives within
    the phases' usual wait for a look is used; the alignment is not run again."""
    node, robot, client, _ = rig
    robot.late_model_s = 1.0
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    assert result.success, result.failure_reason
    assert sum(g.kind == GoalKind.ALIGN for g in robot.goals) == 1
    assert not result.retries.get("pre_insert")


@pytest.mark.parametrize("hidden", [1, 3])
async def test_no_model_after_the_alignment_realigns_and_never_inserts_blind(rig, hidden):
    """The cable out of view where the alignment stopped (the held HDMI cable showed too few
    points at times): the phase aligns again; it inserts only after a look at the tip."""
    node, robot, client, _ = rig
    robot.hidden_aligns = hidden
    result = await client.query("task/run", _request(), TaskResult, timeout_s=60)
    kinds = [g.kind for g in robot.goals]
    first_align = kinds.index(GoalKind.ALIGN)
    pushes = [
        i for i, g in enumerate(robot.goals) if g.kind == GoalKind.LINE and g.goal.stop_on_contact
    ]
    aligns = [i for i, k in enumerate(kinds) if k == GoalKind.ALIGN]
    assert kinds[first_align : first_align + min(hidden, 3)] == [GoalKind.ALIGN] * min(hidden, 3)
    if hidden <= node.cfg.retries.pre_insert:
        assert result.success, result.failure_reason
        assert len(aligns) == hidden + 1 and pushes and pushes[0] > aligns[-1]
    else:
        assert not result.success and result.failed_phase == Phase.PRE_INSERT
        assert "no valid cable model after the alignment" in result.failure_reason
        assert not pushes  # nothing moved towards the socket on no model
