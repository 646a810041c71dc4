"""The target socket's pose from one head-camera frame (paper III-A): a pure function.

Steps: validate the frame; RANSAC wall plane (``wall_plane``; when no plane covers enough of
the view, as in a furnished room, each candidate hole gets the plane fitted around it); Hough
circles with the pixel
radius range derived from the metric one at the wall's depths; score every circle by the rule of
``socket_candidates``; the best plausible one, unless a second distinct hole is nearly as good
(ambiguous: not found); refine its centre to sub-pixel; depth from the rim: the centre's ray
meets the rim's plane (parallel to the wall at the rim points' median height, a robust estimate
that a hole without returns does not disturb); the
``target_socket`` frame: x = the wall normal out of the wall, y horizontal
(``schemas.geometry.frame_from_x_axis``), in world.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from drivers.protocol import RGBDFrame
from schemas.geometry import frame_from_x_axis
from service.perception.camera_geometry import frame_problem, valid_depth
from service.perception.config import SocketConfig
from service.perception.socket_candidates import (
    Candidate,
    candidates,
    refine_center,
    rim_point,
    score_circle,
)
from service.perception.wall_plane import WallPlane, fit_wall_plane, local_wall_plane


@dataclass(frozen=True)
class SocketEstimate:
    """The result of :func:`estimate_socket_pose`.

    T_world_socket: the ``target_socket`` frame (origin: the hole centre on the rim's plane).
    position_on_plane_m: that centre projected onto the fitted wall plane (world). normal: the
    wall normal out of the wall (world). The frame is that of ``frame.T_world_camera``: pass the
    identity to get everything in the camera frame. confidence: the winner's score times
    (1 − 0.5 × runner-up score / winner score). candidates: every Hough circle, best first.
    """

    found: bool
    reason: str = ""
    T_world_socket: np.ndarray | None = None
    position_on_plane_m: np.ndarray | None = None
    normal: np.ndarray | None = None
    pixel_uv: tuple[float, float] | None = None
    radius_px: float | None = None
    depth_m: float | None = None
    confidence: float = 0.0
    inlier_ratio: float = 0.0
    candidates: list[Candidate] = field(default_factory=list)


def radius_range_px(plane: WallPlane, fx: float, cfg: SocketConfig) -> tuple[int, int]:
    """Hough's pixel radius range: r_px = f r_m / Z over the wall's depth span (paper eq. 1)."""
    z_near, z_far = plane.depth_range_m
    lo = int(np.floor(fx * cfg.hole_radius_min_m / max(z_far, 1e-3)))
    hi = int(np.ceil(fx * cfg.hole_radius_max_m / max(z_near, 1e-3)))
    return max(lo, 2), max(hi, max(lo, 2) + 1)


def estimate_socket_pose(
    frame: RGBDFrame, cfg: SocketConfig, prior_m: np.ndarray | None = None
) -> SocketEstimate:
    """The target socket's pose from one head-camera frame, or not-found with the reason.

    prior_m: where the target was found before (world, e.g. the last published estimate). It only
    settles ambiguity: of two nearly equal holes (both sockets empty once the plug is out), the
    one within ``prior_radius_m`` of the prior wins; a clear winner is never overridden."""
    problem = frame_problem(frame)
    if problem:
        return SocketEstimate(found=False, reason=f"bad frame: {problem}")
    gray = cv2.cvtColor(frame.color, cv2.COLOR_RGB2GRAY)
    if int(gray.max()) - int(gray.min()) < 255 * cfg.min_contrast:
        return SocketEstimate(found=False, reason="blank color image (no contrast)")
    depth = np.asarray(frame.depth_m, dtype=np.float32)
    k, T_wc = frame.intrinsics, np.asarray(frame.T_world_camera, dtype=float)
    plane = fit_wall_plane(depth, k, T_wc[:3, :3], cfg)
    if isinstance(plane, str):
        return _local_planes(gray, depth, k, T_wc, cfg, prior_m, plane)
    circles = candidates(gray, radius_range_px(plane, k.fx, cfg), cfg)
    if len(circles) == 0:
        return SocketEstimate(
            found=False, reason="no circle found", inlier_ratio=plane.inlier_ratio
        )
    cands = sorted(
        (score_circle(u, v, r, gray, depth, k, plane, cfg) for u, v, r in circles),
        key=lambda c: -c.score,
    )
    if prior_m is not None:
        cands = _prior_first(cands, np.asarray(prior_m, float), T_wc, cfg)
    return _choose(cands, gray, k, T_wc, plane, cfg)


def _local_planes(gray, depth, k, T_wc, cfg: SocketConfig, prior_m, why: str) -> SocketEstimate:
    """No plane over the view (``why``): every candidate hole against the wall plane fitted
    around it (``local_wall_plane``); the winner's plane is its frame's."""
    ok = valid_depth(depth, cfg.depth_min_m, cfg.depth_max_m)
    if ok.sum() < cfg.plane_min_points:
        return SocketEstimate(found=False, reason=why)
    z_lo, z_hi = np.percentile(depth[ok], [5, 95])
    lo = max(int(np.floor(k.fx * cfg.hole_radius_min_m / max(z_hi, 1e-3))), 2)
    hi = max(int(np.ceil(k.fx * cfg.hole_radius_max_m / max(z_lo, 1e-3))), lo + 1)
    circles = candidates(gray, (lo, hi), cfg)
    scored, planes = [], {}
    for u, v, r in circles:
        plane = local_wall_plane(depth, k, u, v, T_wc[:3, :3], cfg)
        if plane is None:
            c = Candidate((float(u), float(v)), float(r), 0.0, "no wall plane around it")
        else:
            c = score_circle(u, v, r, gray, depth, k, plane, cfg)
            planes[id(c)] = plane
        scored.append(c)
    if not scored:
        return SocketEstimate(found=False, reason=f"{why}; no circle found")
    cands = sorted(scored, key=lambda c: -c.score)
    if prior_m is not None:
        cands = _prior_first(cands, np.asarray(prior_m, float), T_wc, cfg)
    best_plane = planes.get(id(cands[0]))
    if best_plane is None or cands[0].score <= 0:
        return SocketEstimate(
            found=False,
            reason=f"{why}; no plausible hole against a local wall plane (best: {cands[0].reason})",
            candidates=cands,
        )
    return _choose(cands, gray, k, T_wc, best_plane, cfg)


def _prior_first(cands: list[Candidate], prior_m, T_wc, cfg: SocketConfig) -> list[Candidate]:
    """The candidates with the plausible one nearest the prior (within prior_radius_m) first, its
    competitors' scores scaled so that they no longer make it ambiguous."""
    best, best_d = None, cfg.prior_radius_m
    for c in cands:
        if c.score > 0 and c.center_camera_m is not None:
            d = float(np.linalg.norm(T_wc[:3, :3] @ c.center_camera_m + T_wc[:3, 3] - prior_m))
            if d <= best_d:
                best, best_d = c, d
    if best is None:
        return cands
    cap = best.score * cfg.ambiguity_ratio * 0.999
    rest = [c if c.score < cap else replace(c, score=cap) for c in cands if c is not best]
    return [best, *rest]


def _distinct_runner_up(cands: list[Candidate]) -> Candidate | None:
    """The best plausible candidate that is not the winner's hole seen twice (centres apart by
    more than the winner's radius)."""
    best = cands[0]
    for c in cands[1:]:
        if c.score <= 0:
            return None
        if (
            np.hypot(c.pixel_uv[0] - best.pixel_uv[0], c.pixel_uv[1] - best.pixel_uv[1])
            > best.radius_px
        ):
            return c
    return None


def _choose(cands, gray, k, T_wc, plane: WallPlane, cfg: SocketConfig) -> SocketEstimate:
    best = cands[0]
    common = {"candidates": cands, "inlier_ratio": plane.inlier_ratio}
    if best.score <= 0:
        return SocketEstimate(
            found=False,
            reason=f"no plausible hole among {len(cands)} circles (best: {best.reason})",
            **common,
        )
    second = _distinct_runner_up(cands)
    if second is not None and second.score >= cfg.ambiguity_ratio * best.score:
        return SocketEstimate(
            found=False,
            reason=f"ambiguous: holes at {_px(best)} and "
            f"{_px(second)} score {best.score:.2f} and {second.score:.2f}",
            **common,
        )
    u, v = refine_center(gray, best, cfg)
    p_cam = rim_point(u, v, best.plane_distance_m, k, plane)
    if p_cam is None:
        return SocketEstimate(found=False, reason="the hole's ray misses the rim plane", **common)
    n_world = T_wc[:3, :3] @ plane.normal_camera
    p_world = T_wc[:3, :3] @ p_cam + T_wc[:3, 3]
    on_plane = T_wc[:3, :3] @ plane.project(p_cam) + T_wc[:3, 3]
    conf = best.score * (1.0 - 0.5 * (second.score / best.score if second else 0.0))
    return SocketEstimate(
        found=True,
        T_world_socket=frame_from_x_axis(n_world, p_world),
        position_on_plane_m=on_plane,
        normal=n_world,
        pixel_uv=(u, v),
        radius_px=best.radius_px,
        depth_m=float(p_cam[2]),
        confidence=float(np.clip(conf, 0, 1)),
        **common,
    )


def _px(c: Candidate) -> str:
    return f"({c.pixel_uv[0]:.0f}, {c.pixel_uv[1]:.0f})"
