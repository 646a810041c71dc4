"""The simulator's drivers: ``drivers.protocol`` implemented on a ``sim.world.World``.

    world = make_world(Scenario.from_config(cfg.sim), clock)
    arm, wrist, head = sim_drivers(world, scenario, clock)
    async with arm, wrist, head: ...

They are first-class implementations of the protocols (as httpx's MockTransport is of a
transport) and views onto the world, never onto its truth: the arm reads joint state and the
gripper's own knowledge; cameras deliver rendered frames. ``World.truth()`` is not reachable
through them.

- :class:`SimArm`: commands carry the world's time, so the JACO's stale rule (a command older
  than two 10 ms control periods is zero) is applied on the simulated clock. Bad commands
  (wrong shape, NaN, inf) raise DriverError and never reach the arm. Leaving the context stops
  the arm.
- :class:`SimCamera`: a recorder task snapshots the world's geometry at the camera's rate
  (cheap; by the world's own thread after a step, when the world steps on one);
  ``next_frame`` takes the newest snapshot not yet delivered whose added latency
  (``CameraFaults.latency_s``) has passed, renders it in a worker thread
  (``sim.render_sensor.CameraSensor``: noise and faults) and stamps it with the snapshot's world
  time. Dropped frames (a fault knob) are counted in ``frames_dropped`` and skipped. Only
  snapshots are rendered on demand, so an unread camera costs nothing. A camera on the hand
  (``T_parent_camera``: its pose in ``end_effector``) is rendered from the hand's true pose at
  the snapshot; its frame carries the pose the service knows at the frame's stamp,
  ``T_world_parent(stamp_ns) @ T_parent_camera`` (the control loop's pose history, the path of a
  RealSense whose extrinsics' parent is ``end_effector``), or the true one without
  ``T_world_parent``.
"""

from __future__ import annotations

import asyncio
import collections
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from drivers.protocol import DriverError, GripperState, JointState, RGBDFrame
from service.clock import Clock, Rate
from sim.camera import CameraModel
from sim.render_scene import SceneGeometry
from sim.render_sensor import CameraSensor, CaptureStatus


class SimArm:
    """The simulated JACO (``drivers.protocol.Arm``)."""

    def __init__(self, world) -> None:
        self._world = world
        self._open = False

    async def __aenter__(self) -> SimArm:
        self._open = True
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._world.stop_arm()
        self._open = False

    def _check(self, call: str) -> None:
        if not self._open:
            raise DriverError(f"sim arm: {call} outside `async with arm:` (not connected)")

    async def read_state(self) -> JointState:
        self._check("read_state")
        return self._world.joint_state()

    async def send_velocity(self, qdot_radps: np.ndarray) -> None:
        self._check("send_velocity")
        qd = np.asarray(qdot_radps, dtype=float)
        if qd.shape != (6,) or not np.all(np.isfinite(qd)):
            raise DriverError(
                f"sim arm: expected 6 finite joint velocities [rad/s], got "
                f"{np.asarray(qdot_radps)!r}"
            )
        self._world.command_velocity(qd, self._world.time_ns)

    async def stop(self) -> None:
        self._world.stop_arm()

    async def set_gripper(self, closed: bool) -> None:
        self._check("set_gripper")
        self._world.command_gripper(bool(closed))

    async def gripper_state(self) -> GripperState:
        self._check("gripper_state")
        return self._world.gripper_state()


