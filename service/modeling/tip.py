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

Where the tip is (:func:`tip_origin_m`): the measured plug tip itself when perception identified
the plug and it lies within those bounds beyond p1 and within ``plug_tip_offset_max_m`` of the
tangent's line; else p1 extended along the tangent. The plug is rigid but the cable behind it is
not: pressed into a socket (or let go there) the held cable bows right behind the plug, the
tangent at p1 from the tip window then misses the plug's axis by 7-11° (HDMI), and p1 + L x
missed the seated tip by 6-11 mm across the axis, while perception's tip, from the plug's own
points, was 1-3 mm off.

The direction (:func:`blend_plug_axis`): the controller aligns the plug, and perception
measures the plug's own axis from its points (``cable_plug``), so when it identified the plug
the x axis is the weighted mean of the two estimates, (1 - w) t + w a, normalised. They err
differently: the tangent at p1 carries the rod's kink where the rigid plug meets the cable
(1.1-1.8° in the simulator) and the thin cable's 2-3 mm scatter; the plug axis, the principal
direction of 150-450 points on a 4-5 cm plug, their depth noise and the plug's rounded end
(``service.perception.plug_axis``; its per-cross-section radius removed most of a 2° bias).
The rule: the inverse-variance weight of the two RMS errors over the model bench's 120 scenes
(``bench model --seeds 10``), w = σ_t² / (σ_t² + σ_a²), re-measured whenever either estimate
changes. Tangent 1.66°, plug axis 2.31° (2.96° before the per-cross-section radius, w was 0.24):
w = 1.66² / (1.66² + 2.31²) = 0.34 = ``plug_axis_weight``. Tip direction p95 (power seated,
hdmi seated, power held, hdmi held): tangent alone 2.1°, 3.6°, 2.4°, 3.0°; blended with the
old axis at 0.25: 2.0°, 3.3°, 1.6°, 2.3°; with the new axis at 0.34: 2.0°, 2.7°, 1.4°, 2.0°.
When the two differ by more than
``plug_axis_max_deg`` (at most 7° in those scenes) one of them is wrong, and the tangent is kept.
"""

from __future__ import annotations

import math

import numpy as np

from service.modeling.config import CableProfile, ModelingConfig
from service.modeling.polyfit import TwoPlaneFit


def tip_point_and_direction(fit: TwoPlaneFit, y_lo_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(p1, unit tangent at p1 pointing out of the cable, towards smaller y): from the fit's
    refit near the tip (``TwoPlaneFit.tip_local``, made with ``tip_window_m``), else from the
    whole-cloud quadratics."""
    if fit.tip_local is None:
        y = np.array([y_lo_m])
        p1, d = fit.evaluate(y)[0], -fit.derivative(y)[0]
        return p1, d / np.linalg.norm(d)
    (x0, dx), (z0, dz) = fit.tip_local
    n = math.sqrt(dx * dx + 1.0 + dz * dz)  # plain floats: numpy's overhead on 3-vectors
    return np.array([x0, y_lo_m, z0]), np.array([-dx / n, -1.0 / n, -dz / n])


def tip_min_points(cfg: ModelingConfig) -> int:
    """Points the tip's refit needs within its window (else the whole-cloud fit is used)."""
    return max(cfg.min_points, 8)


def _vec(v) -> list[float]:
    """A 3-vector as plain floats (numpy's per-call overhead dominates on 3-vectors)."""
    return np.asarray(v, dtype=float).reshape(3).tolist()


def _dot(a: list[float], b: list[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def plug_extension_m(
    p1_m: np.ndarray,
    out_direction: np.ndarray,
    profile: CableProfile,
    cfg: ModelingConfig,
    plug_tip_m: np.ndarray | None,
) -> float:
    """How far beyond p1, along the tangent, the plug's tip is [m] (module docstring)."""
    length = profile.plug_length_m
    if plug_tip_m is None or not cfg.use_plug_tip:
        return length
    p, tip = _vec(p1_m), _vec(plug_tip_m)
    measured = _dot([tip[0] - p[0], tip[1] - p[1], tip[2] - p[2]], _vec(out_direction))
    tol = cfg.plug_length_tolerance_m
    return min(max(measured, max(0.0, length - tol)), length + tol)  # NaN stays NaN


def tip_origin_m(
    p1_m: np.ndarray,
    out_direction: np.ndarray,
    profile: CableProfile,
    cfg: ModelingConfig,
    plug_tip_m: np.ndarray | None,
) -> np.ndarray:
    """The ``cable_tip`` origin [m] (module docstring): the measured plug tip when it is
    consistent with p1 and the tangent, else p1 + extension along the tangent."""
    p, x = _vec(p1_m), _vec(out_direction)
    ext = plug_extension_m(p1_m, out_direction, profile, cfg, plug_tip_m)
    extended = np.array([p[0] + ext * x[0], p[1] + ext * x[1], p[2] + ext * x[2]])
    if plug_tip_m is None or not cfg.use_plug_tip:
        return extended
    tip = _vec(plug_tip_m)
    rel = [tip[0] - p[0], tip[1] - p[1], tip[2] - p[2]]
    along = _dot(rel, x)
    across = math.sqrt(sum((r - along * xi) ** 2 for r, xi in zip(rel, x, strict=True)))
    if abs(along - ext) > 1e-9 or across > cfg.plug_tip_offset_max_m:
        return extended  # the measured extension was clipped, or the tip is off the line
    return np.array(tip)


def blend_plug_axis(
    out_direction: np.ndarray, plug_direction: np.ndarray | None, cfg: ModelingConfig
) -> np.ndarray:
    """The ``cable_tip`` x axis (module docstring): the unit tangent ``out_direction`` blended
    with perception's plug axis (pointing out of the cable) by ``plug_axis_weight``; the tangent
    when there is no plug axis, it is not finite, or it differs by more than
    ``plug_axis_max_deg``."""
    w = cfg.plug_axis_weight
    if plug_direction is None or w <= 0.0:
        return out_direction
    a = _vec(plug_direction)
    norm = math.sqrt(_dot(a, a))
    if not (math.isfinite(norm) and norm > 1e-9):
        return out_direction
    a, t = [v / norm for v in a], _vec(out_direction)
    if _dot(a, t) < math.cos(math.radians(cfg.plug_axis_max_deg)):
        return out_direction
    x = [(1.0 - w) * ti + w * ai for ti, ai in zip(t, a, strict=True)]
    n = math.sqrt(_dot(x, x))
    return np.array([x[0] / n, x[1] / n, x[2] / n])
