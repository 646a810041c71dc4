"""Goal executors of the 100 Hz loop: each ``step(tick)`` returns a :class:`Step` (a status and
what to command). The hot loop never raises for bad data; setup (constructors) raises ValueError.

Every motion commands through the same velocity interface: either an end-effector twist [v; ω]
(world axes, at the end effector's origin) that ``DiffIk`` turns into joint velocities, or joint
velocities directly; both then pass the same joint position and velocity limits. Each tracks its
reference with feedback:

- :class:`JointMotion`: q̇ = q̇_ref(t) + K (q_ref(t) − q) along a Ruckig trajectory.
- :class:`LineMotion`: v = ṡ(t) d + K_v (p_ref(t) − p), ω = K_ω log₃(R_ref Rᵀ).
- :class:`AlignMotion`: the alignment laws of ``alignment`` on the cable model.
"""

from __future__ import annotations

import enum
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from drivers.protocol import GripperState
from schemas.messages import CableModel
from service.control.alignment import deviation, make_law, rigid_inverse
from service.control.config import AlignConfig, GripperGoalConfig, LineConfig, TrajectoryConfig
from service.control.line import LineProfile, unit_direction
from service.control.pose_history import PoseHistory
from service.control.trajectory import JointTrajectory

NS = 1e-9


class MotionState(enum.Enum):
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"


@dataclass(frozen=True)
class Tick:
    """What one period knows: service time, measured joints, the end effector's pose, fingers."""

    now_ns: int
    q_rad: np.ndarray
    T_world_ee: np.ndarray
    gripper: GripperState | None = None


@dataclass(frozen=True)
class Step:
    """A motion's answer for one period. No twist and no qdot means zero velocity. ``stale``:
    what it servoes on is missing, invalid or too old (the command is zero)."""

    state: MotionState
    twist_world: np.ndarray | None = None
    qdot_radps: np.ndarray | None = None
    reason: str = ""
    position_error_m: float | None = None
    rotation_error_rad: float | None = None
    joint_error_rad: float | None = None  # a joint motion's largest joint error
    contact: bool = False
    stale: bool = False


# A reference trajectory's time advances by at most this between two steps: a longer gap is a
# pause (the node commanded zero for a stale arm state, so the arm stood still), and the
# reference waits for the arm instead of running ahead of it.
MAX_REFERENCE_STEP_NS = 30_000_000


class Motion:
    """Base: remembers its start time (the first tick)."""

    _t0_ns: int | None = None
    _last_ns: int | None = None
    _reference_s: float = 0.0

    def elapsed_s(self, tick: Tick) -> float:
        if self._t0_ns is None:
            self._t0_ns = tick.now_ns
        return (tick.now_ns - self._t0_ns) * NS

    def reference_s(self, tick: Tick) -> float:
        """The time along a reference trajectory: the time stepped, gaps longer than
        ``MAX_REFERENCE_STEP_NS`` counted as that (idempotent within a tick)."""
        if self._last_ns is None:
            self._last_ns = tick.now_ns
        gap = min(max(tick.now_ns - self._last_ns, 0), MAX_REFERENCE_STEP_NS)
        self._reference_s += gap * NS
        self._last_ns = tick.now_ns
        return self._reference_s

    def step(self, tick: Tick) -> Step:
        raise NotImplementedError


class HoldMotion(Motion):
    """Zero velocity (never ends by itself)."""

    def step(self, tick: Tick) -> Step:
        return Step(MotionState.RUNNING)


class JointMotion(Motion):
    """Track a Ruckig joint trajectory: q̇ = q̇_ref + kp (q_ref − q); the trajectory's time waits
    while the node holds the arm (``Motion.reference_s``)."""

    def __init__(self, trajectory: JointTrajectory, cfg: TrajectoryConfig) -> None:
        self.traj = trajectory
        self.cfg = cfg

    def step(self, tick: Tick) -> Step:
        t = self.reference_s(tick)
        ref = self.traj.at(t)
        err = ref.position_rad - tick.q_rad
        goal_err = float(np.max(np.abs(self.traj.q_goal - tick.q_rad)))
        if t >= self.traj.duration_s and goal_err < self.cfg.goal_tolerance_rad:
            return Step(MotionState.DONE, joint_error_rad=goal_err)
        if t > self.traj.duration_s + self.cfg.settle_timeout_s:
            return Step(
                MotionState.FAILED,
                reason=f"joints did not settle at the goal: max error "
                f"{goal_err:.4f} rad > {self.cfg.goal_tolerance_rad} rad",
                joint_error_rad=goal_err,
            )
        qdot = ref.velocity_radps + self.cfg.kp * err
        return Step(
            MotionState.RUNNING, qdot_radps=qdot, joint_error_rad=float(np.max(np.abs(err)))
        )


