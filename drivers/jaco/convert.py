"""Between the Kinova API's units and the arm model's: degrees ↔ radians, wrapping, clipping.

The arm model (service/kinematics/jaco.py) takes the API's joint angles in radians with no offsets;
the continuous joints 1, 4, 5 and 6 (indices 0, 3, 4, 5) are reported wrapped to [0, 2π), since
the API counts their turns. Joints 2 and 3 are limited (47°…313°, 19°…341°) and pass unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from drivers.jaco.sdk import AngularInfo
from service.kinematics.jaco import VELOCITY_LIMITS_RADPS

CONTINUOUS_JOINTS = (0, 3, 4, 5)
TWO_PI = 2.0 * math.pi


def actuators(info: AngularInfo) -> np.ndarray:
    """Actuators 1–6 of an AngularInfo, shape (6,) (the 7th is unused on the 6-DOF arm)."""
    return np.array([getattr(info, f"Actuator{k}") for k in range(1, 7)], dtype=float)


def positions_rad(angles_deg: np.ndarray) -> np.ndarray:
    """API joint angles [deg] → model joint angles [rad], continuous joints in [0, 2π)."""
    q = np.radians(np.asarray(angles_deg, dtype=float))
    idx = list(CONTINUOUS_JOINTS)
    wrapped = np.mod(q[idx], TWO_PI)
    wrapped[wrapped >= TWO_PI] = 0.0  # np.mod(-tiny, 2π) rounds to 2π
    q[idx] = wrapped
    return q


def velocity_limits_radps(speed_scale: float) -> np.ndarray:
    """The JACO's joint velocity limits times ``speed_scale`` (0, 1], shape (6,) [rad/s]."""
    return VELOCITY_LIMITS_RADPS * float(speed_scale)


def clip_velocity(qdot_radps: np.ndarray, limits_radps: np.ndarray) -> tuple[np.ndarray, bool]:
    """Scale ``qdot`` down uniformly so that no joint exceeds its limit; (qdot, was_clipped).

    Uniform scaling keeps the direction of the joint motion, hence the direction of the
    end-effector twist q̇ = J⁻¹ẋ asked for, where a per-joint clip would bend it.
    """
    ratio = float(np.max(np.abs(qdot_radps) / limits_radps))
    if ratio <= 1.0:
        return qdot_radps, False
    return np.clip(qdot_radps / ratio, -limits_radps, limits_radps), True  # clip: rounding
