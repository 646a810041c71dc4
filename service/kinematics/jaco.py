"""The Kinova JACO v2 6-DOF arm (j2n6s300) as a Pinocchio model: the one arm model of cableplug.

The kinematic chain is built from the URDF joint origins of kinova-ros
(``kinova_description/urdf/j2n6s300.xacro`` and ``kinova_common.xacro``) as a URDF string.
Every joint axis is z. Joint angles are the Kinova API's angles converted to radians, with no
offsets.

Continuous joints (1, 4, 5, 6) are declared ``revolute`` with limits ±2π, so that nq = nv = 6 and
q is a plain vector (no cos/sin pairs); the JACO driver reports them wrapped to [0, 2π).

Frames: ``j2n6s300_link_base`` is ``world``; ``j2n6s300_end_effector`` is ``end_effector``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

PREFIX = "j2n6s300_"
BASE_FRAME = PREFIX + "link_base"
EE_FRAME = PREFIX + "end_effector"

#: (name, parent, child, xyz [m], rpy [rad], lower [rad], upper [rad]) of the six moving joints.
_JOINTS = (
    ("joint_1", "link_base", "link_1", (0, 0, 0.15675), (0, math.pi, 0), -2 * math.pi, 2 * math.pi),
    (
        "joint_2",
        "link_1",
        "link_2",
        (0, 0.0016, -0.11875),
        (-math.pi / 2, 0, math.pi),
        math.radians(47),
        math.radians(313),
    ),
    (
        "joint_3",
        "link_2",
        "link_3",
        (0, -0.410, 0),
        (0, math.pi, 0),
        math.radians(19),
        math.radians(341),
    ),
    (
        "joint_4",
        "link_3",
        "link_4",
        (0, 0.2073, -0.0114),
        (-math.pi / 2, 0, math.pi),
        -2 * math.pi,
        2 * math.pi,
    ),
    (
        "joint_5",
        "link_4",
        "link_5",
        (0, -0.03703, -0.06414),
        (math.pi / 3, 0, math.pi),
        -2 * math.pi,
        2 * math.pi,
    ),
    (
        "joint_6",
        "link_5",
        "link_6",
        (0, -0.03703, -0.06414),
        (math.pi / 3, 0, math.pi),
        -2 * math.pi,
        2 * math.pi,
    ),
)
_EE_ORIGIN = ((0, 0, -0.16), (math.pi, 0, math.pi / 2))

#: Joint velocity limits [rad/s]: 36 °/s for joints 1–3, 48 °/s for joints 4–6.
VELOCITY_LIMITS_RADPS = np.radians([36.0, 36.0, 36.0, 48.0, 48.0, 48.0])
#: Effort limits [N·m].
EFFORT_LIMITS_NM = np.array([40.0, 80.0, 40.0, 20.0, 20.0, 20.0])
#: Home configuration of the SRDF [rad].
HOME_RAD = np.array([4.8047, 2.9248, 1.0020, 4.2032, 1.4458, 1.3233])
#: Capsule radii [m] of the links for rendering and clearance (link_1 ... link_6, hand).
LINK_RADII_M = (0.045, 0.045, 0.04, 0.035, 0.035, 0.035, 0.04)


def _vec(v: tuple[float, ...]) -> str:
    return " ".join(f"{x:.10g}" for x in v)


def urdf_string() -> str:
    """The j2n6s300 chain as URDF (no meshes, no inertias: kinematics only)."""
    links = ["link_base"] + [j[2] for j in _JOINTS] + ["end_effector"]
    parts = ['<?xml version="1.0"?>', f'<robot name="{PREFIX}arm">']
    parts += [f'  <link name="{PREFIX}{name}"/>' for name in links]
    for i, (name, parent, child, xyz, rpy, lo, hi) in enumerate(_JOINTS):
        vmax, effort = VELOCITY_LIMITS_RADPS[i], EFFORT_LIMITS_NM[i]
        parts.append(
            f'  <joint name="{PREFIX}{name}" type="revolute">'
            f'<parent link="{PREFIX}{parent}"/><child link="{PREFIX}{child}"/>'
            f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/><axis xyz="0 0 1"/>'
            f'<limit lower="{lo:.10g}" upper="{hi:.10g}" velocity="{vmax:.10g}" '
            f'effort="{effort:g}"/>'
            "</joint>"
        )
    xyz, rpy = _EE_ORIGIN
    parts.append(
        f'  <joint name="{PREFIX}joint_end_effector" type="fixed">'
        f'<parent link="{PREFIX}link_6"/><child link="{PREFIX}end_effector"/>'
        f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/></joint>'
    )
    parts.append("</robot>")
    return "\n".join(parts)


@dataclass
class ArmModel:
    """The JACO v2 model with its limits and kinematics. Not thread-safe: one per thread/user
    (each owns its ``pin.Data``); build more with ``ArmModel()`` — it is cheap."""

    def __post_init__(self) -> None:
        self.model: pin.Model = pin.buildModelFromXML(urdf_string())
        self.data: pin.Data = self.model.createData()
        self.ee_frame_id = self.model.getFrameId(EE_FRAME)
        self.link_frame_ids = [self.model.getFrameId(PREFIX + j[2]) for j in _JOINTS]
        if self.model.nq != 6 or self.model.nv != 6:
            raise RuntimeError(
                f"JACO model must have nq = nv = 6, got {self.model.nq}, {self.model.nv}"
            )

    @cached_property
    def lower_rad(self) -> np.ndarray:
        """Joint position lower limits, shape (6,) [rad]."""
        return np.array(self.model.lowerPositionLimit)

    @cached_property
    def upper_rad(self) -> np.ndarray:
        """Joint position upper limits, shape (6,) [rad]."""
        return np.array(self.model.upperPositionLimit)

    @property
    def velocity_limits_radps(self) -> np.ndarray:
        """Joint velocity limits, shape (6,) [rad/s]."""
        return VELOCITY_LIMITS_RADPS.copy()

    def forward_kinematics(self, q_rad: np.ndarray) -> np.ndarray:
        """T_world_ee: (4, 4) pose of ``end_effector`` in ``link_base`` for joints q [rad]."""
        q = _check_q(q_rad)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee_frame_id].homogeneous.copy()

    def link_origins_m(self, q_rad: np.ndarray) -> np.ndarray:
        """Origins of link_base, link_1 ... link_6 and end_effector in world, shape (8, 3) [m]."""
        q = _check_q(q_rad)
        pin.framesForwardKinematics(self.model, self.data, q)
        ids = [self.model.getFrameId(BASE_FRAME), *self.link_frame_ids, self.ee_frame_id]
        return np.array([self.data.oMf[i].translation for i in ids])

    def jacobian_world(self, q_rad: np.ndarray) -> np.ndarray:
        """(6, 6) Jacobian of ``end_effector`` in LOCAL_WORLD_ALIGNED: rows [v; ω] are the linear
        velocity of the end effector's origin and its angular velocity, both in world axes."""
        q = _check_q(q_rad)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(
            self.model, self.data, self.ee_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).copy()

    def within_limits(self, q_rad: np.ndarray, margin_rad: float = 0.0) -> bool:
        """True when every joint is inside its position limits by at least ``margin_rad``."""
        q = np.asarray(q_rad, dtype=float)
        return bool(
            np.all(q >= self.lower_rad + margin_rad) and np.all(q <= self.upper_rad - margin_rad)
        )


def _check_q(q_rad: np.ndarray) -> np.ndarray:
    q = np.asarray(q_rad, dtype=float).reshape(-1)
    if q.shape != (6,) or not np.isfinite(q).all():
        raise ValueError(f"expected 6 finite joint angles [rad], got {np.asarray(q_rad)!r}")
    return q


_default: ArmModel | None = None


def forward_kinematics(q_rad: np.ndarray) -> np.ndarray:
    """Pose (4, 4) of ``j2n6s300_end_effector`` in ``j2n6s300_link_base`` for the six joint
    angles [rad] (the Kinova API's angles, converted). Uses a module-level model (not
    thread-safe; build an :class:`ArmModel` per thread for concurrent use)."""
    global _default
    if _default is None:
        _default = ArmModel()
    return _default.forward_kinematics(q_rad)
