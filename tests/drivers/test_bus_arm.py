"""The arm served on the bus (``drivers.bus_arm.BusArm`` against ``sim.serve.SimServer``): the
arm moves as commanded by the world's truth, stops by itself when commands go quiet, bad
commands are never sent, and a silent or vanished server is a DriverError."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from drivers.bus_arm import BusArm, checked_velocity
from drivers.config import BusArmConfig
from drivers.protocol import DriverError
from schemas.base import Header
from schemas.served import ArmCommand
from service.bus import MemoryBus
from service.clock import MonotonicClock
from service.kinematics.jaco import VELOCITY_LIMITS_RADPS
from sim.scenario import Scenario, make_world
from sim.serve import SimServer, query_truth


async def _until(cond, limit_s: float = 10.0) -> None:
    """Wait until ``cond()``; fail after ``limit_s``: a bound, not a speed."""
    for _ in range(int(limit_s / 0.005)):
        if cond():
            return
        await asyncio.sleep(0.005)
    raise AssertionError("condition not reached")


@pytest.fixture
async def served(memory_network):
    clock = MonotonicClock()
    world = make_world(Scenario.from_seed(1), clock)
    server_bus = MemoryBus.open(robot="test", clock=clock, network=memory_network)
    client_bus = MemoryBus.open(robot="test", clock=clock, network=memory_network)
    server = SimServer(world, server_bus, clock, cameras=[])
    await server.start()
    # the world's thread shares this loaded test process: a state may be late by more than
    # the deployment's 0.25 s without anything being wrong here
    arm = BusArm(BusArmConfig(connect_timeout_s=5.0, state_timeout_s=2.0), client_bus, clock)
    await arm.__aenter__()
    try:
        yield world, server, arm, client_bus
    finally:
        await arm.__aexit__(None, None, None)
        await server.stop()
        client_bus.close()
        server_bus.close()


async def test_the_arm_moves_as_commanded_and_reads_back_the_worlds_joints(served) -> None:
    world, server, arm, _ = served
    q0 = world.truth().q_rad.copy()
    qd = np.array([0.2, 0.0, 0.0, 0.0, 0.0, -0.1])

    async def command_until_moved() -> None:
        while world.truth().q_rad[0] - q0[0] < 0.02:
            await arm.send_velocity(qd)
            await asyncio.sleep(0.005)

    await asyncio.wait_for(command_until_moved(), 10.0)
    await arm.stop()
    await _until(lambda: not np.any(world.truth().qdot_radps))
    moved = world.truth().q_rad - q0
    # joint 6 moved at -1/2 of joint 1's rate, the others not at all (the world's truth)
    assert moved[5] == pytest.approx(-0.5 * moved[0], rel=0.05)
    assert np.all(moved[1:5] == 0.0)
    await _until(lambda: np.array_equal(world.joint_state().position_rad, world.truth().q_rad))
    await asyncio.sleep(0.05)
    state = await arm.read_state()
    np.testing.assert_array_equal(state.position_rad, world.truth().q_rad)


async def test_the_arm_stops_by_itself_when_the_commands_go_quiet(served) -> None:
    world, _, arm, _ = served
    qd = np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0])
    for _ in range(5):
        await arm.send_velocity(qd)
        await asyncio.sleep(0.005)
    await _until(lambda: world.truth().qdot_radps[4] > 0)
    # no stop, no more commands: the command in force goes stale after two periods
    await _until(lambda: not np.any(world.truth().qdot_radps))
    assert world.arm.counters.stale_steps > 0


async def test_nan_and_out_of_limit_commands_are_never_sent(served) -> None:
    world, server, arm, _ = served
    sent = arm.commands_sent
    with pytest.raises(DriverError, match="finite"):
        await arm.send_velocity(np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(DriverError, match="finite"):
        await arm.send_velocity(np.zeros(5))
    over = np.zeros(6)
    over[2] = VELOCITY_LIMITS_RADPS[2] * 1.01
    with pytest.raises(DriverError, match="joint 3 .* beyond its limit"):
        await arm.send_velocity(over)
    assert arm.commands_sent == sent
    np.testing.assert_array_equal(checked_velocity(VELOCITY_LIMITS_RADPS), VELOCITY_LIMITS_RADPS)


async def test_the_server_refuses_out_of_order_and_future_commands(served) -> None:
    world, server, _, _ = served
    now = world.clock.now_ns()

    def cmd(stamp_ns: int) -> ArmCommand:
        return ArmCommand(header=Header(stamp_ns=stamp_ns), qdot_radps=np.zeros(6))

    assert server.arm.apply(cmd(now))
    assert not server.arm.apply(cmd(now - 1_000_000))  # older than the one in force
    assert not server.arm.apply(cmd(world.clock.now_ns() + 100_000_000))  # 0.1 s ahead
    assert server.counters.refused == 2


async def test_the_fingers_follow_the_wanted_state(served) -> None:
    world, _, arm, _ = served
    assert not world.gripper.closing
    await arm.set_gripper(True)
    await _until(lambda: world.gripper.closing)
    await _until(lambda: not world.gripper.moving)
    await asyncio.sleep(0.02)
    assert (await arm.gripper_state()).closed
    await arm.set_gripper(False)
    await _until(lambda: not world.gripper.closing)


async def test_a_silent_server_is_a_driver_error(served) -> None:
    world, server, arm, _ = served
    await arm.read_state()
    server._world_task.cancel()  # the world stops stepping: no state any more
    await asyncio.gather(server._world_task, return_exceptions=True)
    await asyncio.sleep(arm.cfg.state_timeout_s + 0.05)
    with pytest.raises(DriverError, match="old"):
        await arm.read_state()
    with pytest.raises(DriverError, match="old"):
        await arm.send_velocity(np.full(6, 0.1))
    await arm.send_velocity(np.zeros(6))  # zero may always go out


async def test_a_vanished_server_is_a_driver_error(served) -> None:
    world, server, arm, _ = served
    await arm.read_state()
    server._token.undeclare()
    await _until(lambda: "sim" not in arm._health.alive)
    with pytest.raises(DriverError, match="gone"):
        await arm.read_state()


async def test_no_server_fails_the_connection_with_the_reason(memory_network) -> None:
    clock = MonotonicClock()
    bus = MemoryBus.open(robot="test", clock=clock, network=memory_network)
    try:
        with pytest.raises(DriverError, match="no server"):
            async with BusArm(BusArmConfig(connect_timeout_s=0.2), bus, clock):
                pass
    finally:
        bus.close()


async def test_the_truth_query_gives_the_worlds_truth(served) -> None:
    world, _, _, client_bus = served
    truth = await query_truth(client_bus)
    direct = world.truth()
    assert truth.plug_state == direct.plug_state and truth.seated_in == "source"
    np.testing.assert_allclose(truth.T_world_target, direct.T_world_target)
    np.testing.assert_allclose(truth.plug_tip_m, direct.plug_tip_m, atol=1e-6)


async def test_stop_now_from_another_thread_is_a_zero_command_the_server_applies(served) -> None:
    """``stop_now`` (a Zenoh callback's thread, the control loop elsewhere) puts a zero command
    at once, with the fingers' wanted state; the server applies it and the arm stops."""
    import threading

    world, server, arm, client_bus = served
    seen = client_bus.subscribe("sim/arm/command", ArmCommand, maxsize=256)
    await arm.set_gripper(True)
    await arm.send_velocity(np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0]))
    await _until(lambda: world.truth().qdot_radps[0] > 0)
    applied = server.counters.commands
    thread = threading.Thread(target=arm.stop_now)
    thread.start()
    thread.join()
    await _until(lambda: server.counters.commands > applied)
    await _until(lambda: not np.any(world.truth().qdot_radps))
    commands = []
    while (c := seen.get_nowait()) is not None:
        commands.append(c)
    last = commands[-1]
    assert not np.any(last.qdot_radps) and last.gripper_closed is True
    assert last.header.stamp_ns > commands[-2].header.stamp_ns
