"""The simulated world as its own process on the bus (`cableplug sim serve --config FILE`).

What the service's drivers with ``driver = "bus"`` read (keys under ``cableplug/{robot}/``):

- the arm (:class:`ArmServer`): `sim/arm/state` (``schemas.served.ServedArmState``) published
  by the world's thread after every step; `sim/arm/command` (``ArmCommand``) applied at the next
  step. A command is a joint velocity valid for the arm's stale time from its own stamp (the
  arm's firmware rule, ``sim.arm``), so the arm stops by itself 20 ms after its commander went
  quiet; a command older than the one in force (out of order) or stamped in the future is
  refused and counted. The fingers follow the commands' wanted state when it changes.
- the cameras (:class:`CameraServer`): a frame per request on `camera/{name}/request`, rendered
  from the newest snapshot of the world (taken at the camera's ``[sim.<name>] rate_hz``) and
  published on `camera/{name}/frame` (``schemas.messages.CameraFrame``, the key
  ``drivers.bus_camera`` reads, with ``request = true``): as a camera in the service's own
  process, nothing is rendered that nobody takes, and no frame waits in a queue; a camera on
  the hand is posed by the hand's pose at the frame's instant.
- the truth: the queryable `sim/truth` (``schemas.served.SimTruth``; :func:`truth_of` back to
  ``sim.truth.WorldTruth``), for tests and benches only.
- ``health/sim``: a liveliness token while the world is served (its loss tells the service's
  arm driver that the arm is gone).

:func:`serve` runs it until ``stop`` is set; shutdown stops the arm first (and refuses any
command from then on), then the cameras, the world and the bus.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.bus_camera import frame_key, frame_message, request_key
from drivers.protocol import DriverError, RGBDFrame
from schemas.base import Header
from schemas.messages import CameraFrame, GripperInfo
from schemas.served import ArmCommand, FrameRequest, ServedArmState, SimTruth, SimTruthRequest
from service import realtime
from service.bus import Bus
from service.clock import NS_PER_S, Clock, MonotonicClock
from sim.truth import PlugState, WorldTruth

log = logging.getLogger("cableplug.sim.serve")

STATE_KEY = "sim/arm/state"
COMMAND_KEY = "sim/arm/command"
TRUTH_KEY = "sim/truth"
SERVER_NAME = "sim"
#: A command stamped this far ahead of the world's time is refused (clock skew) [s].
FUTURE_TOLERANCE_S = 0.005


@dataclass
class ServeCounters:
    """What the server saw: states published, commands applied and refused, frames served."""

    states: int = 0
    commands: int = 0
    refused: int = 0
    frames: int = 0


class ArmServer:
    """The world's arm on `sim/arm/state` and `sim/arm/command` (module docstring)."""

    def __init__(self, world, bus: Bus, counters: ServeCounters) -> None:
        self.world, self.bus, self.counters = world, bus, counters
        self._pub = bus.publisher(STATE_KEY, ServedArmState)
        self._commands = bus.subscribe(COMMAND_KEY, ArmCommand, maxsize=64)
        self._last_stamp_ns = -1
        self._gripper_closed: bool | None = None
        self.halted = False
        self._task: asyncio.Task[None] | None = None

    def start(self) -> None:
        self.world.step_listeners.append(self.publish_state)
        self.publish_state()
        self._task = asyncio.create_task(self._apply_commands(), name="sim-arm-commands")

    def publish_state(self) -> None:
        """The arm's measured state now (the world's thread, after a step)."""
        joints, gripper = self.world.joint_state(), self.world.gripper_state()
        msg = ServedArmState(
            header=Header(stamp_ns=max(0, int(joints.stamp_ns))),
            position_rad=joints.position_rad,
            velocity_radps=joints.velocity_radps,
            gripper=GripperInfo(
                closed=gripper.closed, holding=gripper.holding, moving=gripper.moving
            ),
            refused_commands=self.counters.refused + self._commands.errors,
        )
        if self._pub.put(msg):
            self.counters.states += 1

    async def _apply_commands(self) -> None:
        async for cmd in self._commands:
            self.apply(cmd)

    def apply(self, cmd: ArmCommand) -> bool:
        """Apply one command (at the world's next step); False when refused."""
        stamp = cmd.header.stamp_ns
        future_ns = stamp - self.world.clock.now_ns()
        if self.halted or stamp < self._last_stamp_ns or future_ns > FUTURE_TOLERANCE_S * NS_PER_S:
            self.counters.refused += 1
            return False
        try:
            self.world.command_velocity(cmd.qdot_radps, stamp)
        except ValueError as e:  # the arm's own check (decode has checked shape and NaN)
            self.counters.refused += 1
            log.warning("sim serve: command refused: %s", e)
            return False
        self._last_stamp_ns = stamp
        self.counters.commands += 1
        if cmd.gripper_closed is not None and cmd.gripper_closed != self._gripper_closed:
            self._gripper_closed = cmd.gripper_closed
            self.world.command_gripper(cmd.gripper_closed)
        return True

    def halt(self) -> None:
        """Stop the arm and refuse every command from now on (shutdown)."""
        self.halted = True
        self.world.stop_arm()

    async def close(self) -> None:
        self.halt()
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)
        with contextlib.suppress(ValueError):
            self.world.step_listeners.remove(self.publish_state)


