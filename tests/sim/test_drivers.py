"""The sim drivers implement drivers.protocol on a running world (on a fast ScaledClock)."""

import asyncio

import numpy as np
import pytest

from drivers.protocol import Arm, DriverError, RGBDCamera
from service.clock import ScaledClock
from sim.config import SimConfig
from sim.drivers import SimArm, SimCamera, sim_drivers
from sim.scenario import Scenario, make_world


@pytest.fixture
async def running():
    """(world, scenario, clock) with the world coroutine running; cancelled afterwards."""
    clock = ScaledClock(2.0)
    scenario = Scenario.from_seed(4, config=SimConfig(wrist={"drop_probability": 0.5}))
    world = make_world(scenario, clock)
    task = asyncio.create_task(world.run())
    yield world, scenario, clock
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task


async def test_drivers_satisfy_the_protocols(running):
    world, scenario, clock = running
    arm, wrist, head = sim_drivers(world, scenario, clock)
    assert isinstance(arm, Arm) and isinstance(wrist, RGBDCamera) and isinstance(head, RGBDCamera)
    assert not hasattr(arm, "truth") and not hasattr(wrist, "truth")


async def test_arm_driver_moves_stops_on_stale_and_on_exit(running):
    world, _, clock = running
    async with SimArm(world) as arm:
        s0 = await arm.read_state()
        for _ in range(10):  # 100 ms of renewed commands
            await arm.send_velocity(np.array([0.2, 0, 0, 0, 0, 0]))
            await clock.sleep(0.01)
        s1 = await arm.read_state()
        assert s1.stamp_ns > s0.stamp_ns
        moved = s1.position_rad[0] - s0.position_rad[0]
        elapsed_s = (s1.stamp_ns - s0.stamp_ns) / 1e9
        assert 0.5 * 0.2 * 0.1 <= moved <= 0.2 * (elapsed_s + 0.02) + 1e-9  # v * time moving
        await clock.sleep(0.05)  # not renewed: stale after 20 ms
        s2 = await arm.read_state()
        assert np.all(s2.velocity_radps == 0)
        assert s2.position_rad[0] - s1.position_rad[0] < 0.2 * 0.035
        with pytest.raises(DriverError, match="6 finite"):
            await arm.send_velocity(np.array([np.nan] * 6))
        await arm.send_velocity(np.array([0.2, 0, 0, 0, 0, 0]))
        await arm.set_gripper(True)
    q_exit = world.arm.q_rad.copy()
    await clock.sleep(0.005)
    assert np.all(world.arm.qdot_radps == 0)  # leaving the block stopped it
    assert abs(world.arm.q_rad[0] - q_exit[0]) < 1e-3
    assert world.gripper.closing
    with pytest.raises(DriverError, match="outside"):
        await arm.read_state()


async def test_camera_frames_have_protocol_dtypes_shapes_stamps_and_drops(running):
    world, scenario, clock = running
    async with SimCamera(world, scenario.wrist, clock) as cam:
        frames = [await cam.next_frame() for _ in range(4)]
    k = scenario.wrist.intrinsics
    for f in frames:
        assert f.color.dtype == np.uint8 and f.color.shape == (k.height, k.width, 3)
        assert f.depth_m.dtype == np.float32 and f.depth_m.shape == (k.height, k.width)
        assert f.frame_id == "wrist_camera" and f.intrinsics == k
        np.testing.assert_array_equal(f.T_world_camera, scenario.wrist.T_world_camera)
        assert np.nanmax(f.depth_m) > 0.2  # something in view
    stamps = [f.stamp_ns for f in frames]
    assert np.all(np.diff(stamps) > 0) and stamps[-1] <= clock.now_ns()
    assert [f.seq for f in frames] == [1, 2, 3, 4]
    assert cam.frames_dropped >= 1  # 50 % drop probability, seeded
    with pytest.raises(DriverError, match="not running"):
        await cam.next_frame()


async def test_camera_latency_delays_delivery_not_the_stamp():
    clock = ScaledClock(2.0)
    scenario = Scenario.from_seed(4, config=SimConfig(head={"latency_s": 0.1}))
    world = make_world(scenario, clock)
    task = asyncio.create_task(world.run())
    try:
        async with SimCamera(world, scenario.head, clock) as cam:
            for _ in range(3):
                f = await cam.next_frame()
                assert clock.now_ns() - f.stamp_ns >= 0.1e9
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task


def hand_scenario(seed: int = 4) -> Scenario:
    return Scenario.from_seed(seed, config=SimConfig(wrist={"mount": "end_effector"}))


async def test_a_hand_camera_moves_with_the_hand_and_is_posed_by_the_pose_history():
    """Rendered from the hand's true pose; the frame's pose is the service's pose history at
    the frame's stamp times T_ee_camera (the path of a RealSense on the wrist)."""
    clock = ScaledClock(2.0)
    scenario = hand_scenario()
    world = make_world(scenario, clock)
    T_ee_cam = world.camera_mounts["wrist"]
    np.testing.assert_allclose(  # the arm starts at the hand camera's observation pose
        scenario.wrist.T_world_camera, world.T_world_ee @ T_ee_cam, atol=1e-12
    )
    stamps: list[int] = []
    given: list[np.ndarray] = []
    offset = np.eye(4)
    offset[2, 3] = 0.01  # a pose history 1 cm off the truth: the frame must carry it

    def history(stamp_ns: int):
        stamps.append(stamp_ns)
        given.append(world.T_world_ee @ offset)
        return given[-1]

    task = asyncio.create_task(world.run())
    try:
        async with SimCamera(world, scenario.wrist, clock, T_ee_cam, history) as cam:
            f0 = await cam.next_frame()
            world.command_velocity(np.array([0.3, 0, 0, 0, 0, 0]), world.time_ns)
            for _ in range(5):
                world.command_velocity(np.array([0.3, 0, 0, 0, 0, 0]), world.time_ns)
                await clock.sleep(0.01)
            f1 = await cam.next_frame()
        assert stamps[-1] == f1.stamp_ns
        np.testing.assert_allclose(f1.T_world_camera, given[-1] @ T_ee_cam, atol=1e-12)
        assert not np.allclose(f0.T_world_camera, f1.T_world_camera)
        # the rendered image follows the true pose: it differs from the first
        assert np.abs(f0.color.astype(int) - f1.color.astype(int)).mean() > 1.0
        async with SimCamera(world, scenario.wrist, clock, T_ee_cam, lambda t: None) as cam:
            with pytest.raises(DriverError, match="no end-effector pose"):
                await cam.next_frame()
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)


@pytest.mark.parametrize("seed", range(8))
def test_the_hand_camera_sees_the_cable_from_its_observation_pose(seed):
    """The first 50 cm of the cable (from the plug's tip) project inside the image, beyond the
    D435's minimum range, for every scenario."""
    scenario = hand_scenario(seed)
    world = make_world(scenario)
    cam = scenario.wrist
    X = world.rod.positions_m
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
    uv, z = cam.project(X[arc <= 0.5])
    k = cam.intrinsics
    assert np.all((uv[:, 0] > 0) & (uv[:, 0] < k.width - 1) & (uv[:, 1] > 0))
    assert np.all((uv[:, 1] < k.height - 1) & (z > cam.min_depth_m + 0.05))
