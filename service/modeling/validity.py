"""Validity checks of the cable model: the input cloud before the fit, the curve after it.

Each check returns a reason ("" when the check passes) and never raises for bad data: the model
is then published invalid with that reason, and nothing downstream moves on it. The thresholds
are in ``ModelingConfig`` (documented there):

before the fit (:func:`screen_points`)
  shape (N, 3) -> NaN or inf anywhere -> points outside the workspace box (dropped while they are
  at most ``max_outside_fraction``) -> at least ``min_points``
  distinct y values (duplicates add nothing) -> y extent at least ``min_y_extent_m``.
after the fit (:func:`check_fit`)
  residual RMS at most ``max_residual_rms_m`` -> sharpest bend radius at least
  ``min_bend_radius_m`` -> no S shape: a cubic must not beat the quadratic by more than
  ``s_shape_gain_m`` with its inflection inside the inner ``s_shape_inner_fraction`` of y.
at the tip (:func:`check_plug_agreement`), when perception identified the plug
  the model must explain it: the tangent at p1 within ``plug_axis_refuse_deg`` of the plug's
  measured axis, and the measured plug tip within ``plug_tip_refuse_m`` of the line p1 + s t.
  The plug is rigid and measured on its own; a single bend that misses it by that much no
  longer describes the cable (a weight at the tip bends the held stretch out of one quadratic:
  the curve then points the tip frame the wrong way, and acting on it aligns a plug that is
  not where the frame says). Such a model is refused, not used.
The fold test and the ⊃ rule between the two are in ``service.modeling.fold``.
"""

from __future__ import annotations

import math

import numpy as np

from service.modeling.config import ModelingConfig
from service.modeling.polyfit import TwoPlaneFit
from service.modeling.prepare_kernels import screen_pass

_COMPILED = (np.dtype(np.float32), np.dtype(np.float64))  # screen_pass's compiled input types


def screen_points(
    points_m: np.ndarray, cfg: ModelingConfig
) -> tuple[np.ndarray, str, tuple[np.ndarray, np.ndarray] | None]:
    """(xyz_m, reason, bounds): the usable points as a (3, N) float64 array of rows x, y, z
    (contiguous rows are what every later step reads), empty when reason is not; bounds: their
    (3,) lowest and highest x, y, z when no point was dropped (None otherwise)."""
    pts = np.asarray(points_m)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.dtype.kind not in "fiu":
        return (
            np.empty((3, 0)),
            f"expected an (N, 3) array of numbers, got shape {pts.shape} of {pts.dtype}",
            None,
        )
    if len(pts) < cfg.min_points:
        return np.empty((3, 0)), f"{len(pts)} points, a fit needs at least {cfg.min_points}", None
    if pts.dtype in _COMPILED and pts.flags.c_contiguous:  # one compiled pass
        xyz, lo, hi, bad, distinct = screen_pass(pts, cfg.min_points)
        if bad:
            return np.empty((3, 0)), f"{bad} of {len(pts)} points are NaN or inf", None
    else:
        xyz = np.array(pts.T, dtype=float, order="C")
        lo, hi, distinct = xyz.min(axis=1), xyz.max(axis=1), -1  # NaN propagates into both
    if not (_inside(lo.tolist(), hi.tolist(), cfg)):
        bad = int(np.count_nonzero(~np.isfinite(xyz).all(axis=0)))
        if bad:
            return np.empty((3, 0)), f"{bad} of {len(pts)} points are NaN or inf", None
        inside = np.ones(xyz.shape[1], dtype=bool)
        for row, a, b in zip(xyz, cfg.box_min_m, cfg.box_max_m, strict=True):
            inside &= (row >= a) & (row <= b)
        outside = len(inside) - int(np.count_nonzero(inside))
        if outside > cfg.max_outside_fraction * len(inside):
            return (
                np.empty((3, 0)),
                (
                    f"{outside} of {len(inside)} points are outside the workspace box "
                    f"{cfg.box_min_m}..{cfg.box_max_m} m "
                    f"(at most {cfg.max_outside_fraction:.0%} allowed)"
                ),
                None,
            )
        xyz = np.compress(inside, xyz, axis=1)
        return xyz, _extent_reason(xyz[1], cfg), None
    return xyz, _extent_reason(xyz[1], cfg, float(hi[1] - lo[1]), distinct), (lo, hi)


def _inside(lo: list[float], hi: list[float], cfg: ModelingConfig) -> bool:
    """All bounds inside the box (False for NaN: comparisons with NaN fail)."""
    return all(a >= b for a, b in zip(lo, cfg.box_min_m, strict=True)) and all(
        a <= b for a, b in zip(hi, cfg.box_max_m, strict=True)
    )


