"""A kinematic stand-in for the simulator: a manual clock, an Arm driver over ``sim.arm``'s
KinematicArm (the simulator's own joint integration, limit and stale rules and counters), and a
rigid "cable" (a fixed T_ee_ct) that publishes CableModel messages at 30 Hz with a latency.

The loop is stepped synchronously: ``node.step_once()``, then the arm integrates one period, then
the clock advances. Ground truth (the tip's true pose) comes from the arm's joints, never from
the controller.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drivers.protocol import GripperState, JointState
from schemas.base import Header, Pose
from schemas.geometry import frame_from_x_axis
from schemas.messages import CableModel
from service.clock import ManualClock
from service.control.alignment import pre_insert_pose
from service.control.euler import matrix_from_rpy
from service.kinematics.jaco import ArmModel
from sim.arm import KinematicArm

PERIOD_NS = 10_000_000
START_NS = 1_000_000_000  # the manual clock's start: one second in


@dataclass
class KinematicDriver:
    """The Arm protocol over a KinematicArm; records every command (for limit checks)."""

    arm: KinematicArm
    clock: ManualClock
    commands: list[np.ndarray] = field(default_factory=list)
    closed: bool = False
    gripper_moving_until_ns: int = 0
    holding: bool = True
    state_delay_ns: int = 0
    fail_reads: bool = False

    async def __aenter__(self) -> KinematicDriver:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    async def read_state(self) -> JointState:
        if self.fail_reads:
            raise RuntimeError("simulated driver fault")
        return JointState(
            self.clock.now_ns() - self.state_delay_ns,
            self.arm.q_rad.copy(),
            self.arm.qdot_radps.copy(),
        )

    async def send_velocity(self, qdot_radps: np.ndarray) -> None:
        self.commands.append(np.array(qdot_radps, dtype=float))
        self.arm.command(qdot_radps, self.clock.now_ns())

    async def stop(self) -> None:
        self.arm.stop()

    async def set_gripper(self, closed: bool) -> None:
        self.closed = closed
        self.gripper_moving_until_ns = self.clock.now_ns() + 300_000_000

    async def gripper_state(self) -> GripperState:
        moving = self.clock.now_ns() < self.gripper_moving_until_ns
        return GripperState(self.clock.now_ns(), self.closed, self.closed and self.holding, moving)

    def integrate(self, dt_ns: int = PERIOD_NS, substeps: int = 2) -> None:
        """Advance the arm and the clock by one period (the sim arm's own integration)."""
        h = dt_ns // substeps
        for _ in range(substeps):
            self.clock.advance(h)
            self.arm.step(h * 1e-9, self.clock.now_ns())


@dataclass
class RigidCable:
    """The tip rigidly held: T_world_tip = T_world_ee(q) · T_ee_ct. Publishes a model every
    ``every`` periods, describing the tip ``latency_periods`` periods ago."""

    model: ArmModel
    T_ee_ct: np.ndarray
    every: int = 3
    latency_periods: int = 2
    valid: bool = True
    _past: list[tuple[int, np.ndarray]] = field(default_factory=list)
    latest: CableModel | None = None
    count: int = 0

    def true_tip(self, q: np.ndarray) -> np.ndarray:
        return self.model.forward_kinematics(q) @ self.T_ee_ct

    def observe(self, stamp_ns: int, q: np.ndarray) -> None:
        """Call once per period with the arm's true joints."""
        self._past.append((stamp_ns, q.copy()))
        del self._past[: -(self.latency_periods + 1)]
        self.count += 1
        if self.count % self.every == 0 and len(self._past) > self.latency_periods:
            t, q_then = self._past[0]
            self.latest = make_model(t, self.true_tip(q_then), stamp_ns, self.valid)

    def get(self) -> CableModel | None:
        return self.latest


def make_model(
    cloud_stamp_ns: int, T_world_tip: np.ndarray, stamp_ns: int, valid: bool = True
) -> CableModel:
    """A CableModel carrying only what control reads: validity, stamps, T_world_tip."""
    return CableModel(
        header=Header(stamp_ns=stamp_ns),
        valid=valid,
        cloud_stamp_ns=cloud_stamp_ns,
        samples_m=np.zeros((0, 3)),
        arc_lengths_m=np.zeros(0),
        T_world_tip=Pose.from_matrix(T_world_tip),
        reason="" if valid else "test: invalid",
    )


def tip_in_ee(profile: str) -> np.ndarray:
    """A held cable's tip in the end-effector frame: ahead along x by the grasp arc length
    (power 0.24 m, hdmi 0.18 m: mid of d_min..d_max), drooping (ee z is world-down). The tip's z
    points up-ish (the roll rule) while the end effector's approach z points down: a half turn
    about x between them."""
    d, droop, pitch = (0.24, 0.03, -0.15) if profile == "power" else (0.18, 0.04, -0.25)
    T = np.eye(4)
    T[:3, :3] = matrix_from_rpy([0.0, pitch, 0.0]) @ matrix_from_rpy([np.pi, 0.0, 0.0])
    T[:3, 3] = [d, 0.0, droop]
    return T


def socket_frame(x_m: float, z_m: float, wall_y_m: float = -0.60) -> np.ndarray:
    """``target_socket``: at the face centre 1 cm proud of the wall, x out of the wall (+y)."""
    return frame_from_x_axis(np.array([0.0, 1.0, 0.0]), np.array([x_m, wall_y_m + 0.01, z_m]))


def alignment_start(seed: int, profile: str) -> tuple[np.ndarray, np.ndarray]:
    """(T_world_pre, T_world_tip0) of a seeded trial: target and source sockets as the simulator
    draws them, the tip pulled 6–10 cm out of the source socket and tilted up to ±0.25 rad."""
    rng = np.random.default_rng(seed)
    spacing = rng.uniform(0.15, 0.35)
    x_lo = rng.uniform(-0.25, 0.25 - spacing)
    zs = rng.uniform(0.28, 0.42, size=2)
    xs = (x_lo + spacing, x_lo) if rng.integers(0, 2) else (x_lo, x_lo + spacing)
    T_world_pre = pre_insert_pose(socket_frame(xs[1], zs[1]), 0.05)
    T_src_pre = pre_insert_pose(socket_frame(xs[0], zs[0]), rng.uniform(0.06, 0.10))
    tilt = np.eye(4)
    tilt[:3, :3] = matrix_from_rpy(rng.uniform(-0.25, 0.25, size=3))
    return T_world_pre, T_src_pre @ tilt


def start_joints(model: ArmModel, T_world_ee: np.ndarray) -> np.ndarray:
    """Joints that put the end effector at ``T_world_ee`` (the controller's IK, checked)."""
    from service.control.config import IkConfig
    from service.control.ik import PoseIk
    from service.kinematics.jaco import HOME_RAD

    res = PoseIk(model, IkConfig(random_seeds=12)).solve(T_world_ee, HOME_RAD)
    if not res.success:
        raise RuntimeError(f"start pose unreachable: {res.reason}")
    # continuous joints (1, 4, 5, 6) as the JACO reports them far from the model's ±2π
    q = res.q_rad.copy()
    for i in (0, 3, 4, 5):
        q[i] = (q[i] + np.pi) % (2 * np.pi) - np.pi
    return q


async def step_periods(
    node, driver: KinematicDriver, n: int, cable: RigidCable | None = None, until=None
) -> int:
    """Run ``n`` periods (node step, cable observation, arm integration); stop early when
    ``until()`` is true after a period. Returns the periods run."""
    for k in range(1, n + 1):
        if cable is not None:
            cable.observe(driver.clock.now_ns(), driver.arm.q_rad)
        await node.step_once()
        driver.integrate()
        if until is not None and until():
            return k
    return n
