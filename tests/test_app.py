"""The process (service/app.py) on the simulator, watched by a second Zenoh session as a client:
the nodes' liveliness tokens (one each, gone while a crashed node waits to restart, back after),
the arm's last published state after a stop (cancel, a crash, shutdown) against the
simulator's truth, and the hand camera's pose source (`arm/state`) against the arm model."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from schemas.base import Header
from schemas.messages import (
    ArmState,
    CancelRequest,
    ControlGoal,
    ControlStatus,
    GoalKind,
    GoalState,
    TaskStatus,
)
from service.app import Service
from service.bus import Bus
from service.bus.loopback import free_port, loopback_config
from service.config import ServiceConfig
from service.kinematics.jaco import HOME_RAD, ArmModel

pytestmark = [pytest.mark.slow, pytest.mark.timeout(400)]

NODES = ["control", "modeling", "perception", "task"]
AT_REST_RADPS = 1e-3
GUARD_S = 60.0  # a deadlock guard, not a speed requirement (a loaded machine is slow)


def _tokens(client: Bus) -> list[str]:
    replies = client.session.liveliness().get(client.key("health/*"), timeout=2.0)
    return sorted(str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok is not None)


async def _move(client: Bus, svc: Service, states, goal_id: int, dq: float) -> None:
    """Put a joint move (joint 1 turns by ``dq``) and wait until the arm reads moving."""
    joints = HOME_RAD.copy()
    joints[0] += dq
    goal = ControlGoal.of(
        Header(stamp_ns=svc.clock.now_ns()), goal_id, GoalKind.MOVE_JOINTS, joints_rad=tuple(joints)
    )
    pub = client.publisher("control/goal", ControlGoal)
    async with asyncio.timeout(GUARD_S):
        while True:
            pub.put(goal)  # (re-put: a sample right after a declaration may be lost)
            await asyncio.sleep(0.1)
            st = states.get()
            if st is not None and np.max(np.abs(st.velocity_radps)) > 0.05:
                return


async def _until_at_rest(states) -> ArmState:
    async with asyncio.timeout(GUARD_S):
        while True:
            st = await states.wait_new(5.0)
            if st is not None and np.max(np.abs(st.velocity_radps)) < AT_REST_RADPS:
                return st


async def test_tokens_follow_the_nodes_and_every_stop_is_seen_on_arm_state():
    port = free_port()
    cfg = ServiceConfig(bus=loopback_config(port))
    svc = Service(cfg)
    await svc.start()
    client = Bus.open(loopback_config(connect_ports=[port]), robot=cfg.robot, clock=svc.clock)
    try:
        states = client.latest("arm/state", ArmState)
        await asyncio.sleep(0.5)
        assert await asyncio.to_thread(_tokens, client) == NODES  # each declared once

        # cancel: the hold stops the arm, and arm/state shows it stopped (read back)
        await _move(client, svc, states, 1001, 0.4)
        cancel = CancelRequest(header=Header(stamp_ns=0), reason="test")
        await client.query("task/cancel", cancel, TaskStatus, timeout_s=10)
        st = await _until_at_rest(states)
        assert not np.any(st.command_radps)
        assert np.max(np.abs(svc.world.truth().qdot_radps)) < AT_REST_RADPS
        # a camera on the hand is posed from arm/state: once the service has taken the message,
        # the pose at its stamp is the forward kinematics of its joints
        T_fk = ArmModel().forward_kinematics(st.position_rad)
        async with asyncio.timeout(GUARD_S):
            while (T := svc.ee_pose_at(st.header.stamp_ns)) is None or not np.allclose(
                T, T_fk, atol=1e-9
            ):
                await asyncio.sleep(0.01)

        # a crash (the task node): the arm stops, its token is gone during the back-off,
        # and back once the node restarted
        await _move(client, svc, states, 1002, -0.4)
        task = svc.nodes["task"]
        publish = task._publish_status

        def crash_once(*a):
            task._publish_status = publish
            raise RuntimeError("test: task node crash")

        task._publish_status = crash_once
        async with asyncio.timeout(GUARD_S):
            while svc.crashes.get("task", 0) == 0:
                await asyncio.sleep(0.01)
        assert "task" not in await asyncio.to_thread(_tokens, client)
        st = await _until_at_rest(states)
        assert not np.any(st.command_radps)
        async with asyncio.timeout(GUARD_S):
            while await asyncio.to_thread(_tokens, client) != NODES:
                await asyncio.sleep(0.2)
        # the restarted node serves task/cancel once (one queryable, not two)
        replies = await asyncio.to_thread(
            lambda: list(client.session.get(client.key("task/cancel"), timeout=5))
        )
        assert len(replies) == 1 and replies[0].ok is not None

        # the control loop's own crash: health/control (declared once, by the process) goes
        # with it while it waits to restart, the arm reads at rest, and it comes back
        await _move(client, svc, states, 1004, -0.4)
        control = svc.nodes["control"]
        step = control.step_once

        async def crash_step():
            control.step_once = step
            raise RuntimeError("test: control loop crash")

        control.step_once = crash_step
        async with asyncio.timeout(GUARD_S):
            while svc.crashes.get("control", 0) == 0:
                await asyncio.sleep(0.01)
        assert "control" not in await asyncio.to_thread(_tokens, client)
        assert np.max(np.abs(svc.world.truth().qdot_radps)) < AT_REST_RADPS
        async with asyncio.timeout(GUARD_S):
            while await asyncio.to_thread(_tokens, client) != NODES:
                await asyncio.sleep(0.2)

        # shutdown while the arm moves: the last arm/state a watcher gets shows it at rest
        sub = client.subscribe("arm/state", ArmState, maxsize=1000)
        await _move(client, svc, states, 1003, 0.4)
        await svc.stop()
        await asyncio.sleep(0.5)
        seen = []
        while (m := sub.get_nowait()) is not None:
            seen.append(m)
        assert seen
        last = seen[-1]
        assert np.max(np.abs(last.velocity_radps)) < AT_REST_RADPS, last.velocity_radps
        assert not np.any(last.command_radps)
        truth = svc.world.truth()
        assert np.max(np.abs(truth.qdot_radps)) < AT_REST_RADPS  # the arm really stopped
        np.testing.assert_allclose(last.position_rad, truth.q_rad, atol=1e-6)
    finally:
        client.close()
        await svc.stop()


async def test_a_process_runs_its_nodes_only_and_stops_the_arm_when_a_peer_node_is_gone():
    """``[service] nodes = ["control", "task"]``: the process runs those two nodes (their tokens
    only); a perception node of another process (its token on a client's session) that dies
    mid-move stops the arm (the goal ends cancelled; the simulator's truth), as a crash of a
    node of this process would, and the next goal runs."""
    port = free_port()
    cfg = ServiceConfig.model_validate(
        {"bus": loopback_config(port).model_dump(), "service": {"nodes": ["control", "task"]}}
    )
    svc = Service(cfg)
    await svc.start()
    client = Bus.open(loopback_config(connect_ports=[port]), robot=cfg.robot, clock=svc.clock)
    try:
        assert sorted(svc.nodes) == ["control", "task"]
        perception = client.liveliness("perception")
        await asyncio.sleep(0.5)
        assert await asyncio.to_thread(_tokens, client) == ["control", "perception", "task"]
        states = client.latest("arm/state", ArmState)
        statuses = client.subscribe("control/status", ControlStatus, maxsize=1000)
        await _move(client, svc, states, 2000, 0.4)
        perception.undeclare()
        async with asyncio.timeout(GUARD_S):
            while True:
                st = await statuses.recv()
                if st.goal_id == 2000 and st.state != GoalState.RUNNING:
                    break
        assert st.state == GoalState.CANCELLED and st.reason == "arm stopped", st
        await _until_at_rest(states)
        assert np.max(np.abs(svc.world.truth().qdot_radps)) < AT_REST_RADPS
        await _move(client, svc, states, 2001, -0.4)  # the next goal runs
    finally:
        client.close()
        await svc.stop()
