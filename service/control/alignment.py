"""The pose-alignment servo of the paper (III-E, Algorithm 1) and a tip servo beside it.

Frames (ARCHITECTURE.md): ``pre_insert`` is the pose the ``cable_tip`` frame must take, so
alignment means T_pre_ct → I. T_ee_ct is the tip in the end-effector frame (from the cable model
and the end effector's pose at the cloud's stamp), T_ee_pre = T_world_ee⁻¹ T_world_pre.

Both laws return the end effector's twist [v; ω] in WORLD axes at the end effector's origin
(what ``DiffIk`` takes), after the Cartesian limits (the whole twist scaled).

- :class:`PaperPd` (``paper_pd``): eqs. 5–8 as written. It moves the end effector, not the tip:
  rotating the end effector swings the tip through the lever arm T_ee_ct, and the translational
  term corrects that afterwards.
- :class:`TipServo` (``tip_servo``): servoes the tip frame itself (straight-line tip
  translation, geodesic rotation) and maps it to the end effector through the lever arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from schemas.geometry import frame_from_x_axis
from service.control.config import AlignConfig
from service.control.euler import euler_rate_matrix, rpy_from_matrix, wrap_angle


def pre_insert_pose(T_world_socket: np.ndarray, stand_off_m: float) -> np.ndarray:
    """T_world_pre: ``stand_off_m`` in front of the socket along its x (the wall normal, out of
    the wall), x pointing INTO the wall, y horizontal (the project's roll rule)."""
    n = T_world_socket[:3, 0]
    return frame_from_x_axis(-n, T_world_socket[:3, 3] + stand_off_m * n)


@dataclass(frozen=True)
class Deviation:
    """The deviations of T_pre_ct that Algorithm 1 stops on: translation (x, y, z) [m] and
    rotation (roll, pitch, yaw) [rad] (the convention of ``service.control.euler``)."""

    translation_m: np.ndarray
    rotation_rad: np.ndarray

    @property
    def position_error_m(self) -> float:
        return float(np.max(np.abs(self.translation_m)))

    @property
    def rotation_error_rad(self) -> float:
        return float(np.max(np.abs(self.rotation_rad)))

    def within(self, cfg: AlignConfig) -> bool:
        """max(|Δx_e|, |Δy_e|, |Δz_e|) < ε1 and max(|Δα_e|, |Δβ_e|, |Δγ_e|) < ε2."""
        return (
            self.position_error_m < cfg.position_tolerance_m
            and self.rotation_error_rad < cfg.rotation_tolerance_rad
        )


def deviation(T_pre_ct: np.ndarray) -> Deviation:
    """Translational and rotational (roll, pitch, yaw) terms of T_pre_ct."""
    return Deviation(T_pre_ct[:3, 3].copy(), rpy_from_matrix(T_pre_ct[:3, :3]))


def limit_twist(
    twist: np.ndarray, max_linear_mps: float, max_angular_radps: float
) -> tuple[np.ndarray, bool]:
    """Scale the whole twist [v; ω] so that |v| ≤ max_linear and |ω| ≤ max_angular."""
    ratio = max(
        np.linalg.norm(twist[:3]) / max_linear_mps, np.linalg.norm(twist[3:]) / max_angular_radps
    )
    if ratio > 1.0:
        return twist / ratio, True
    return twist, False


class FilteredDerivative:
    """ė from successive samples of e: a finite difference through a first-order low-pass with
    time constant τ (τ = 0: the raw difference). The first sample gives ė = 0."""

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self.reset()

    def reset(self) -> None:
        self._prev: np.ndarray | None = None
        self._t_prev = 0.0
        self.value = np.zeros(6)

    def update(self, e: np.ndarray, t_s: float) -> np.ndarray:
        if self._prev is not None and t_s > self._t_prev:
            dt = t_s - self._t_prev
            raw = (e - self._prev) / dt
            self.value = self.value + (dt / (self.tau_s + dt)) * (raw - self.value)
        self._prev, self._t_prev = e.copy(), t_s
        return self.value


class PaperPd:
    """The paper's law (``paper_pd``)."""

    def __init__(self, cfg: AlignConfig) -> None:
        self.cfg = cfg
        self.derivative = FilteredDerivative(cfg.derivative_filter_s)

    def error(self, T_ee_pre: np.ndarray, T_ee_ct: np.ndarray) -> np.ndarray:
        """The error e = [ẋ ẏ ż w_x w_y w_z] of eqs. 5–7, in the end-effector frame.

        Eq. 5: [Δx Δy Δz] = [x₁ y₁ z₁] − [x₂ y₂ z₂], [Δα Δβ Δγ] = [α₁ β₁ γ₁] − [α₂ β₂ γ₂], with
        index 1 the terms of T_ee_pre and 2 those of T_ee_ct (angle differences wrapped to
        (−π, π]). Eq. 6: [ẋ ẏ ż] = [Δx Δy Δz] / Δt. Eq. 7: [w_x w_y w_z] = E(Δα, Δβ)
        [Δα Δβ Δγ] / Δt with E the Euler-rate matrix of ``euler.euler_rate_matrix``.
        Δt is ``execution_time_s``.
        """
        dt = self.cfg.execution_time_s
        d_pos = T_ee_pre[:3, 3] - T_ee_ct[:3, 3]
        d_rpy = wrap_angle(rpy_from_matrix(T_ee_pre[:3, :3]) - rpy_from_matrix(T_ee_ct[:3, :3]))
        omega = euler_rate_matrix(d_rpy[0], d_rpy[1]) @ d_rpy / dt
        return np.concatenate([d_pos / dt, omega])

    def twist(
        self, T_world_ee: np.ndarray, T_ee_pre: np.ndarray, T_ee_ct: np.ndarray, t_s: float
    ) -> tuple[np.ndarray, bool]:
        """Eq. 8: ẋ = Kp·e + Kd·ė (ė filtered), limited, rotated to world axes."""
        e = self.error(T_ee_pre, T_ee_ct)
        e_dot = self.derivative.update(e, t_s)
        xdot_ee = self.cfg.kp * e + self.cfg.kd * e_dot
        R = T_world_ee[:3, :3]
        twist = np.concatenate([R @ xdot_ee[:3], R @ xdot_ee[3:]])
        return limit_twist(twist, self.cfg.max_linear_mps, self.cfg.max_angular_radps)


class TipServo:
    """Servo the ``cable_tip`` frame directly (``tip_servo``).

    Tip error in world: e_p = p_pre − p_ct, e_r = R_world_ct · log₃(R_ct_pre) (the rotation vector
    taking the tip to pre_insert). Tip twist: v_ct = k_v e_p + k_d ė_p, ω = k_ω e_r + k_d ė_r.
    The tip rides rigidly on the end effector over one period, so the end effector's twist at its
    origin is ω_ee = ω, v_ee = v_ct − ω × (p_ct − p_ee) (the adjoint of T_ee_ct). The tip then
    moves on a straight line and rotates about itself, with no swing from the lever arm.
    """

    def __init__(self, cfg: AlignConfig) -> None:
        self.cfg = cfg
        self.derivative = FilteredDerivative(cfg.derivative_filter_s)

    def twist(
        self, T_world_ee: np.ndarray, T_ee_pre: np.ndarray, T_ee_ct: np.ndarray, t_s: float
    ) -> tuple[np.ndarray, bool]:
        cfg = self.cfg
        T_world_ct = T_world_ee @ T_ee_ct
        T_world_pre = T_world_ee @ T_ee_pre
        R_ct_pre = T_world_ct[:3, :3].T @ T_world_pre[:3, :3]
        e = np.concatenate(
            [T_world_pre[:3, 3] - T_world_ct[:3, 3], T_world_ct[:3, :3] @ pin.log3(R_ct_pre)]
        )
        e_dot = self.derivative.update(e, t_s)
        v_ct = cfg.tip_kp_linear * e[:3] + cfg.tip_kd * e_dot[:3]
        omega = cfg.tip_kp_angular * e[3:] + cfg.tip_kd * e_dot[3:]
        lever = T_world_ct[:3, 3] - T_world_ee[:3, 3]
        twist = np.concatenate([v_ct - cross(omega, lever), omega])
        return limit_twist(twist, cfg.max_linear_mps, cfg.max_angular_radps)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~20x more for one pair)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def rigid_inverse(T: np.ndarray) -> np.ndarray:
    """T⁻¹ of a (4, 4) rigid transform."""
    Ti = np.eye(4)
    Ti[:3, :3] = T[:3, :3].T
    Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return Ti


def make_law(name: str, cfg: AlignConfig) -> PaperPd | TipServo:
    """The law named ``name`` (``paper_pd`` or ``tip_servo``); ValueError lists the valid ones."""
    laws: dict[str, type[PaperPd] | type[TipServo]] = {"paper_pd": PaperPd, "tip_servo": TipServo}
    if name not in laws:
        raise ValueError(f"unknown alignment law {name!r}; expected one of {sorted(laws)}")
    return laws[name](cfg)
