"""Where the cable ends and which way it points: p1 and the tangent there, for ``cable_tip``.

A least-squares polynomial is least accurate at the ends of its data, and the cable's end at the
plug is exactly where the tangent is needed: over a 30-40 cm cloud that bends from along y to
60° down, the whole-cloud quadratic's derivative at p1 misses the plug's axis by 5-14° in the
simulator's scenes. The tip is therefore taken from the same two-plane quadratic (eqs. 2, 3)
fitted again to the points within ``tip_window_m`` of y from the tip (0.2-2.8° there); the
whole-cloud fit still gives the samples, the arc lengths and the grasp.

How far the plug's tip lies beyond p1: the profile's ``plug_length_m``, as the issue defines it,
when perception did not identify the plug. When it did, its measured tip tells how much of the
cable perception removed with the plug (its plug split can take a centimetre of cable too): the
extension is then the distance from p1 to that tip along the tangent, kept within
``plug_length_tolerance_m`` of the profile's length.
"""

from __future__ import annotations

import numpy as np

from service.modeling.config import CableProfile, ModelingConfig
from service.modeling.polyfit import TwoPlaneFit, fit_two_planes


def tip_point_and_direction(
    xyz_m: np.ndarray, fit: TwoPlaneFit, y_lo_m: float, cfg: ModelingConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(p1, unit tangent at p1 pointing out of the cable, towards smaller y)."""
    near = xyz_m[1] <= y_lo_m + cfg.tip_window_m
    local = fit
    if cfg.tip_window_m > 0 and int(np.count_nonzero(near)) >= max(cfg.min_points, 8):
        candidate = fit_two_planes(xyz_m[:, near])
        if np.isfinite(candidate.coef_x).all() and np.isfinite(candidate.coef_z).all():
            local = candidate
    y = np.array([y_lo_m])
    p1 = local.evaluate(y)[0]
    d = -local.derivative(y)[0]
    return p1, d / np.linalg.norm(d)


def plug_extension_m(
    p1_m: np.ndarray,
    out_direction: np.ndarray,
    profile: CableProfile,
    cfg: ModelingConfig,
    plug_position_m: np.ndarray | None,
) -> float:
    """How far beyond p1, along the tangent, the plug's tip is [m] (module docstring)."""
    length = profile.plug_length_m
    if plug_position_m is None or not cfg.use_plug_tip:
        return length
    measured = float((np.asarray(plug_position_m, dtype=float) - p1_m) @ out_direction)
    tol = cfg.plug_length_tolerance_m
    return float(np.clip(measured, max(0.0, length - tol), length + tol))