def _extent_reason(
    y_m: np.ndarray, cfg: ModelingConfig, extent_m: float | None = None, sub_distinct: int = -1
) -> str:
    """``sub_distinct``: the strided subset's distinct count (``_distinct_y_count``) if known."""
    if sub_distinct < cfg.min_points and _distinct_y_count(y_m, cfg.min_points) < cfg.min_points:
        distinct = int(np.unique(y_m).size)
        return (
            f"{distinct} distinct y values among {len(y_m)} points, "
            f"a fit needs at least {cfg.min_points}"
        )
    extent = float(y_m.max() - y_m.min()) if extent_m is None else extent_m
    if extent < cfg.min_y_extent_m:
        return (
            f"the points span {extent * 1000:.1f} mm of y, at least "
            f"{cfg.min_y_extent_m * 1000:.0f} mm needed"
        )
    return ""


def recheck_points(xyz_m: np.ndarray, cfg: ModelingConfig) -> str:
    """The count and extent checks again, after the ⊃ rule dropped points."""
    return _extent_reason(xyz_m[1], cfg)


def _distinct_y_count(y_m: np.ndarray, enough: int) -> int:
    """Distinct y values (duplicates add nothing along the model's variable). A strided subset
    answers first: if it already holds ``enough`` distinct values, so does the whole cloud."""
    if len(y_m) > 8 * enough:
        sub = len(set(y_m[:: max(1, len(y_m) // (8 * enough))].tolist()))  # 3x np.unique's speed
        if sub >= enough:
            return sub
    return int(np.unique(y_m).size)


def check_fit(fit: TwoPlaneFit, y_lo_m: float, y_hi_m: float, cfg: ModelingConfig) -> str:
    """The reason the fitted curve is not a usable single-bend cable model, or ""."""
    coefficients = np.asarray(fit.coef_x, dtype=float).tolist() + np.asarray(fit.coef_z).tolist()
    if not all(math.isfinite(v) for v in coefficients):
        return "the least-squares fit is not finite"
    rms = fit.residual_rms_m
    if rms > cfg.max_residual_rms_m:
        return f"residual RMS {rms * 1000:.1f} mm exceeds {cfg.max_residual_rms_m * 1000:.1f} mm"
    kappa = fit.max_curvature_per_m(y_lo_m, y_hi_m)
    if kappa * cfg.min_bend_radius_m > 1.0:
        return (
            f"bend radius {1000 / kappa:.0f} mm is tighter than "
            f"{cfg.min_bend_radius_m * 1000:.0f} mm"
        )
    inner = cfg.s_shape_inner_fraction
    for name, rms_q, rms_c, u0 in (
        ("y-x", fit.rms_x_m, fit.cubic_rms_x_m, fit.inflection_x_u),
        ("y-z", fit.rms_z_m, fit.cubic_rms_z_m, fit.inflection_z_u),
    ):
        if rms_q - rms_c > cfg.s_shape_gain_m and abs(u0) < inner:
            return (
                f"S shape on the {name} projection: a cubic with an inflection inside the cloud "
                f"fits {(rms_q - rms_c) * 1000:.1f} mm RMS better than the quadratic"
            )
    return ""


def check_plug_agreement(
    p1_m: np.ndarray,
    tangent: np.ndarray,
    plug_tip_m: np.ndarray | None,
    plug_axis: np.ndarray | None,
    plug_length_m: float,
    cfg: ModelingConfig,
) -> str:
    """Why the model's tip (p1, unit ``tangent`` out of the cable) does not explain the plug
    perception measured (its tip, its axis out of the cable), or "" (also when none was)."""
    t = np.asarray(tangent, dtype=float)
    if plug_axis is not None:
        a = np.asarray(plug_axis, dtype=float)
        norm = float(np.linalg.norm(a))
        if math.isfinite(norm) and norm > 1e-9:
            c = max(-1.0, min(1.0, float(a @ t) / norm))
            angle = math.degrees(math.acos(c))
            if angle > cfg.plug_axis_refuse_deg:
                return (
                    f"the model no longer fits the plug: its tangent at the tip is {angle:.0f} deg "
                    f"from the plug's measured axis (at most {cfg.plug_axis_refuse_deg:.0f})"
                )
    if plug_tip_m is not None:
        rel = np.asarray(plug_tip_m, dtype=float) - np.asarray(p1_m, dtype=float)
        if np.all(np.isfinite(rel)):
            along = float(rel @ t)
            across = float(np.linalg.norm(rel - along * t))
            if across > cfg.plug_tip_refuse_m or along > plug_length_m + cfg.plug_tip_refuse_m:
                return (
                    f"the model no longer fits the plug: the measured plug tip is "
                    f"{across * 1000:.0f} mm across and {along * 1000:.0f} mm along its tangent "
                    f"line from p1 (at most {cfg.plug_tip_refuse_m * 1000:.0f} mm across)"
                )
    return ""