class LineMotion(Motion):
    """A straight line of the end effector from its pose at the first tick, orientation held;
    the speed profile's time waits while the node holds the arm (``Motion.reference_s``), so a
    hold is neither run ahead of nor taken for contact."""

    def __init__(
        self,
        direction: np.ndarray,
        distance_m: float,
        speed_mps: float,
        cfg: LineConfig,
        stop_on_contact: bool = False,
    ) -> None:
        self.d = unit_direction(direction)
        if speed_mps > cfg.max_speed_mps:
            raise ValueError(f"line speed must be <= {cfg.max_speed_mps} m/s, got {speed_mps}")
        self.profile = LineProfile(distance_m, speed_mps, cfg.max_acceleration_mps2)
        self.cfg = cfg
        self.stop_on_contact = stop_on_contact
        self.T0: np.ndarray | None = None
        self._window: deque[tuple[float, float, float]] = deque(maxlen=cfg.contact_window)

    def step(self, tick: Tick) -> Step:
        t = self.reference_s(tick)
        if self.T0 is None:
            self.T0 = tick.T_world_ee.copy()
        p, R = tick.T_world_ee[:3, 3], tick.T_world_ee[:3, :3]
        ref = self.profile.at(t)
        p_ref = self.T0[:3, 3] + ref.s_m * self.d
        err = p_ref - p
        rot_err = pin.log3(self.T0[:3, :3] @ R.T)  # world-axes rotation vector: R -> R_ref
        pos_e, rot_e = float(np.linalg.norm(err)), float(np.linalg.norm(rot_err))
        if self.stop_on_contact and self._contact(t, ref.s_m, float(self.d @ (p - self.T0[:3, 3]))):
            return Step(
                MotionState.DONE,
                reason="contact: the end effector stopped advancing",
                position_error_m=pos_e,
                rotation_error_rad=rot_e,
                contact=True,
            )
        if t >= self.profile.duration_s and pos_e < self.cfg.goal_tolerance_m:
            return Step(MotionState.DONE, position_error_m=pos_e, rotation_error_rad=rot_e)
        if t > self.profile.duration_s + self.cfg.settle_timeout_s:
            return Step(
                MotionState.FAILED,
                reason=f"line did not reach its end: {pos_e:.4f} m off",
                position_error_m=pos_e,
                rotation_error_rad=rot_e,
            )
        v = ref.speed_mps * self.d + self.cfg.kp_linear * err
        w = self.cfg.kp_angular * rot_err
        return Step(
            MotionState.RUNNING,
            twist_world=np.concatenate([v, w]),
            position_error_m=pos_e,
            rotation_error_rad=rot_e,
        )

    def _contact(self, t: float, s_ref: float, s_measured: float) -> bool:
        """Measured progress over the window far below the commanded (see ``LineConfig``);
        only while the reference moves at ≥ 25 % of its cruise speed."""
        self._window.append((t, s_ref, s_measured))
        if len(self._window) < (self._window.maxlen or 0) or s_ref < self.cfg.contact_min_travel_m:
            return False
        (t0, c0, m0), (t1, c1, m1) = self._window[0], self._window[-1]
        commanded, measured = c1 - c0, m1 - m0
        nominal = self.profile.v * (t1 - t0)
        return commanded > 0.25 * nominal and measured < self.cfg.contact_progress_ratio * commanded


ModelSource = Callable[[], CableModel | None]


