"""An arm served by another process on the bus: ``[arm] driver = "bus"`` (`[arm.bus]`).

The serving process (``cableplug sim serve``: ``sim.serve``) publishes the arm's measured state
on `sim/arm/state` (:class:`schemas.served.ServedArmState`, after every step of its world) and
holds a liveliness token ``health/sim``; this driver sends the commands on `sim/arm/command`
(:class:`schemas.served.ArmCommand`). Safety on both sides:

- the server treats a command as zero once it is older than the arm's stale time (two control
  periods, by the command's stamp: the two processes share the host's monotonic clock), so an
  arm whose commander went quiet or died stops by itself;
- here, reading the state or commanding raises DriverError when the server's token is gone or
  its newest state is older than ``state_timeout_s`` (the control loop then commands zero and
  fails the running goal with the reason);
- a command that is not 6 finite joint velocities within the JACO's limits is a DriverError and
  is never sent.

The fingers' wanted state goes with every command (idempotent: a lost sample is repaired by
the next one, 10 ms later; a restarted server gets it at once). Leaving the context sends zero.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from drivers.config import BusArmConfig
from drivers.protocol import DriverError, GripperState, JointState
from schemas.base import Header
from schemas.served import ArmCommand, ServedArmState
from service.kinematics.jaco import VELOCITY_LIMITS_RADPS

#: Zero commands sent on the way out (a sample can be lost right after a declaration).
STOP_REPEATS = 3


class BusArm:
    """``drivers.protocol.Arm`` over `sim/arm/state` and `sim/arm/command` (module docstring)."""

    def __init__(self, cfg: BusArmConfig, bus, clock) -> None:
        if bus is None:
            raise DriverError("arm: driver 'bus' needs the bus; none was given")
        self.cfg = cfg
        self._bus, self._clock = bus, clock
        # the bus's Latest[ServedArmState], Publisher[ArmCommand] and health watch while open
        self._state: Any = None
        self._pub: Any = None
        self._health: Any = None
        self._gripper_closed: bool | None = None
        self._last_qdot = np.zeros(6)
        self._last_stamp_ns = 0
        self.commands_sent = 0

    # -- context ---------------------------------------------------------------------------------

    async def __aenter__(self) -> BusArm:
        cfg, bus = self.cfg, self._bus
        self._health = bus.health(cfg.server)
        self._state = bus.latest(cfg.state_key, ServedArmState)
        self._pub = bus.publisher(cfg.command_key, ArmCommand)
        if not await self._health.wait_alive(cfg.server, cfg.connect_timeout_s):
            await self._close()
            raise DriverError(
                f"bus arm: no server: health/{cfg.server} not alive within "
                f"{cfg.connect_timeout_s:g} s (is `cableplug sim serve` running on this bus?)"
            )
        if self._state.get() is None and await self._state.wait_new(cfg.connect_timeout_s) is None:
            await self._close()
            raise DriverError(
                f"bus arm: no state on {cfg.state_key} within {cfg.connect_timeout_s:g} s"
            )
        return self

    async def __aexit__(self, *exc: object) -> None:
        try:
            for _ in range(STOP_REPEATS):
                self._send(np.zeros(6))
        finally:
            await self._close()

    async def _close(self) -> None:
        for entity in (self._pub, self._state, self._health):
            if entity is not None:
                entity.close()
        self._pub = self._state = self._health = None

    # -- the protocol --------------------------------------------------------------------------

    async def read_state(self) -> JointState:
        msg = self._fresh("read_state")
        return JointState(
            stamp_ns=msg.header.stamp_ns,
            position_rad=msg.position_rad,
            velocity_radps=msg.velocity_radps,
        )

    async def gripper_state(self) -> GripperState:
        msg = self._fresh("gripper_state")
        g = msg.gripper
        return GripperState(
            stamp_ns=msg.header.stamp_ns, closed=g.closed, holding=g.holding, moving=g.moving
        )

    async def send_velocity(self, qdot_radps: np.ndarray) -> None:
        qd = checked_velocity(qdot_radps)
        if np.any(qd):
            self._fresh("send_velocity")  # no motion on a server that is gone or silent
        self._send(qd)

    async def stop(self) -> None:
        self._send(np.zeros(6))

    def stop_now(self) -> None:
        """Any thread: a zero command on the bus now (Zenoh's publisher is thread-safe; the
        server refuses a command stamped before the newest it applied, so a command of the loop
        composed before this one and sent after it is not applied)."""
        pub = self._pub
        if pub is None:
            return
        msg = ArmCommand(
            header=Header(stamp_ns=max(0, int(self._clock.now_ns()))),
            qdot_radps=np.zeros(6),
            gripper_closed=self._gripper_closed,
        )
        pub.put(msg)

    async def set_gripper(self, closed: bool) -> None:
        self._fresh("set_gripper")
        self._gripper_closed = bool(closed)
        # the command in force again (its own stamp: its validity is not extended), with the
        # fingers' new wanted state
        self._send(self._last_qdot, self._last_stamp_ns)

    # -- internals -----------------------------------------------------------------------------

    def _fresh(self, call: str) -> ServedArmState:
        """The newest state, or DriverError when the server is gone or the state is old."""
        if self._state is None or self._health is None:
            raise DriverError(f"bus arm: {call} outside `async with arm:` (not connected)")
        server = self.cfg.server
        if server not in self._health.alive:
            raise DriverError(f"bus arm: the arm's server is gone (health/{server} lost)")
        msg = self._state.get()
        if msg is None:
            raise DriverError(f"bus arm: no state on {self.cfg.state_key}")
        age_s = (self._clock.now_ns() - msg.header.stamp_ns) * 1e-9
        if age_s > self.cfg.state_timeout_s:
            raise DriverError(
                f"bus arm: the arm state is {age_s:.3f} s old (> {self.cfg.state_timeout_s:g} s "
                f"on {self.cfg.state_key})"
            )
        return msg

    def _send(self, qd: np.ndarray, stamp_ns: int | None = None) -> None:
        if self._pub is None:
            raise DriverError("bus arm: not connected (use `async with arm:`)")
        stamp = self._clock.now_ns() if stamp_ns is None else stamp_ns
        msg = ArmCommand(
            header=Header(stamp_ns=max(0, int(stamp))),
            qdot_radps=qd,
            gripper_closed=self._gripper_closed,
        )
        if not self._pub.put(msg):
            raise DriverError(f"bus arm: the command could not be sent on {self.cfg.command_key}")
        self._last_qdot, self._last_stamp_ns = qd, msg.header.stamp_ns
        self.commands_sent += 1


def checked_velocity(qdot_radps: np.ndarray) -> np.ndarray:
    """6 finite joint velocities within the JACO's limits [rad/s] (a float64 copy); DriverError
    naming what is wrong otherwise."""
    try:
        qd = np.array(qdot_radps, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as e:
        raise DriverError(f"bus arm: expected 6 joint velocities [rad/s]: {e}") from None
    if qd.shape != (6,) or not np.all(np.isfinite(qd)):
        raise DriverError(
            f"bus arm: expected 6 finite joint velocities [rad/s], got {np.asarray(qdot_radps)!r}"
        )
    over = np.abs(qd) > VELOCITY_LIMITS_RADPS * (1 + 1e-9)
    if np.any(over):
        j = int(np.argmax(over))
        raise DriverError(
            f"bus arm: joint {j + 1} velocity {qd[j]:.4f} rad/s beyond its limit "
            f"{VELOCITY_LIMITS_RADPS[j]:.4f} rad/s: not sent"
        )
    return qd
