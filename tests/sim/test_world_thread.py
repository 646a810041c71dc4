"""The world stepped on a thread of its own (``World.run(thread=True)``, as the service runs it):
it steps in (scaled) real time off the event loop's thread, the drivers' view is the state
after a whole step, commands are checked at once and reach the arm in order, and stopping the
coroutine ends the thread with the last queued command applied."""

import asyncio
import threading

import numpy as np
import pytest

from service.clock import ScaledClock
from sim.scenario import Scenario, make_world


async def _until(cond, clock, limit_s: float = 20.0) -> None:
    """Wait (service time) until ``cond()``; fail after ``limit_s``: a bound, not a speed."""
    for _ in range(int(limit_s / 0.01)):
        if cond():
            return
        await clock.sleep(0.01)
    raise AssertionError("condition not reached")


@pytest.fixture
async def threaded():
    clock = ScaledClock(2.0)
    world = make_world(Scenario.from_seed(4), clock)
    stepped_on: set[int] = set()
    step = world._step

    def spy(dt_s: float) -> None:
        stepped_on.add(threading.get_ident())
        step(dt_s)

    world._step = spy
    task = asyncio.create_task(world.run(thread=True))
    yield world, clock, task, stepped_on
    task.cancel()
    await asyncio.gather(task, return_exceptions=True)


async def test_steps_off_the_event_loops_thread_and_publishes_whole_steps(threaded):
    world, clock, _, stepped_on = threaded
    await _until(lambda: world.steps >= 5, clock)
    assert world.threaded
    assert stepped_on and threading.get_ident() not in stepped_on
    s = world.joint_state()
    s.position_rad[0] += 1.0  # a copy: the world's arm is not changed through it
    assert world.truth().q_rad[0] != s.position_rad[0]
    # simulated time follows the clock: a world further behind than 0.2 s drops its backlog
    # (a second's margin for this thread's own scheduling on a loaded machine)
    assert abs(clock.now_ns() - world.joint_state().stamp_ns) < 1e9


async def test_commands_are_checked_at_once_and_applied_in_order(threaded):
    world, clock, _, _ = threaded
    await _until(lambda: world.steps >= 1, clock)
    commands = world.arm.counters.commands
    with pytest.raises(ValueError, match="6 finite"):
        world.command_velocity(np.array([np.nan] * 6), world.time_ns)
    assert not world._ops and world.arm.counters.commands == commands  # nothing queued
    q0 = world.joint_state().position_rad[0]

    def moving() -> bool:
        world.command_velocity(np.array([0.2, 0, 0, 0, 0, 0]), world.time_ns)
        return world.joint_state().velocity_radps[0] == pytest.approx(0.2)

    await _until(moving, clock)
    assert world.joint_state().position_rad[0] > q0
    world.command_velocity(np.array([0.2, 0, 0, 0, 0, 0]), world.time_ns)
    world.stop_arm()  # queued after the command: it wins
    await _until(lambda: world.joint_state().velocity_radps[0] == 0.0, clock)
    world.command_gripper(True)
    await _until(lambda: world.gripper_state().closed, clock)


async def test_cancelling_ends_the_thread_and_applies_the_last_stop(threaded):
    world, clock, task, _ = threaded
    await _until(lambda: world.steps >= 1, clock)
    world.command_velocity(np.array([0.2, 0, 0, 0, 0, 0]), world.time_ns)
    world.stop_arm()
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    assert not world.threaded
    assert not any(t.name == "sim-world" and t.is_alive() for t in threading.enumerate())
    steps = world.steps
    await clock.sleep(0.05)
    assert world.steps == steps  # no longer stepped
    world.step(0.005)  # stepped by hand now: the stop is in force
    assert np.all(world.arm.qdot_radps == 0)


async def test_an_error_in_a_step_ends_the_coroutine_with_it():
    clock = ScaledClock(2.0)
    world = make_world(Scenario.from_seed(4), clock)

    def broken(dt_s: float) -> None:
        raise RuntimeError("rod diverged")

    world._step = broken
    with pytest.raises(RuntimeError, match="rod diverged"):
        await asyncio.wait_for(world.run(thread=True), timeout=20.0)
    assert not world.threaded


async def test_a_camera_snapshot_is_taken_by_the_worlds_thread_between_two_steps(threaded):
    world, clock, _, stepped_on = threaded
    await _until(lambda: world.steps >= 1, clock)
    answered_on: list[int] = []
    fut = world.camera_snapshot()
    fut.add_done_callback(lambda f: answered_on.append(threading.get_ident()))
    t_ns, scene, T_world_ee = await asyncio.wait_for(asyncio.wrap_future(fut), timeout=20.0)
    assert answered_on and answered_on[0] in stepped_on  # the world's thread, after a step
    assert (t_ns - world.truth().time_ns) % 5_000_000 == 0  # a step's time (5 ms steps)
    assert T_world_ee.shape == (4, 4) and scene is not None