class CameraServer:
    """One simulated camera's frames on `camera/{name}/frame`, one per request on
    `camera/{name}/request` (module docstring)."""

    def __init__(self, world, name: str, bus: Bus, clock: Clock, counters: ServeCounters) -> None:
        from sim.drivers import SimCamera

        model = world.cameras[name]
        mount = getattr(world, "camera_mounts", {}).get(name)
        self.name = name
        self.camera = SimCamera(world, model, clock, mount)
        self._pub = bus.publisher(frame_key(name), CameraFrame)
        self._requests = bus.subscribe(request_key(name), FrameRequest, maxsize=4)
        self._clock, self.counters = clock, counters
        self._task: asyncio.Task[None] | None = None

    async def start(self) -> None:
        await self.camera.__aenter__()
        self._task = asyncio.create_task(self._serve(), name=f"sim-serve-{self.name}")

    async def _serve(self) -> None:
        async for _request in self._requests:
            while self._requests.get_nowait() is not None:  # requests of one wait: one frame
                pass
            try:
                frame = await self.camera.next_frame()
            except DriverError as e:
                log.warning("sim serve: camera %s: %s", self.name, e)
                continue
            # encoding a frame is a few ms of numpy: off the loop, which applies the commands
            if await asyncio.to_thread(self._put, frame):
                self.counters.frames += 1

    def _put(self, frame: RGBDFrame) -> bool:
        return self._pub.put(frame_message(self.name, frame))

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)
        await self.camera.__aexit__(None, None, None)


def truth_message(t: WorldTruth) -> SimTruth:
    """``WorldTruth`` on the wire."""
    return SimTruth(
        header=Header(stamp_ns=max(0, int(t.time_ns))),
        centerline_m=np.asarray(t.centerline_m, dtype=np.float64),
        T_world_plug_tip=np.asarray(t.T_world_plug_tip, dtype=np.float64),
        plug_state=str(t.plug_state),
        seated_in=t.seated_in,
        T_world_source=np.asarray(t.T_world_source, dtype=np.float64),
        T_world_target=np.asarray(t.T_world_target, dtype=np.float64),
        gripper_holding=t.gripper_holding,
        grasp_node=t.grasp_node,
        grasp_arc_m=t.grasp_arc_m,
        q_rad=np.asarray(t.q_rad, dtype=np.float64),
        qdot_radps=np.asarray(t.qdot_radps, dtype=np.float64),
        T_world_ee=np.asarray(t.T_world_ee, dtype=np.float64),
        counters=dict(vars(t.counters)),
        socket_pull_n=float(t.socket_pull_n),
        grip_force_n=tuple(float(v) for v in t.grip_force_n),
        tip_mass_kg=float(t.tip_mass_kg),
        arm_wall_contacts=int(t.arm_wall_contacts),
    )


