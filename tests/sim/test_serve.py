"""The world served on the bus (``sim.serve``): a served camera renders one frame per request,
of the world's newest instant, posed as the world's camera; the truth round-trips; shutdown
stops the arm first and refuses commands from then on."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from drivers.bus_camera import BusCamera
from drivers.config import BusCameraConfig
from schemas.base import Header
from schemas.served import ArmCommand
from service.bus import MemoryBus
from service.clock import MonotonicClock
from sim.scenario import Scenario, make_world
from sim.serve import SimServer, truth_message, truth_of


@pytest.fixture
async def served(memory_network):
    clock = MonotonicClock()
    world = make_world(Scenario.from_seed(2), clock)
    server_bus = MemoryBus.open(robot="test", clock=clock, network=memory_network)
    client_bus = MemoryBus.open(robot="test", clock=clock, network=memory_network)
    server = SimServer(world, server_bus, clock, cameras=["head"])
    await server.start()
    try:
        yield world, server, client_bus, clock
    finally:
        await server.stop()
        client_bus.close()
        server_bus.close()


async def test_a_served_camera_renders_one_frame_per_request_of_now(served) -> None:
    world, server, client_bus, clock = served
    cfg = BusCameraConfig(request=True, queue_frames=1, frame_timeout_s=20.0)
    await asyncio.sleep(0.3)
    assert server.counters.frames == 0  # nobody asked: nothing rendered
    async with BusCamera("head", cfg, client_bus, clock) as cam:
        returned_ns = 0
        for _ in range(3):
            frame = await cam.next_frame()
            # rendered for this request: a snapshot of the world taken after the last frame
            # came back (the pause below spans many camera periods), not one kept in a queue
            assert frame.stamp_ns > returned_ns
            returned_ns = clock.now_ns()
            np.testing.assert_array_equal(
                frame.T_world_camera, world.cameras["head"].T_world_camera
            )
            assert frame.depth_m.shape == (frame.intrinsics.height, frame.intrinsics.width)
            assert np.any(frame.depth_m > 0)
            await asyncio.sleep(0.3)
        requests = cam._requests.seq  # the requests sent (one per call, and re-sent ones)
    await asyncio.sleep(0.2)
    assert 3 <= server.counters.frames <= requests


async def test_the_truth_survives_the_wire(served) -> None:
    world, *_ = served
    t = world.truth()
    back = truth_of(truth_message(t))
    assert back.plug_state == t.plug_state and back.seated_in == t.seated_in
    np.testing.assert_array_equal(back.centerline_m, t.centerline_m)
    np.testing.assert_array_equal(back.T_world_ee, t.T_world_ee)
    assert back.counters == t.counters


async def test_shutdown_stops_the_arm_first_and_refuses_commands(served) -> None:
    world, server, _, clock = served
    moving = np.array([0.2, 0, 0, 0, 0, 0])
    assert server.arm.apply(ArmCommand(header=Header(stamp_ns=clock.now_ns()), qdot_radps=moving))
    for _ in range(400):
        if world.truth().qdot_radps[0] > 0:
            break
        await asyncio.sleep(0.005)
    server.arm.halt()
    cmd = ArmCommand(header=Header(stamp_ns=clock.now_ns()), qdot_radps=moving)
    assert not server.arm.apply(cmd)
    for _ in range(400):
        if not np.any(world.truth().qdot_radps):
            break
        await asyncio.sleep(0.005)
    assert not np.any(world.truth().qdot_radps)
