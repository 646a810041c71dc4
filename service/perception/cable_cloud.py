"""The cable's point cloud from one wrist-camera frame (paper III-B): a pure function.

Steps: validate the frame; the detector's boxes, best first, up to MAX_BOXES, until one holds at
least ``min_points`` cable pixels (a dark region without depth returns, e.g. a black
background, is not the cable) and the plug (when the gripper hides the cable's middle, the
cable shows as two pieces, and the one that ends in the plug is the one the model needs; without
a plug anywhere the first cloud found is taken). Inside the box: the cable's pixels
(``cable_pixels``: dark, with depth, cut at depth edges, the large pieces) in the paper's order
(top to bottom, left to right: row-major, as ``np.nonzero`` returns them); the center pixel is
the middle one of that list; deproject those pixels only (eq. 1) and map them to world; a
pass-through box in world around the center pixel's point keeps the cable's points; the plug's
points are split off (``cable_plug``); a cloud larger than ``max_points`` is thinned by a
uniform stride. While the gripper holds the cable (the jaws' pose given), only the points
attached to the jaws in space are kept before the center pixel is taken (``held_stretch``: a
dark object beside the held cable in the image lies behind it), and the plug is looked for at
the end farthest from the jaws.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from itertools import islice
from typing import Any

import cv2
import numpy as np

from drivers.protocol import Intrinsics, RGBDFrame
from service.perception import pixel_kernels as pk
from service.perception.cable_instances import CableChoice, Candidate
from service.perception.cable_pixels import cable_pixels, uses_mask
from service.perception.cable_plug import PlugEstimate, PlugView, split_plug
from service.perception.camera_geometry import frame_problem
from service.perception.config import CableConfig
from service.perception.detectors.classical import (
    ClassicalCableDetector,
    iter_candidate_detections,
)
from service.perception.detectors.protocol import CableDetector, Detection
from service.perception.held_plug_pixels import with_plug_pixels
from service.perception.held_stretch import held_stretch
from service.perception.scratch import scratch

MAX_BOXES = 3  # detections tried, best first
PINHOLE_PX = 3  # the body's holes this wide or narrower are filled (body_outline)
_PINHOLE_WINDOW = np.ones((PINHOLE_PX, PINHOLE_PX), np.uint8)
CROP_MARGIN_PX = 48  # exact for local radii below 0.955 x 48 = 45.8 px (distance_at)
CHAMFER_A_3 = 0.955  # OpenCV's 3x3 DIST_L2 step along a row or column


@dataclass(frozen=True)
class CableEstimate:
    """points_m: (N, 3) float32 cable points in world (the plug's removed); box_uv: the box used
    (u0, v0, u1, v1) [px]; center_pixel_uv / center_m: the paper's center pixel and its point
    (world); plug: where the plug was identified, or None; dark_pixel_count: before filtering."""

    found: bool
    reason: str = ""
    points_m: np.ndarray | None = None
    box_uv: tuple[float, float, float, float] | None = None
    box_score: float = 0.0
    center_pixel_uv: tuple[int, int] | None = None
    center_m: np.ndarray | None = None
    plug: PlugEstimate | None = None
    dark_pixel_count: int = 0
    choice: CableChoice | None = None  # the classical detector's decision (overlay, continuity)

    @property
    def cable_2d(self) -> Candidate | None:
        """The chosen cable in the image (skeleton, polarity) when found by the classical
        detector: the next frame's ``prior``."""
        return self.choice.chosen if self.choice is not None and self.found else None


def _box_pixels(det: Detection, w: int, h: int) -> tuple[int, int, int, int] | None:
    u0, v0, u1, v1 = det.box_uv
    if not np.all(np.isfinite(det.box_uv)):
        return None
    iu0, iv0 = max(int(np.floor(u0)), 0), max(int(np.floor(v0)), 0)
    iu1, iv1 = min(int(np.ceil(u1)), w), min(int(np.ceil(v1)), h)
    return (iu0, iv0, iu1, iv1) if iu1 > iu0 and iv1 > iv0 else None


def axis_points_world(
    u: np.ndarray,
    v: np.ndarray,
    z_m: np.ndarray,
    k: Intrinsics,
    T: np.ndarray,
    radius_m: float,
    u0: int = 0,
    v0: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """((3, N) world points, (N,) their camera depths) of pixels (u + u0, v + v0) (integer
    arrays: a box's pixels and its origin) at depths z [m], each moved onto the axis of a tube
    of radius ``radius_m``.

    Deprojection (eq. 1 inverted): the pixel's ray d = ((u - cx) / fx, (v - cy) / fy, 1), the
    point Z d. A camera sees the near side of the cable, ``radius_m`` in front of the axis along
    each pixel's viewing ray (exact at the silhouette's centre line, within radius·(1 - cos)
    elsewhere), so every point moves that far on along its ray: Z d (1 + radius / (Z |d|)) =
    (Z + radius / |d|) d; without this the model sits a radius too near the camera. World:
    R p + t. One compiled pass over the points (``pixel_kernels.axis_points``).
    """
    z = np.ascontiguousarray(z_m, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    fx, fy, cx, cy = float(k.fx), float(k.fy), float(k.cx), float(k.cy)
    return pk.axis_points(u, v, int(u0), int(v0), z, cx, cy, fx, fy, T[:3, :3], T[:3, 3], radius_m)


def distance_at(
    mask: np.ndarray, u: np.ndarray, v: np.ndarray, outline: bool = False
) -> np.ndarray:
    """``cv2.distanceTransform(mask, DIST_L2, 3)`` at pixels (u, v) (float32), computed on their
    bounding rectangle widened by CROP_MARGIN_PX (clipped to the mask) only; ``outline``: of the
    mask with its pinholes filled (:func:`body_outline`), which is then made only on that
    rectangle and the closing's reach around it (a copy: ``mask`` is left as it is, unless the
    whole mask is needed).

    Exact: OpenCV treats the image's outside as far (not as zero), and the 3x3 mask's distance
    is the chamfer distance a·(max - min) + b·min of |du|, |dv| (a = 0.955, b = 1.3693) to the
    nearest zero, >= a·max(|du|, |dv|). A value below a·margin in the crop is therefore the
    distance to a zero within the margin, which the crop holds along with its shortest path, so
    the whole mask's value is the same (to float rounding); a larger value anywhere: the whole
    mask is transformed. The profile needs the pixels near the cable's end: a third of the box.
    A closing's value at a pixel depends on the pixels within PINHOLE_PX - 1 of it, and OpenCV's
    border is neutral for it: the rectangle's closed pixels are the whole mask's.
    """
    h, w = mask.shape
    m = CROP_MARGIN_PX
    if len(u) == 0:
        return np.zeros(0, np.float32)
    x0, y0 = max(int(u.min()) - m, 0), max(int(v.min()) - m, 0)
    x1, y1 = min(int(u.max()) + m + 1, w), min(int(v.max()) + m + 1, h)
    crop = mask[y0:y1, x0:x1]
    if outline:
        g = PINHOLE_PX - 1
        gx0, gy0, gx1, gy1 = max(x0 - g, 0), max(y0 - g, 0), min(x1 + g, w), min(y1 + g, h)
        closed = scratch("body_closed", (gy1 - gy0, gx1 - gx0), np.uint8)
        body_outline(mask[gy0:gy1, gx0:gx1], closed)
        crop = closed[y0 - gy0 : y1 - gy0, x0 - gx0 : x1 - gx0]
    dist = scratch("body_distance", crop.shape, np.float32)
    cv2.distanceTransform(crop, cv2.DIST_L2, 3, dst=dist)
    r = dist[v - y0, u - x0]
    if r.max() >= CHAMFER_A_3 * m and crop.shape != mask.shape:
        if outline:
            body_outline(mask)
        return distance_at_whole(mask, u, v)
    return r


def distance_at_whole(mask: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``cv2.distanceTransform(mask, DIST_L2, 3)`` at pixels (u, v), over the whole mask."""
    dist = scratch("body_distance", mask.shape, np.float32)
    cv2.distanceTransform(mask, cv2.DIST_L2, 3, dst=dist)
    return dist[v, u]


def body_outline(body: np.ndarray, dst: np.ndarray | None = None) -> None:
    """Fill the dark body's pinholes (a ``PINHOLE_PX`` closing; in place, or into ``dst``): a
    plug or cable pixel painted out (a depth dropout while the gripper holds the cable,
    ``node.mask_arm``) or lit by a highlight is inside the silhouette, and a distance transform
    would take it for an edge: the held black plug, a third of its returns dropped, measured a
    third thinner than it is and was no longer told from the cable by its thickness
    (``cable_plug``)."""
    cv2.morphologyEx(body, cv2.MORPH_CLOSE, _PINHOLE_WINDOW, dst=body if dst is None else dst)


def center_index(n: int) -> int:
    """The middle of n pixels ordered top to bottom, left to right (the paper's center pixel)."""
    return n // 2


def extract_cable_cloud(
    frame: RGBDFrame,
    detector: CableDetector,
    cfg: CableConfig,
    prior: Candidate | None = None,
    T_world_jaws: np.ndarray | None = None,
) -> CableEstimate:
    """The cable's cloud from one frame, or not-found with the reason. ``prior``: the previous
    frame's cable in the image (``CableEstimate.cable_2d``), for a detector that chooses by
    continuity (the classical one). ``T_world_jaws``: the end effector's pose while the
    gripper holds the cable: the cloud is then the held stretch attached to the jaws
    (``held_stretch``) and the plug its end farthest from them."""
    problem = frame_problem(frame)
    if problem:
        return CableEstimate(found=False, reason=f"bad frame: {problem}")
    choice = None
    if isinstance(detector, ClassicalCableDetector):
        choice = detector.find(frame, prior)
        if not choice.found:
            return CableEstimate(found=False, reason=choice.reason, choice=choice)
        pairs = iter_candidate_detections(frame.color, choice)
        if T_world_jaws is not None:  # held: the plug may be wider than the detector's widest
            pairs = (  # cable (held_plug_pixels)
                (c, with_plug_pixels(frame, c, d, T_world_jaws, cfg.plug_length_m))
                for c, d in pairs
            )
    else:
        dets = detector.detect(frame.color)[:MAX_BOXES]
        if not dets:
            return CableEstimate(found=False, reason="detector found no cable")
        pairs = ((None, d) for d in dets)
    first, fallback = None, None
    for cand, det in islice(pairs, MAX_BOXES):
        est = replace(_cloud_in_box(frame, det, cfg, T_world_jaws), choice=_taken(choice, cand))
        if est.found and (est.plug is not None or not cfg.remove_plug):
            return est
        first = first or est
        fallback = fallback or (est if est.found else None)
    best = fallback or first
    if best is None:
        return CableEstimate(found=False, reason="no candidate to take a cloud from")
    return best


def _taken(choice: CableChoice | None, cand: Candidate | None) -> CableChoice | None:
    """``choice`` with the candidate whose cloud the estimate holds as its chosen cable: the
    next frame's prior must be the cable taken (the one ending in its plug), not the detector's
    first (a second cable beside it scored higher, and the next frame's region of interest
    around it then held that cable alone)."""
    if choice is None or cand is None or cand is choice.chosen:
        return choice
    return replace(choice, chosen=cand)


def _cloud_in_box(
    frame: RGBDFrame, det: Detection, cfg: CableConfig, T_world_jaws: np.ndarray | None = None
) -> CableEstimate:
    h, w = frame.depth_m.shape
    box = _box_pixels(det, w, h)
    common: dict[str, Any] = {
        "box_uv": tuple(float(b) for b in det.box_uv),
        "box_score": float(det.score),
    }
    if box is None:
        return CableEstimate(found=False, reason=f"box {det.box_uv} outside the image", **common)
    u0, v0, u1, v1 = box
    gray = None  # the dark threshold's input, needed without the detector's pixels only
    if not uses_mask(det.mask, (v1 - v0, u1 - u0)):
        gray = scratch("box_gray", (v1 - v0, u1 - u0), np.uint8)
        cv2.cvtColor(frame.color[v0:v1, u0:u1], cv2.COLOR_RGB2GRAY, dst=gray)
    z_box = frame.depth_m[v0:v1, u0:u1]
    px = cable_pixels(gray, z_box, cfg, det.mask)
    uu, vv = px.uu, px.vv
    if len(vv) < cfg.min_points:
        return CableEstimate(
            found=False,
            reason=f"{len(vv)} dark pixels with depth in the box, need {cfg.min_points}",
            dark_pixel_count=len(vv),
            **common,
        )
    T = np.asarray(frame.T_world_camera, dtype=np.float64)
    z_px = pk.depth_at_pixels(z_box, uu, vv) if px.z_m is None else px.z_m
    p, z_axis = axis_points_world(uu, vv, z_px, frame.intrinsics, T, cfg.axis_offset_m, u0, v0)
    if T_world_jaws is not None:
        on = held_stretch(p, T_world_jaws)
        if len(on) < cfg.min_points:
            return CableEstimate(
                found=False,
                reason=(
                    f"holding the cable, but {len(on)} of the box's {len(vv)} points are "
                    f"attached to the jaws, need {cfg.min_points}"
                ),
                dark_pixel_count=len(vv),
                **common,
            )
        off = np.ones(len(vv), bool)
        off[on] = False
        px.body[vv[off], uu[off]] = 0  # the thickness profile is the held stretch's alone
        uu, vv, p, z_axis = uu.take(on), vv.take(on), p.take(on, axis=1), z_axis.take(on)
    m = center_index(len(vv))
    center = p[:, m].copy()
    hx, hy, hz = cfg.passthrough_half_m  # per coordinate row: contiguous, no (N, 3) temporaries
    keep = (np.abs(p[0] - center[0]) <= hx) & (np.abs(p[1] - center[1]) <= hy)
    keep &= np.abs(p[2] - center[2]) <= hz
    idx = np.flatnonzero(keep)  # take by index: boolean row selection is 3x slower
    pts, plug = np.ascontiguousarray(p.take(idx, axis=1).T), None
    if cfg.remove_plug:
        # local radius of a kept pixel: distance to the dark body's edge, in metres (r_px Z / f);
        # the edge is the silhouette's outline: its pinholes are not edges (body_outline)
        uk, vk, scale = uu.take(idx), vv.take(idx), z_axis.take(idx) / frame.intrinsics.fx

        def radius_m(i: np.ndarray) -> np.ndarray:
            return distance_at(px.body, uk.take(i), vk.take(i), True) * scale.take(i)

        view = PlugView(frame.depth_m, frame.intrinsics, T)
        jaws_m = None if T_world_jaws is None else np.asarray(T_world_jaws)[:3, 3]
        pts, plug = split_plug(pts, radius_m, cfg, view, jaws_m)
    return _finish(pts, plug, (int(uu[m] + u0), int(vv[m] + v0)), center, len(vv), common, cfg)


def _finish(pts, plug, center_px, center, n_dark, common, cfg: CableConfig) -> CableEstimate:
    if len(pts) > cfg.max_points:
        pts = pts[:: int(np.ceil(len(pts) / cfg.max_points))]
    if len(pts) < cfg.min_points:
        return CableEstimate(
            found=False,
            reason=f"{len(pts)} cable points after the pass-through filter, need {cfg.min_points}",
            dark_pixel_count=n_dark,
            **common,
        )
    return CableEstimate(
        found=True,
        points_m=pts.astype(np.float32),
        center_pixel_uv=center_px,
        center_m=center,
        plug=plug,
        dark_pixel_count=n_dark,
        **common,
    )