def truth_of(msg: SimTruth) -> WorldTruth:
    """The ``WorldTruth`` of a `sim/truth` reply."""
    from sim.arm import ArmCounters

    return WorldTruth(
        time_ns=msg.header.stamp_ns,
        centerline_m=msg.centerline_m,
        T_world_plug_tip=msg.T_world_plug_tip,
        plug_state=PlugState(msg.plug_state),
        seated_in=msg.seated_in,
        T_world_source=msg.T_world_source,
        T_world_target=msg.T_world_target,
        gripper_holding=msg.gripper_holding,
        grasp_node=msg.grasp_node,
        grasp_arc_m=msg.grasp_arc_m,
        q_rad=msg.q_rad,
        qdot_radps=msg.qdot_radps,
        T_world_ee=msg.T_world_ee,
        counters=ArmCounters(**msg.counters),
        socket_pull_n=msg.socket_pull_n,
        grip_force_n=np.asarray(msg.grip_force_n),
        tip_mass_kg=msg.tip_mass_kg,
        arm_wall_contacts=msg.arm_wall_contacts,
    )


async def query_truth(bus: Bus, timeout_s: float = 5.0) -> WorldTruth:
    """The served world's truth now (a `sim/truth` query; QueryError when no server answers)."""
    reply = await bus.query(
        TRUTH_KEY, SimTruthRequest(header=Header(stamp_ns=bus.clock.now_ns())), SimTruth, timeout_s
    )
    return truth_of(reply)


class SimServer:
    """A world served on a bus: its arm, its cameras, its truth (module docstring).
    ``cameras``: the names served (default: all of the world's)."""

    def __init__(
        self, world, bus: Bus, clock: Clock, cameras: list[str] | None = None, rt=None
    ) -> None:
        self.world, self.bus, self.clock = world, bus, clock
        self.counters = ServeCounters()
        self.rt = rt
        self.arm = ArmServer(world, bus, self.counters)
        names = list(world.cameras) if cameras is None else cameras
        self.cameras = [CameraServer(world, n, bus, clock, self.counters) for n in names]
        self._world_task: asyncio.Task[None] | None = None
        self._token: Any = None  # the liveliness token while serving

    async def start(self) -> None:
        thread = isinstance(self.clock, MonotonicClock)
        on_thread = (
            None if self.rt is None else functools.partial(realtime.world_scheduling, self.rt)
        )
        self._world_task = asyncio.create_task(self.world.run(thread, on_thread), name="sim-world")
        self.arm.start()
        for cam in self.cameras:
            await cam.start()

        async def answer(_req: SimTruthRequest | None) -> SimTruth:
            return truth_message(self.world.truth())

        self.bus.queryable(TRUTH_KEY, SimTruthRequest, answer)
        self._token = self.bus.liveliness(SERVER_NAME)
        log.info("sim serve: world served (arm, cameras %s, truth)", [c.name for c in self.cameras])

    async def stop(self) -> None:
        """The arm first (stopped, no command taken from now on), then the cameras, the token
        and the world."""
        self.arm.halt()
        await asyncio.sleep(2.0 / self.world.rate_hz)  # a step or two: the stop reaches the arm
        log.info("sim serve: arm stopped")
        for cam in self.cameras:
            await cam.close()
        await self.arm.close()
        if self._token is not None:
            with contextlib.suppress(Exception):
                self._token.undeclare()
        if self._world_task is not None:
            self._world_task.cancel()
            await asyncio.gather(self._world_task, return_exceptions=True)
        log.info(
            "sim serve: stopped (%d states, %d commands, %d refused, %d frames)",
            self.counters.states,
            self.counters.commands,
            self.counters.refused,
            self.counters.frames,
        )


async def serve(sim_cfg, bus_cfg, robot: str, stop: asyncio.Event, rt=None) -> None:
    """Build the world of ``[sim]``, serve it on the bus of ``[bus]`` until ``stop`` is set,
    stop (the arm first), close the bus. Real time (the service's clock is the host's
    monotonic clock: the two processes compare stamps)."""
    from sim.scenario import Scenario, make_world

    clock = MonotonicClock()
    applied = realtime.prepare(rt) if rt is not None else None
    bus = Bus.open(bus_cfg, robot=robot, clock=clock)
    server = None
    try:
        world = make_world(Scenario.from_config(sim_cfg), clock)
        server = SimServer(world, bus, clock, rt=rt)
        await server.start()
        if rt is not None:
            applied = realtime.apply(rt, asyncio.get_running_loop(), applied)
        await stop.wait()
    finally:
        if server is not None:
            await server.stop()
        bus.close()
        if applied is not None:
            realtime.restore(applied)
        log.info("sim serve: bus closed")
