"""The simulated JACO v2: joint-velocity integration with the firmware's rules, limits and stalls.

Each simulation step of ``dt`` (the world's, >= 200 Hz of simulated time):

1. Stale rule: a command older than ``stale_s`` (two 10 ms control periods, 20 ms of service
   time) counts as zero, as the JACO's trajectory FIFO runs dry.
2. Velocity limits: each joint saturates at ±``velocity_limits_radps`` (36 °/s joints 1-3,
   48 °/s joints 4-6), as each actuator does. Every command asking for more is counted once
   (``velocity_limit_hits``).
3. Contact stall: for each stall direction n (unit, world) the world hands in, the end
   effector's linear velocity v = J_v q̇ must not have a component along n: when n·v > 0,
   q̇ ← q̇ - a (a·q̇)/(a·a) with a = nᵀ J_v (the least joint-space change that zeroes n·v). The arm
   then simply does not advance into the obstacle, and its measured velocities fall short of
   the command, which is how a JACO stalls against a wall.
4. Position limits: q + q̇ dt is clipped to [lower, upper]; the joint stops there. Every command
   that would itself have passed a limit (its q̇ before the stall of 3.) is counted once
   (``position_limit_hits``: the controller's fault). A joint that only the stall's projection
   drives into its stop is the contact's doing, not the command's: counted per step apart
   (``stall_limit_steps``).
5. q ← q + q̇ dt (explicit Euler: the arm is kinematic, the command IS the velocity);
   the measured velocity is the q̇ actually applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from service.kinematics.jaco import HOME_RAD, ArmModel

#: Commands older than this are zero [s]: two 10 ms control periods.
STALE_S = 0.020


@dataclass
class ArmCounters:
    """Limit violations and commands, for tests and benchmarks (truth only)."""

    commands: int = 0
    velocity_limit_hits: int = 0
    position_limit_hits: int = 0
    stale_steps: int = 0
    stall_steps: int = 0
    stall_limit_steps: int = 0


@dataclass
class KinematicArm:
    """Joint state and the command in force. ``q_rad`` starts at ``HOME_RAD`` unless given."""

    model: ArmModel = field(default_factory=ArmModel)
    q_rad: np.ndarray = field(default_factory=lambda: HOME_RAD.copy())
    stale_s: float = STALE_S
    qdot_radps: np.ndarray = field(default_factory=lambda: np.zeros(6))
    counters: ArmCounters = field(default_factory=ArmCounters)
    _cmd: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _cmd_stamp_ns: int | None = None
    _cmd_hit_position: bool = False

    def __post_init__(self) -> None:
        q = np.asarray(self.q_rad, dtype=float).reshape(-1)
        if q.shape != (6,) or not self.model.within_limits(q):
            raise ValueError(f"expected 6 joint angles within the JACO's limits, got {q!r}")
        self.q_rad = q.copy()

    @staticmethod
    def checked_command(qdot_radps: np.ndarray) -> np.ndarray:
        """``qdot_radps`` as 6 finite joint velocities [rad/s] (a copy); ValueError otherwise."""
        qd = np.array(qdot_radps, dtype=float).reshape(-1)
        if qd.shape != (6,) or not np.all(np.isfinite(qd)):
            raise ValueError(f"expected 6 finite joint velocities [rad/s], got {qdot_radps!r}")
        return qd

    def command(self, qdot_radps: np.ndarray, stamp_ns: int) -> None:
        """A new joint-velocity command [rad/s], valid for ``stale_s`` from ``stamp_ns``."""
        qd = self.checked_command(qdot_radps)
        self.counters.commands += 1
        if np.any(np.abs(qd) > self.model.velocity_limits_radps * (1 + 1e-9)):
            self.counters.velocity_limit_hits += 1
        self._cmd = qd.copy()
        self._cmd_stamp_ns = int(stamp_ns)
        self._cmd_hit_position = False

    def stop(self) -> None:
        """Zero velocity now (drops the command in force)."""
        self._cmd = np.zeros(6)
        self._cmd_stamp_ns = None

    def step(self, dt_s: float, now_ns: int, stall_dirs: Sequence[np.ndarray] = ()) -> np.ndarray:
        """Advance by ``dt_s`` at service time ``now_ns``; returns the applied q̇ (see the module
        docstring)."""
        fresh = self._cmd_stamp_ns is not None and now_ns - self._cmd_stamp_ns <= self.stale_s * 1e9
        if not fresh and self._cmd_stamp_ns is not None:
            self.counters.stale_steps += 1
        vmax = self.model.velocity_limits_radps
        lower, upper = self.model.lower_rad, self.model.upper_rad
        qd = np.clip(self._cmd, -vmax, vmax) if fresh else np.zeros(6)
        q_cmd = self.q_rad + qd * dt_s
        if fresh and not self._cmd_hit_position and np.any((q_cmd < lower) | (q_cmd > upper)):
            self.counters.position_limit_hits += 1  # the command itself would pass a limit
            self._cmd_hit_position = True
        if stall_dirs and np.any(qd):
            qd = self._stall(qd, stall_dirs)
        q_next = self.q_rad + qd * dt_s
        clipped = np.clip(q_next, lower, upper)
        if np.any(clipped != q_next):
            if not np.array_equal(q_next, q_cmd):
                self.counters.stall_limit_steps += 1  # the contact pushed a joint to its stop
            qd = (clipped - self.q_rad) / dt_s
        self.q_rad = clipped
        self.qdot_radps = qd
        return qd

    def _stall(self, qd: np.ndarray, stall_dirs: Sequence[np.ndarray]) -> np.ndarray:
        Jv = self.model.jacobian_world(self.q_rad)[:3]
        stalled = False
        for _ in range(2):
            for n in stall_dirs:
                a = n @ Jv
                if a @ qd > 1e-12 and a @ a > 1e-12:
                    qd = qd - a * (a @ qd) / (a @ a)
                    stalled = True
        self.counters.stall_steps += int(stalled)
        return qd
