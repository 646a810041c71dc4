"""The cable model from a cloud: screen, ⊃ rule, fit, check, sample, frames, grasp (III-C, III-D).

:func:`fit_cable` is the one entry point, used by the node, the offline tool and the benchmark.
It returns a :class:`CableFit` and never raises for bad data: an unusable cloud gives
``valid=False`` with the reason, and then no frame at all (never a NaN frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from schemas.base import Header, Pose
from schemas.messages import CableModel
from service.modeling.config import ModelingConfig
from service.modeling.frames import cable_frame, ee_grasp_frame, tip_frame
from service.modeling.grasp import select_grasp_index
from service.modeling.polyfit import fit_two_planes
from service.modeling.prepare import prepare_points
from service.modeling.sampling import arc_lengths_m, sample_along_y
from service.modeling.surface import surface_to_axis
from service.modeling.tip import (
    blend_plug_axis,
    tip_min_points,
    tip_origin_m,
    tip_point_and_direction,
)
from service.modeling.validity import check_fit, check_plug_agreement, screen_points


@dataclass
class CableFit:
    """The model of one cloud. Frames are (4, 4) world transforms, None when not available.

    reason: why the model is invalid; on a valid model, notes (the ⊃ rule was applied, no sample
    lies in the grasp window). point_count: points the fit used.
    """

    valid: bool
    reason: str
    profile: str
    point_count: int = 0
    a: np.ndarray = field(default_factory=lambda: np.zeros(3))
    b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    samples_m: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    arc_lengths_m: np.ndarray = field(default_factory=lambda: np.empty(0))
    T_world_tip: np.ndarray | None = None
    grasp_index: int = -1
    grasp_arc_length_m: float = 0.0
    T_world_grasp: np.ndarray | None = None
    T_world_ee_grasp: np.ndarray | None = None
    residual_rms_m: float = 0.0


class _Refused(Exception):
    """The fit does not explain the measured plug (the reason is the message)."""


def _chord_directions(samples_m: np.ndarray) -> np.ndarray:
    """The paper's l_i: the unit chord from p_i+1 to p_i is the tangent at p_i (the last
    sample takes the chord before it), pointing towards the tip (towards smaller y)."""
    d = samples_m[:-1] - samples_m[1:]
    d = np.vstack([d, d[-1:]])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _tip(fit, y_lo, samples, dirs, cfg: ModelingConfig, prof, hint, camera, axis):
    """(T_world_tip, "") or (None, why the model does not explain the measured plug:
    ``validity.check_plug_agreement``). T_world_tip: x from the tip's own refit
    (``service.modeling.tip``), or the paper's chord l_1 when ``tangent`` is ``chord``,
    blended with the plug's measured ``axis`` when there is one (``blend_plug_axis``); p1
    moved to the axis when the camera is known; the origin at the plug's tip
    (``tip_origin_m``)."""
    if cfg.tangent == "chord":
        p1, out_dir = samples[0], dirs[0]
    else:
        p1, out_dir = tip_point_and_direction(fit, y_lo)
    if camera is not None and prof.cable_radius_m > 0:
        p1 = surface_to_axis(p1[None], out_dir[None], camera, prof.cable_radius_m)[0]
    tip_hint = hint if cfg.use_plug_tip else None
    reason = check_plug_agreement(p1, out_dir, tip_hint, axis, prof.plug_length_m, cfg)
    if reason:
        return None, reason
    out_dir = blend_plug_axis(out_dir, axis, cfg)
    return tip_frame(tip_origin_m(p1, out_dir, prof, cfg, hint), out_dir, 0.0), ""


def _thin(xyz: np.ndarray, count: int) -> np.ndarray:
    """Every k-th point (a uniform stride, k = ceil(N / count)), plus the two extreme-y points:
    the observed extent, and so p1, stays that of the whole cloud."""
    stride = -(-xyz.shape[1] // count)
    ends = [int(np.argmin(xyz[1])), int(np.argmax(xyz[1]))]
    return np.concatenate([xyz[:, ::stride], xyz[:, ends]], axis=1)


def _frames(out: CableFit, fit, cfg: ModelingConfig, prof, hint, camera, axis) -> list[str]:
    """Samples, arc lengths, the tip, the grasp into ``out``; returns notes."""
    y_lo = fit.center_m - fit.scale_m
    samples, dirs = sample_along_y(fit, cfg.sample_count)
    if cfg.tangent == "chord":
        dirs = _chord_directions(samples)
    out.T_world_tip, reason = _tip(fit, y_lo, samples, dirs, cfg, prof, hint, camera, axis)
    if reason:
        raise _Refused(reason)
    if camera is not None and prof.cable_radius_m > 0:
        samples = surface_to_axis(samples, dirs, camera, prof.cable_radius_m)
    out.samples_m, out.arc_lengths_m = samples, arc_lengths_m(samples, prof.plug_length_m)
    k = select_grasp_index(out.arc_lengths_m, prof.d_min_m, prof.d_max_m)
    if k < 0:
        return [
            f"no sample with d_s in [{prof.d_min_m}, {prof.d_max_m}] m "
            f"(the samples reach {out.arc_lengths_m[-1]:.3f} m)"
        ]
    out.grasp_index, out.grasp_arc_length_m = k, float(out.arc_lengths_m[k])
    out.T_world_grasp = cable_frame(samples[k], dirs[k])
    out.T_world_ee_grasp = ee_grasp_frame(samples[k], dirs[k])
    return []


def fit_cable(
    points_m: np.ndarray,
    cfg: ModelingConfig,
    profile: str | None = None,
    plug_tip_m: np.ndarray | None = None,
    camera_position_m: np.ndarray | None = None,
    plug_direction: np.ndarray | None = None,
) -> CableFit:
    """The cable model of ``points_m`` ((N, 3) world points, the plug's removed) for the cable
    ``profile`` (the config's default when None). ``plug_tip_m``, when perception
    identified the plug, chooses the cluster and the branch the ⊃ rule keeps and places the
    tip; ``camera_position_m`` moves the samples from the visible surface to the axis;
    ``plug_direction``, the plug's measured axis (out of the cable), is blended into the tip's x
    (``service.modeling.tip.blend_plug_axis``)."""
    name = cfg.default_profile if profile is None else profile
    if name not in cfg.profiles:
        reason = f"unknown cable profile {name!r}, expected one of {sorted(cfg.profiles)}"
        return CableFit(False, reason, name)
    prof = cfg.profiles[name]
    xyz, reason, bounds = screen_points(points_m, cfg)
    if reason:
        return CableFit(False, reason, name)
    if cfg.max_fit_points and xyz.shape[1] > cfg.max_fit_points:
        xyz, bounds = _thin(xyz, cfg.max_fit_points), None
    hint = None if plug_tip_m is None else np.asarray(plug_tip_m, dtype=float)
    camera = None if camera_position_m is None else np.asarray(camera_position_m, dtype=float)
    xyz, note, reason = prepare_points(xyz, cfg, hint, bounds)
    if reason:
        return CableFit(False, reason, name, point_count=xyz.shape[1])
    fit = fit_two_planes(
        xyz, cfg.tip_window_m if cfg.tangent != "chord" else 0.0, tip_min_points(cfg)
    )
    reason = check_fit(fit, fit.center_m - fit.scale_m, fit.center_m + fit.scale_m, cfg)
    a, b = fit.paper_coefficients()
    out = CableFit(False, reason, name, xyz.shape[1], a, b, residual_rms_m=fit.residual_rms_m)
    if reason:
        return out
    axis = None if plug_direction is None else np.asarray(plug_direction, dtype=float)
    try:
        notes = ([note] if note else []) + _frames(out, fit, cfg, prof, hint, camera, axis)
    except _Refused as e:
        return CableFit(False, str(e), name, xyz.shape[1], a, b, residual_rms_m=fit.residual_rms_m)
    if not _all_finite(out.samples_m, out.T_world_tip, out.T_world_grasp, out.T_world_ee_grasp):
        return CableFit(False, "the model produced a non-finite frame", name, xyz.shape[1], a, b)
    out.valid, out.reason = True, "; ".join(notes)
    return out


def _all_finite(*arrays: np.ndarray | None) -> bool:
    """No NaN or inf in any of the arrays (None: absent). One pass over them all: their sum is
    finite exactly when every entry is (the entries here are metres and unit vectors, so the
    sum cannot overflow; if it ever did, the model would be rejected, never a NaN passed)."""
    total = 0.0
    for a in arrays:
        if a is not None:
            total += float(a.sum())  # the method: np.sum's Python wrapper costs as much again
    return math.isfinite(total)


def _pose(T: np.ndarray | None) -> Pose | None:
    return None if T is None else Pose.from_matrix(T)


def to_message(
    fit: CableFit,
    stamp_ns: int,
    cloud_stamp_ns: int,
    plug_tip_m: tuple[float, float, float] | None = None,
) -> CableModel:
    """The ``model/cable`` message of a fit (header stamp: when it was made); ``plug_tip_m``:
    perception's measured plug tip of the cloud, carried with the model."""
    return CableModel(
        header=Header(stamp_ns=stamp_ns),
        valid=fit.valid,
        reason=fit.reason,
        cloud_stamp_ns=cloud_stamp_ns,
        profile=fit.profile,
        a=tuple(float(v) for v in fit.a),
        b=tuple(float(v) for v in fit.b),
        samples_m=np.asarray(fit.samples_m, dtype=np.float64),
        arc_lengths_m=np.asarray(fit.arc_lengths_m, dtype=np.float64),
        T_world_tip=_pose(fit.T_world_tip),
        grasp_index=fit.grasp_index,
        grasp_arc_length_m=fit.grasp_arc_length_m,
        T_world_grasp=_pose(fit.T_world_grasp),
        T_world_ee_grasp=_pose(fit.T_world_ee_grasp),
        residual_rms_m=fit.residual_rms_m,
        point_count=fit.point_count,
        plug_tip_m=plug_tip_m,
    )


def to_json(fit: CableFit) -> dict:
    """The offline tool's JSON form (see ``service/cli/model.py``)."""

    def pose(T: np.ndarray | None) -> dict | None:
        p = _pose(T)
        return (
            None
            if p is None
            else {"position_m": list(p.position_m), "quat_xyzw": list(p.quat_xyzw)}
        )

    grasp = pose(fit.T_world_grasp)
    if grasp is not None:
        grasp = {"index": fit.grasp_index, "arc_length_m": fit.grasp_arc_length_m, **grasp}
    return {
        "valid": fit.valid,
        "reason": fit.reason,
        "profile": fit.profile,
        "point_count": fit.point_count,
        "a": [float(v) for v in fit.a],
        "b": [float(v) for v in fit.b],
        "samples_m": np.asarray(fit.samples_m).tolist(),
        "arc_lengths_m": np.asarray(fit.arc_lengths_m).tolist(),
        "tip": pose(fit.T_world_tip),
        "grasp": grasp,
        "ee_grasp": pose(fit.T_world_ee_grasp),
        "residual_rms_m": fit.residual_rms_m,
    }