class SimCamera:
    """A simulated RGB-D camera (``drivers.protocol.RGBDCamera``), see the module docstring."""

    def __init__(
        self,
        world,
        camera: CameraModel,
        clock: Clock,
        T_parent_camera: np.ndarray | None = None,
        T_world_parent: Callable[[int], np.ndarray | None] | None = None,
    ) -> None:
        self.name = camera.name
        self.camera = camera
        self.sensor = CameraSensor(camera)
        self._T_parent_camera = None if T_parent_camera is None else np.array(T_parent_camera)
        self._T_world_parent = T_world_parent
        self._world, self._clock = world, clock
        keep = 2 + int(np.ceil(camera.faults.latency_s * camera.rate_hz))
        self._snaps: collections.deque[tuple[int, int, SceneGeometry, np.ndarray | None]] = (
            collections.deque(maxlen=keep)
        )
        self._new = asyncio.Event()
        self._task: asyncio.Task | None = None
        self._last_k = 0
        self._k = 0
        self._seq = 0

    @property
    def frames_dropped(self) -> int:
        return self.sensor.frames_dropped

    async def __aenter__(self) -> SimCamera:
        self._task = asyncio.create_task(self._record(), name=f"sim-camera-{self.name}")
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except (asyncio.CancelledError, Exception):
                pass
            self._task = None

    async def _record(self) -> None:
        rate = Rate(self._clock, self.camera.rate_hz)
        while True:
            await rate.tick()
            self._k += 1
            if hasattr(self._world, "camera_snapshot"):
                # taken by the world's thread after its next step (or now, stepped by hand)
                t_ns, scene, T_ee = await asyncio.wrap_future(self._world.camera_snapshot())
            else:
                t_ns, scene = self._world.time_ns, self._world.scene_geometry()
                T_ee = self._world.T_world_ee.copy()
            if self._T_parent_camera is None:
                T_ee = None
            self._snaps.append((self._k, t_ns, scene, T_ee))
            self._new.set()

    async def next_frame(self) -> RGBDFrame:
        while True:
            stamp_ns, scene, T_world_ee = await self._next_snapshot()
            if T_world_ee is not None:
                self.sensor.camera = self._posed(T_world_ee @ self._T_parent_camera)
            capture = await asyncio.to_thread(self.sensor.capture, scene)
            if capture.status is CaptureStatus.DROPPED:
                continue
            self._seq += 1
            frame = frame_of(capture, self.sensor.camera, stamp_ns, self._seq)
            if self._T_parent_camera is not None and self._T_world_parent is not None:
                frame = replace(frame, T_world_camera=self._T_world_camera(stamp_ns))
            return frame

    def _posed(self, T_world_camera: np.ndarray) -> CameraModel:
        """The camera model at a pose; the same object while the pose holds (the renderer caches
        the static layer per camera)."""
        current = self.sensor.camera
        if np.array_equal(current.T_world_camera, T_world_camera):
            return current
        return replace(current, T_world_camera=T_world_camera)

    def _T_world_camera(self, stamp_ns: int) -> np.ndarray:
        """The camera's pose at ``stamp_ns`` as the service knows it: the end effector's pose
        from its own history (the path of a RealSense on the wrist) times T_ee_camera."""
        source = self._T_world_parent
        T_world_parent = None if source is None else source(stamp_ns)
        if T_world_parent is None:
            raise DriverError(f"sim camera {self.name}: no end-effector pose at {stamp_ns} ns")
        return np.asarray(T_world_parent, dtype=float) @ self._T_parent_camera

    async def _next_snapshot(self) -> tuple[int, SceneGeometry, np.ndarray | None]:
        """(stamp_ns, scene, T_world_ee or None) of the newest undelivered snapshot whose
        latency has passed."""
        latency_ns = self.sensor.faults.latency_ns
        while True:
            if self._task is None or self._task.done():
                raise DriverError(f"sim camera {self.name}: not running (use `async with`)")
            now = self._clock.now_ns()
            pending = [s for s in self._snaps if s[0] > self._last_k]
            ready = [s for s in pending if s[1] + latency_ns <= now]
            if ready:
                self._last_k = ready[-1][0]
                return ready[-1][1], ready[-1][2], ready[-1][3]
            if pending:
                await self._clock.sleep_until(pending[0][1] + latency_ns)
            else:
                self._new.clear()
                try:
                    await asyncio.wait_for(self._new.wait(), timeout=1.0)
                except TimeoutError:
                    pass


def sim_drivers(world, scenario, clock: Clock) -> tuple[SimArm, SimCamera, SimCamera]:
    """The arm and the two cameras (wrist, head) of a scenario's world (a camera on the hand
    takes its pose from the world's end effector)."""
    return (
        SimArm(world),
        SimCamera(world, scenario.wrist, clock, world.camera_mounts.get("wrist")),
        SimCamera(world, scenario.head, clock, world.camera_mounts.get("head")),
    )


def frame_of(capture, camera: CameraModel, stamp_ns: int, seq: int) -> RGBDFrame:
    """The driver protocol's frame of a delivered ``capture`` by ``camera``."""
    return RGBDFrame(
        color=capture.color,
        depth_m=capture.depth_m,
        intrinsics=camera.intrinsics,
        T_world_camera=camera.T_world_camera.copy(),
        stamp_ns=stamp_ns,
        seq=seq,
        frame_id=camera.frame_id,
        depth_unit_m=camera.noise.quantum_m,
    )


def camera_now(world, name: str) -> CameraModel:
    """The world's camera ``name`` at its pose now (on the hand: the end effector's now)."""
    camera = world.cameras[name]
    T_ee_camera = getattr(world, "camera_mounts", {}).get(name)
    if T_ee_camera is None:
        return camera
    return replace(camera, T_world_camera=world.T_world_ee @ T_ee_camera)


def still_frame(camera: CameraModel, world, stamp_ns: int = 0, seq: int = 1) -> RGBDFrame:
    """One frame of ``world`` as it is now, seen by ``camera`` with its noise and faults (tests
    and benchmarks: what the sim camera driver would deliver, without its clock and thread;
    a camera of the world mounted on the hand is seen from the hand's pose now).
    DriverError when the camera's faults drop it."""
    if getattr(world, "cameras", {}).get(camera.name) is camera:
        camera = camera_now(world, camera.name)
    capture = CameraSensor(camera).capture(world.scene_geometry())
    if capture.status is CaptureStatus.DROPPED:
        raise DriverError(f"sim camera {camera.name}: frame dropped (fault knobs)")
    return frame_of(capture, camera, stamp_ns, seq)
