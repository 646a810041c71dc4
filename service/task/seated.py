"""Is the plug seated? One look's evidence, judged against the target socket's frame.

A plug pressed against the face beside the hole has its tip at the face too, so distance alone
is weak evidence. A look at the plug (one wrist frame: perception's measured plug, the model of
the same cloud) counts as *seated* only when everything it shows fits a plug in the hole:

- perception's measured plug tip (the rigid plug, measured on its own) lies on the socket's
  axis (its offset across the axis at most ``lateral_m``: the hole captures within 12 mm in
  the simulator, a plug beside the hole is at least that far) and at the socket face (its
  offset along the axis at most ``axial_m``);
- the plug's measured axis points into the wall along the socket axis (within
  ``max_angle_deg``: a plug that dropped hangs from its cable, far from the axis);
- the cable model of that cloud, when valid, is consistent with it: the modelled cable starts
  at the plug (its nearest sample within the plug's length plus ``model_agreement_m`` of the
  measured tip; a cable modelled elsewhere contradicts). Its tip frame is not required to agree:
  the freed cable behind a seated plug bows, and the tip extended along its tangent can land
  centimetres off while the plug is in the hole. When perception did not identify the plug, the
  model's own tip and direction must pass the tests above.

A look is ``True`` (seated), ``False`` (contradicts: the plug is elsewhere), or ``None`` (no
evidence: nothing identified, no valid model). The insert phase believes a seated plug only
after several looks in a row say ``True`` (``service.task.phases``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Look:
    """One look at the plug: the cloud it came from and what it shows (world frame)."""

    cloud_stamp_ns: int
    plug_tip_m: np.ndarray | None = None
    plug_axis: np.ndarray | None = None  # unit, out of the cable (the insertion direction)
    model_tip_m: np.ndarray | None = None  # a valid model's tip
    model_axis: np.ndarray | None = None  # a valid model's cable_tip x
    model_samples_m: np.ndarray | None = None  # a valid model's samples on the cable's axis
    plug_length_m: float = 0.0  # the model's arc length from the tip to its first sample


@dataclass(frozen=True)
class SeatedTolerance:
    lateral_m: float
    axial_m: float
    max_angle_deg: float
    model_agreement_m: float
    require_plug: bool = False  # a look without the measured plug is no evidence


def _tip_test(
    tip: np.ndarray, axis: np.ndarray | None, T_world_socket: np.ndarray, tol: SeatedTolerance
) -> str:
    """Why ``tip`` (and ``axis``) is not a plug in the socket, or ""."""
    n = T_world_socket[:3, 0]
    e = np.asarray(tip, dtype=float) - T_world_socket[:3, 3]
    axial = float(e @ n)
    lateral = float(np.linalg.norm(e - axial * n))
    if lateral > tol.lateral_m:
        return f"tip {lateral * 1000:.1f} mm off the socket axis"
    if abs(axial) > tol.axial_m:
        return f"tip {axial * 1000:+.1f} mm from the socket face along its axis"
    if axis is not None:
        a = np.asarray(axis, dtype=float)
        c = float(-(a @ n) / max(float(np.linalg.norm(a)), 1e-12))
        angle = math.degrees(math.acos(max(-1.0, min(1.0, c))))
        if angle > tol.max_angle_deg:
            return f"plug axis {angle:.0f} deg from the socket axis"
    return ""


def judge(look: Look, T_world_socket: np.ndarray, tol: SeatedTolerance) -> tuple[bool | None, str]:
    """(verdict, reason) of one look (module docstring)."""
    if look.plug_tip_m is not None:
        why = _tip_test(look.plug_tip_m, look.plug_axis, T_world_socket, tol)
        if why:
            return False, f"measured plug: {why}"
        if look.model_samples_m is not None and len(look.model_samples_m):
            near = float(np.min(np.linalg.norm(look.model_samples_m - look.plug_tip_m, axis=1)))
            if near > look.plug_length_m + tol.model_agreement_m:
                return False, f"the modelled cable passes {near * 1000:.0f} mm from the plug"
        return True, ""
    if tol.require_plug:
        return None, "the plug was not identified"
    if look.model_tip_m is not None:
        why = _tip_test(look.model_tip_m, look.model_axis, T_world_socket, tol)
        return (False, f"model: {why}") if why else (True, "")
    return None, "no plug identified and no valid model"