class AlignMotion(Motion):
    """The pose-alignment servo: ``cable_tip`` → ``pre_insert`` (Algorithm 1).

    T_ee_ct pairs the model's T_world_tip with the end effector's pose at the model's cloud
    stamp (``PoseHistory``); T_ee_pre and T_pre_ct use the pose measured now. A missing,
    invalid or older-than-``deadline_s`` model gives a zero command (``stale``), and the
    derivative restarts when fresh data returns.
    """

    def __init__(
        self,
        T_world_pre: np.ndarray,
        law: str,
        cfg: AlignConfig,
        model: ModelSource,
        history: PoseHistory,
        deadline_s: float,
    ) -> None:
        T = np.asarray(T_world_pre, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ValueError(f"expected a finite (4, 4) pre_insert pose, got shape {T.shape}")
        self.T_world_pre = T
        self.T_pre_world = rigid_inverse(T)
        self.law = make_law(law, cfg)
        self.cfg = cfg
        self.model = model
        self.history = history
        self.deadline_ns = int(deadline_s * 1e9)
        self._inside = 0
        self._was_stale = True
        self._cached: tuple[CableModel, np.ndarray] | None = None
        self._filtered: tuple[int, np.ndarray] | None = None
        self._was_stale_filter = True

    def step(self, tick: Tick) -> Step:
        t = self.elapsed_s(tick)
        T_ee_ct, why = self._tip_in_ee(tick.now_ns)
        if T_ee_ct is None:
            self._was_stale = self._was_stale_filter = True
            return Step(MotionState.RUNNING, reason=why, stale=True)
        if self._was_stale:
            self.law.derivative.reset()
            self._was_stale = False
        T_pre_ct = self.T_pre_world @ tick.T_world_ee @ T_ee_ct
        dev = deviation(T_pre_ct)
        pos_e, rot_e = dev.position_error_m, dev.rotation_error_rad
        self._inside = self._inside + 1 if dev.within(self.cfg) else 0
        if self._inside >= self.cfg.settle_periods:
            return Step(MotionState.DONE, position_error_m=pos_e, rotation_error_rad=rot_e)
        T_ee_pre = rigid_inverse(tick.T_world_ee) @ self.T_world_pre
        twist, _ = self.law.twist(tick.T_world_ee, T_ee_pre, T_ee_ct, t)
        return Step(
            MotionState.RUNNING, twist_world=twist, position_error_m=pos_e, rotation_error_rad=rot_e
        )

    def _tip_in_ee(self, now_ns: int) -> tuple[np.ndarray | None, str]:
        msg = self.model()
        if msg is None:
            return None, "no cable model yet"
        if not msg.valid or msg.T_world_tip is None:
            return None, f"cable model invalid: {msg.reason or 'no tip frame'}"
        stamp = msg.cloud_stamp_ns or msg.header.stamp_ns
        if now_ns - stamp > self.deadline_ns:
            return (
                None,
                f"cable model is {(now_ns - stamp) * NS:.3f} s old "
                f"(deadline {self.deadline_ns * NS} s)",
            )
        if self._cached is not None and self._cached[0] is msg:
            return self._cached[1], ""
        T_world_ee_then = self.history.at(stamp)
        if T_world_ee_then is None:
            return None, "no arm pose recorded at the model's stamp"
        T_ee_ct = rigid_inverse(T_world_ee_then) @ msg.T_world_tip.matrix()
        T_ee_ct = self._smooth(T_ee_ct, stamp)
        self._cached = (msg, T_ee_ct)
        return T_ee_ct, ""

    def _smooth(self, T_ee_ct: np.ndarray, stamp_ns: int) -> np.ndarray:
        """First-order low-pass of the tip in the hand, time constant ``tip_filter_s``.

        The held plug is nearly fixed in the end-effector frame (it moves only as the cable
        bends), so T_ee_ct changes slowly while each model frame carries its own noise: the
        filter averages a few frames. Position, x axis and z axis are blended with
        α = 1 − exp(−Δt/τ) (Δt between model stamps); the frame is rebuilt from the blended x
        and z: y = z × x, then z = x × y (so x keeps its blended direction and z is the blended
        z made orthogonal to it). A stale or first model restarts it.
        """
        tau = self.cfg.tip_filter_s
        prev = self._filtered
        if tau <= 0 or prev is None or self._was_stale_filter or stamp_ns <= prev[0]:
            self._filtered = (stamp_ns, T_ee_ct)
            self._was_stale_filter = False
            return T_ee_ct
        a = 1.0 - np.exp(-(stamp_ns - prev[0]) * 1e-9 / tau)
        T_prev = prev[1]
        p = T_prev[:3, 3] + a * (T_ee_ct[:3, 3] - T_prev[:3, 3])
        x = T_prev[:3, 0] + a * (T_ee_ct[:3, 0] - T_prev[:3, 0])
        z = T_prev[:3, 2] + a * (T_ee_ct[:3, 2] - T_prev[:3, 2])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        y /= np.linalg.norm(y)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, np.cross(x, y), p
        self._filtered = (stamp_ns, T)
        return T


class GripperMotion(Motion):
    """Open or close the fingers (the node calls ``set_gripper``); done when they stopped."""

    def __init__(self, close: bool, cfg: GripperGoalConfig) -> None:
        self.close = close
        self.cfg = cfg

    def step(self, tick: Tick) -> Step:
        t = self.elapsed_s(tick)
        g = tick.gripper
        if g is not None and t >= self.cfg.min_duration_s and not g.moving:
            if self.close:
                return Step(
                    MotionState.DONE, reason="holding" if g.holding else "closed, nothing held"
                )
            return Step(MotionState.DONE, reason="open")
        if t > self.cfg.timeout_s:
            return Step(
                MotionState.FAILED, reason=f"gripper still moving after {self.cfg.timeout_s} s"
            )
        return Step(MotionState.RUNNING)
