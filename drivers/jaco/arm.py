"""``JacoArm``: the Kinova JACO v2 through Kinova's USB SDK, as a :class:`drivers.protocol.Arm`.

Start-up follows kinova-ros: InitAPI, RefresDevicesList, GetDevices, SetActiveDevice (the arm
with the configured serial, else the first), StartControlAPI, a zero-velocity point, InitFingers;
then the 100 Hz velocity sender starts (drivers/jaco/sender.py). Leaving ``async with`` (normally,
by an exception or by cancellation) and every failed start-up run the stop sequence, but only
the steps that undo what the start-up reached: zero velocity, EraseAllTrajectories and
StopControlAPI once StartControlAPI succeeded, then CloseAPI once InitAPI was called; each step
is tried even if one fails. After a failed InitAPI, CloseAPI is the only call: the library's
other functions dereference the comm layer InitAPI did not load (a segfault), while its CloseAPI
touches the comm layer only when InitAPI had loaded it.

Every SDK call holds one lock and runs in a worker thread, never on the event loop.
``send_velocity`` makes no SDK call: it validates, clips to the joint velocity limits (uniform
scaling, counted in ``clipped``) and hands the command to the sender.

Units: the API speaks degrees and deg/s; this class radians and rad/s in the arm model's
convention (drivers/jaco/convert.py).
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Callable

import numpy as np

from drivers.config import JacoConfig
from drivers.jaco.convert import actuators, clip_velocity, positions_rad, velocity_limits_radps
from drivers.jaco.fingers import FingerTracker
from drivers.jaco.sdk import KinovaDevice, KinovaSDK, resolve_library_path
from drivers.jaco.sender import VelocitySender, velocity_point
from drivers.jaco.usb import usb_verdict
from drivers.protocol import DriverError, GripperState, JointState
from service.clock import Clock

log = logging.getLogger(__name__)

STOP_SEQUENCE = ("zero velocity", "EraseAllTrajectories", "StopControlAPI", "CloseAPI")
#: The start-up stage each step of the stop sequence needs to have been reached.
NEEDS = {
    "zero velocity": "control",
    "EraseAllTrajectories": "control",
    "StopControlAPI": "control",
    "CloseAPI": "api",
}


class JacoArm:
    """The JACO v2 arm. ``cfg`` is the `[arm.jaco]` section; ``clock`` must run at speed 1."""

    def __init__(
        self, cfg: JacoConfig, clock: Clock, sdk_factory: Callable[[str], KinovaSDK] = KinovaSDK
    ) -> None:
        if clock.speed != 1.0:
            raise DriverError(
                f"JACO: hardware runs in real time; clock speed 1 expected, got {clock.speed}"
            )
        self.cfg, self.clock = cfg, clock
        self._sdk_factory = sdk_factory
        self._sdk: KinovaSDK | None = None
        self._sdk_lock = threading.Lock()
        self._sender: VelocitySender | None = None
        self._fault: DriverError | None = None
        self.limits_radps = velocity_limits_radps(cfg.joint_speed_scale)
        self.fingers = FingerTracker(
            cfg.finger_closed_units, cfg.holding_margin_units, cfg.finger_speed_ups
        )
        self.clipped = 0
        self.device: KinovaDevice | None = None
        #: Start-up stages reached: "api" (InitAPI called), "control" (StartControlAPI done).
        self.reached: set[str] = set()

    # -- connection -------------------------------------------------------------------------

    async def __aenter__(self) -> JacoArm:
        await asyncio.to_thread(self._connect)
        return self

    async def __aexit__(self, exc_type: object, exc: object, tb: object) -> None:
        errors = await asyncio.to_thread(self._disconnect)
        if errors and exc is None:
            raise errors[0]
        for e in errors:
            log.error("JACO stop sequence while handling %r: %s", exc, e)

    def _connect(self) -> None:
        self.reached = set()
        self._sdk = self._sdk_factory(str(resolve_library_path(self.cfg.sdk_lib)))
        try:
            self._start_up(self._sdk)
        except BaseException:
            for e in self._disconnect():
                log.error("JACO stop sequence after a failed start-up: %s", e)
            raise

    def _start_up(self, sdk: KinovaSDK) -> None:
        with self._sdk_lock:
            self.reached.add("api")
            sdk.call("InitAPI")
            code = sdk.lib.RefresDevicesList()
            if code != 1:  # kinova-ros ignores this result; so do we, but say it
                log.warning(
                    "JACO: RefresDevicesList returned %d; continuing as kinova-ros does", code
                )
            self.device = self._choose(sdk.get_devices())
            sdk.call("SetActiveDevice", self.device)
            sdk.call("StartControlAPI")
            self.reached.add("control")
            sdk.send_advance_trajectory(velocity_point(np.zeros(6)))
            if self.cfg.init_fingers:
                sdk.call("InitFingers")
        self._sender = VelocitySender(
            sdk, self._sdk_lock, self.clock, self._on_fault, rt_priority=self.cfg.rt_priority
        )
        self._sender.start()
        log.info("JACO %s connected", self.device.SerialNumber.decode(errors="replace"))

    def _choose(self, devices: list[KinovaDevice]) -> KinovaDevice:
        serials = [d.SerialNumber.decode(errors="replace") for d in devices]
        if not devices:
            raise DriverError(f"JACO: GetDevices found no arm: {usb_verdict()}")
        if self.cfg.serial is None:
            return devices[0]
        for device, serial in zip(devices, serials, strict=True):
            if serial == self.cfg.serial:
                return device
        raise DriverError(f"JACO: no arm with serial {self.cfg.serial!r}; found {serials}")

    def _disconnect(self) -> list[DriverError]:
        """The stop sequence; returns the errors of the steps that failed."""
        if self._sender is not None:
            self._sender.stop()
        sdk, errors = self._sdk, list[DriverError]()
        if sdk is None:
            return errors
        steps = {
            "zero velocity": lambda: sdk.send_advance_trajectory(velocity_point(np.zeros(6))),
            "EraseAllTrajectories": lambda: sdk.call("EraseAllTrajectories"),
            "StopControlAPI": lambda: sdk.call("StopControlAPI"),
            "CloseAPI": lambda: sdk.call("CloseAPI"),
        }
        for name in STOP_SEQUENCE:
            if NEEDS[name] not in self.reached:
                continue
            try:
                with self._sdk_lock:
                    steps[name]()
            except DriverError as e:
                errors.append(e)
        self._sdk, self.reached = None, set()
        return errors

    def _on_fault(self, error: DriverError) -> None:
        self._fault = error

    def _live(self) -> tuple[KinovaSDK, VelocitySender]:
        if self._fault is not None:
            raise self._fault
        if self._sdk is None or self._sender is None:
            raise DriverError("JACO: not connected; use `async with JacoArm(...)`")
        return self._sdk, self._sender

    # -- the Arm protocol -------------------------------------------------------------------

    async def read_state(self) -> JointState:
        sdk, _ = self._live()
        return await asyncio.to_thread(self._read_state, sdk)

    def _read_state(self, sdk: KinovaSDK) -> JointState:
        with self._sdk_lock:
            t0 = self.clock.now_ns()
            pos = sdk.angular("GetAngularPosition")
            vel = sdk.angular("GetAngularVelocity")
            t1 = self.clock.now_ns()
        angles_deg, speeds_degps = actuators(pos.Actuators), actuators(vel.Actuators)
        if not (np.all(np.isfinite(angles_deg)) and np.all(np.isfinite(speeds_degps))):
            raise DriverError(
                f"JACO: expected finite joint readings, got angles {angles_deg} deg, "
                f"speeds {speeds_degps} deg/s"
            )
        stamp = (t0 + t1) // 2
        self.fingers.update(
            np.array([pos.Fingers.Finger1, pos.Fingers.Finger2, pos.Fingers.Finger3]), stamp
        )
        return JointState(
            stamp_ns=stamp,
            position_rad=positions_rad(angles_deg),
            velocity_radps=np.radians(speeds_degps) * self.cfg.velocity_feedback_scale,
        )

    async def send_velocity(self, qdot_radps: np.ndarray) -> None:
        _, sender = self._live()
        q = np.asarray(qdot_radps, dtype=float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            sender.zero()
            raise DriverError(
                f"JACO: expected 6 finite joint velocities [rad/s], got {qdot_radps!r}; "
                "commanding zero"
            )
        q, clipped = clip_velocity(q, self.limits_radps)
        self.clipped += clipped
        sender.command(np.degrees(q))

    async def stop(self) -> None:
        sdk, sender = self._live()
        sender.zero()
        await asyncio.to_thread(self._erase, sdk)

    def _erase(self, sdk: KinovaSDK) -> None:
        with self._sdk_lock:
            sdk.call("EraseAllTrajectories")

    async def set_gripper(self, closed: bool) -> None:
        _, sender = self._live()
        self.fingers.command(closed, self.clock.now_ns())
        speed = self.cfg.finger_speed_ups
        sender.set_fingers(speed if closed else -speed)

    async def gripper_state(self) -> GripperState:
        await self.read_state()  # updates the finger readings
        return self.fingers.state(self.clock.now_ns())

    @property
    def sender(self) -> VelocitySender | None:
        """The velocity sender (its ``stats`` for diagnostics); None when not connected."""
        return self._sender
