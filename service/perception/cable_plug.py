"""Telling the plug from the cable in the cable's point cloud.

The plug is rigid, thicker than the cable, and at the cable's end nearest the wall: the end with
the smallest world y (the cable runs from the wall towards the robot). While the gripper holds
the cable, the cloud is the held stretch (``held_stretch``) and the plug is at its end farthest
from the jaws, wherever the hand has turned it. Rule:

1. the end: the point with the smallest y (held: the largest distance from the jaws' centre)
   among those with at least 10 points within 5 mm (stray points are not an end); the plug's
   axis a: the principal direction of the points within ``plug_length_m`` (L, in y; held: in
   distance from the jaws) of it and within 2 L of it, oriented out of the cable (towards the
   end);
   d = distance from the end's extreme along a, d >= 0 into the cable (0 for points beyond);
1b. held: the points before a stretch of 0.3 L or more of empty bins (step 2's, fewer than 3
   points) along d, after a filled one within L of the end, are detached from the cable (a plug
   is moulded onto it; held in front of a socket, the bore of its hole, dark and ranged, was
   taken for the held stretch's end): they are dropped and step 1 runs again on the rest;
2. a thickness profile along d: in bins of L/10, the largest local radius of the points' pixels
   (the distance transform of the dark mask at the pixel, in metres: r_px Z / f; the medial axis
   carries the object's radius, whatever the bending and the depth noise); the plug's thickness
   w_p is the median over d in [0.1 L, 0.7 L], the cable's w_c over d in [1.5 L, 2.5 L]. A
   thin cable has few depth returns (a sensor drops them along a silhouette a few pixels wide:
   a 3 mm cable keeps one pixel in five or ten), so its bins hold fewer than 3 points each; then
   w_c is the median of the largest radius of each run of 3 consecutive points along d in that
   range (the same local maximum over a stretch holding 3 points instead of a fixed bin);
3. the plug is identified when w_p >= ``plug_width_ratio`` × w_c (an end that the pass-through
   box cut off is just cable: no step in thickness); ratio 0 accepts without a profile;
4. its length: the first bin past 0.5 L whose thickness falls below sqrt(w_p w_c) (halfway
   between the two on the ratio scale the plug is identified by: a plug several times thicker
   than its cable keeps its thinner back, a face plate wider than its body no longer moves
   the end onto the body), kept within [0.5 L, 1.5 L] (L when the profile has no such bin);
   the plug is every point with d below it.

The plug's tip, along its axis line (through its points' centroid; :func:`front_of_plug`):

5. the front: the ``FRONT_RANK``-th furthest plug point along a (one noisy depth return is
   not the front), the ``FRONT_RANK_CUT``-th when the nose is hidden (step 7: a socket's face
   cuts the plug along a whole edge of points);
6. perception moved every point ``axis_offset_m`` away from the camera along its ray
   (``cable_cloud.axis_points_world``); the front point moved by axis_offset_m · cos θ along a
   (θ between the ray and a): undone;
7. a round nose (radius R = ``plug_nose_radius_m``) seen from behind at θ shows its silhouette
   R sin θ beyond the point the plug seats with (the frame's origin): removed when the nose is
   free. Seated in a socket, the nose is inside it and the socket's face, which stands in front
   of where the nose would be, is the visible front: nothing to remove. Which of the two is
   decided from the depth image (:func:`nose_occluded`): the pixel of the point R beyond the
   front along a shows a surface nearer than that point (the socket's face, 12-33 mm nearer in
   the simulator's seated scenes) or farther (the wall behind a held plug, >= 15 cm).
8. the plug is thicker than the cable: perception moved its points onto the cable's axis depth
   (``axis_offset_m``, the cable's radius), so before steps 5-7 they go the rest of the way
   along their rays, to the plug's measured radius w_p (:func:`onto_plug_axis`), and step 6
   undoes w_p. Without it the tip sat (w_p - axis_offset_m) and more towards the camera: 4-5 mm
   of lateral error on the simulator's HDMI plug (radius 7 mm), 1-3 mm after.

9. the plug's direction (``PlugEstimate.direction``): with a view and a profile, each point is
   moved onto the axis by its own cross-section's radius, (π/4) R / sin θ along its ray
   (:func:`service.perception.plug_axis.plug_axis`: the plug's radius changes along it, and one
   radius tilted the HDMI plug's axis by ~2° towards the camera); the tip (steps 5-8) stays on
   the axis line of step 8's points.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drivers.protocol import Intrinsics
from service.perception import plug_kernels as pk
from service.perception.config import CableConfig
from service.perception.plug_axis import plug_axis, principal_axis, section_radii_m

MIN_SEGMENT_POINTS = 10
# held: an empty stretch this many plug lengths long along the axis near the end detaches what
# lies beyond it (step 1b)
DETACHED_GAP_LENGTHS = 0.3
BINS_PER_LENGTH = 10
# the farthest points looked at for a dense end: a held plug seen at a metre through a sensor that
# loses a third of the returns on black plastic (and more along its outline) has no point with
# 10 neighbours among its 64 farthest, but has among its 128
END_CANDIDATES = 128
_ONES = np.ones(3)
DENSE_RADIUS_M = 0.005
DENSE_NEIGHBOURS = 10
PROFILE_BINS = int(2.5 * BINS_PER_LENGTH) + 1  # the thickness profile's bins (to 2.5 L)
SPARSE_RUN = 3  # points per run of a sparse cable's thickness (as a bin's minimum)
# The front is the FRONT_RANK-th furthest point along the axis: a free round nose has few points
# near its extreme, a front cut by a socket's face has a whole edge of them.
FRONT_RANK = 2
FRONT_RANK_CUT = 5
OCCLUDER_MARGIN_M = 0.005  # a surface this much nearer than the probe point hides the nose


@dataclass(frozen=True)
class PlugEstimate:
    """tip_m: the plug's tip end (world); direction: its axis pointing out of the cable (unit);
    length_m: its measured length; width_ratio: plug thickness / cable thickness (nan without a
    profile); point_count: points removed as the plug."""

    tip_m: np.ndarray
    direction: np.ndarray
    length_m: float
    width_ratio: float
    point_count: int
    nose_occluded: bool | None = None  # None: no view to tell (no nose correction)


@dataclass(frozen=True)
class PlugView:
    """What the tip estimate needs of the frame: the depth image (the whole frame's, metres,
    0/NaN where no return), its intrinsics and T_world_camera."""

    depth_m: np.ndarray
    intrinsics: Intrinsics
    T_world_camera: np.ndarray

    @property
    def camera_position_m(self) -> np.ndarray:
        return np.asarray(self.T_world_camera, dtype=float)[:3, 3]

    def depth_at(self, point_m: np.ndarray) -> tuple[float, float]:
        """(depth seen at the point's pixel: median of the valid returns in a 5x5 window, nan if
        none or outside; the point's own depth) [m]."""
        T = np.asarray(self.T_world_camera, dtype=float)
        pc = (np.asarray(point_m, dtype=float) - T[:3, 3]) @ T[:3, :3]
        k = self.intrinsics
        if pc[2] <= 0:
            return float("nan"), float(pc[2])
        u = int(round(pc[0] / pc[2] * k.fx + k.cx))
        v = int(round(pc[1] / pc[2] * k.fy + k.cy))
        h, w = self.depth_m.shape
        if not (0 <= u < w and 0 <= v < h):
            return float("nan"), float(pc[2])
        patch = self.depth_m[max(v - 2, 0) : v + 3, max(u - 2, 0) : u + 3].ravel()
        return _median(np.where(patch > 0, patch, np.nan)), float(pc[2])


def nose_occluded(front_m: np.ndarray, axis: np.ndarray, radius_m: float, view: PlugView) -> bool:
    """True when a surface stands in front of the point ``radius_m`` beyond the plug's visible
    front along its axis (module docstring, step 7): the nose is hidden (seated)."""
    seen, own = view.depth_at(front_m + max(radius_m, 0.005) * axis)
    return bool(np.isfinite(seen) and seen < own - OCCLUDER_MARGIN_M)


def front_of_plug(
    s: np.ndarray,
    c: np.ndarray,
    a: np.ndarray,
    cfg: CableConfig,
    view: PlugView | None,
    offset_m: float | None = None,
) -> tuple[np.ndarray, bool | None]:
    """(tip, nose occluded): steps 5-7 of the module docstring; ``s``: the plug points'
    coordinates along the unit axis ``a`` from their centroid ``c``; ``offset_m``: how far the
    points were moved along their rays (``axis_offset_m`` when None)."""
    n = len(s)
    ranked = np.partition(s, [n - min(FRONT_RANK_CUT, n), n - min(FRONT_RANK, n)])
    front = c + a * float(ranked[n - min(FRONT_RANK, n)])
    if view is None:
        return front, None
    R = cfg.plug_nose_radius_m
    occluded = nose_occluded(front, a, R, view)
    if occluded:
        front = c + a * float(ranked[n - min(FRONT_RANK_CUT, n)])
    ray = front - view.camera_position_m
    cos = float(ray @ a) / max(float(np.linalg.norm(ray)), 1e-9)
    tip = front - a * ((cfg.axis_offset_m if offset_m is None else offset_m) * cos)
    if not occluded and R > 0:
        tip = tip - a * (R * (np.sqrt(max(0.0, 1.0 - cos * cos)) if cos > 0 else 1.0))
    return tip, occluded


def thickness_profile(radius_m: np.ndarray, d: np.ndarray, b: float, n: int) -> np.ndarray:
    """The largest local radius per bin of d (width b), n bins; nan where a bin has < 3 points."""
    return pk.thickness_profile(
        np.ascontiguousarray(radius_m, np.float64), np.ascontiguousarray(d, np.float64), b, n
    )


def end_key(p: np.ndarray, jaws_m: np.ndarray | None = None) -> np.ndarray:
    """(N,) how far each point lies from the plug's end of the cable, up to a constant: its
    world y (the cable runs from the wall towards the robot); while held (``jaws_m``, the jaws'
    centre), minus its distance from the jaws (the held stretch ends in the plug)."""
    if jaws_m is None:
        return p[:, 1]
    q = p - jaws_m
    return -np.sqrt((q * q) @ _ONES)


def cable_end(p: np.ndarray, key: np.ndarray | None = None) -> np.ndarray | None:
    """The point with the smallest ``key`` (:func:`end_key`; default world y) that has at least
    DENSE_NEIGHBOURS points within DENSE_RADIUS_M (a few stray points, e.g. another socket's
    hole peeking out from under the cable, are not the cable's end); None when no such point
    is among the END_CANDIDATES lowest."""
    q = np.ascontiguousarray(p, dtype=np.float64)
    y = np.ascontiguousarray(q[:, 1] if key is None else key, dtype=np.float64)
    i = _plug_end(q, y, 0.0, np.empty(len(q)))[0]
    return p[i] if i >= 0 else None


def _plug_end(p: np.ndarray, key: np.ndarray, reach: float, gap: np.ndarray):
    return pk.plug_end(p, key, END_CANDIDATES, DENSE_RADIUS_M, DENSE_NEIGHBOURS, reach, gap)


def _axis_from_end(
    p: np.ndarray, L: float, jaws_m: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(the plug's first axis, each point's distance d along it from the end into the cable
    (infinite far from the end), the indices with d within the thickness profile's reach)."""
    key = np.ascontiguousarray(end_key(p, jaws_m))
    gap = np.empty(len(p))
    e, m, c, S = _plug_end(p, key, L, gap)
    if e < 0 or m < MIN_SEGMENT_POINTS:
        return None
    a = pk.principal(S)
    a = a if a @ (p[e] - c) >= 0 else -a
    # only points near the end can be plug (or its profile): far ones get an infinite distance
    d = np.empty(len(p))
    reach = PROFILE_BINS * (L / BINS_PER_LENGTH)
    near = pk.along_axis(p, a, gap, DENSE_RADIUS_M**2, (3 * L) ** 2, reach, d)
    return a, d, near


def _attached_to_end(d: np.ndarray, L: float) -> np.ndarray | None:
    """Step 1b, held: the indices of the points beyond the first stretch of at least
    ``DETACHED_GAP_LENGTHS`` plug lengths along d, starting within L of the end (a plug's body
    is continuous; a thin cable's sparse bins behind it are no gap) and ending within 1.5 L,
    whose bins of the profile (L / BINS_PER_LENGTH) hold fewer than 3 points each: the
    points before it are detached from the cable (a plug is moulded onto its cable; what lies a
    gap beyond it, the bore of the socket hole the plug is held in front of, is not the cable's
    end); None when there is no such gap."""
    b = L / BINS_PER_LENGTH
    n = int(1.5 * BINS_PER_LENGTH)
    inside = d < n * b
    sparse = np.bincount((d[inside] / b).astype(np.int64), minlength=n)[:n] < 3
    run = int(np.ceil(DETACHED_GAP_LENGTHS * BINS_PER_LENGTH))
    filled = np.flatnonzero(~sparse)
    for i in range(len(filled) - 1):
        if filled[i] >= BINS_PER_LENGTH - 1:  # a plug length of body: the plug is continuous
            break
        if filled[i + 1] - filled[i] - 1 >= run:
            return np.flatnonzero(d >= filled[i + 1] * b)
    return None


def _median(x: np.ndarray) -> float:
    """Median of the finite values (nan if none); np.sort: a few values, np.median's overhead
    would dominate."""
    x = np.sort(x[np.isfinite(x)])
    n = len(x)
    return float(0.5 * (x[(n - 1) // 2] + x[n // 2])) if n else float("nan")


def _median_of(x: list[float]) -> float:
    """:func:`_median` of a list of floats (the same value)."""
    x = sorted(v for v in x if math.isfinite(v))
    n = len(x)
    return 0.5 * (x[(n - 1) // 2] + x[n // 2]) if n else float("nan")


def sparse_thickness(radius_m: np.ndarray, d: np.ndarray, lo: float, hi: float) -> float:
    """The median over runs of SPARSE_RUN consecutive points along d in [lo, hi] of each run's
    largest radius (step 2's cable thickness where bins are too sparse); nan with fewer points."""
    inside = np.flatnonzero((d >= lo) & (d <= hi))
    n_runs = len(inside) // SPARSE_RUN
    if n_runs == 0:
        return float("nan")
    r = radius_m.take(inside[np.argsort(d.take(inside))])[: n_runs * SPARSE_RUN]
    return _median(r.reshape(n_runs, SPARSE_RUN).max(axis=1))


def _plug_length(
    prof: np.ndarray, L: float, b: float, cfg: CableConfig, sparse_w_c: Callable[[], float]
) -> tuple[float, float, float] | None:
    """(length, width ratio, the plug's radius w_p [m]) from the thickness profile, or None when
    there is no plug (w_p nan without a profile); ``sparse_w_c``: the cable's thickness when its
    bins are too sparse (:func:`sparse_thickness`)."""
    # in Python floats: a profile of a few dozen bins, numpy's calls cost more than the work
    bins = list(enumerate(prof.tolist()))
    w_p = _median_of([w for i, w in bins if 0.1 * L <= (i + 0.5) * b <= 0.7 * L])
    w_c = _median_of([w for i, w in bins if 1.5 * L <= (i + 0.5) * b <= 2.5 * L])
    if math.isfinite(w_p) and not math.isfinite(w_c):
        w_c = float(sparse_w_c())
    if not (math.isfinite(w_p) and math.isfinite(w_c) and w_c > 0):
        return (L, float("nan"), float("nan")) if cfg.plug_width_ratio <= 0 else None
    ratio = w_p / w_c
    if ratio < cfg.plug_width_ratio:
        return None
    cut = math.sqrt(w_p * w_c)
    below = next((i for i, w in bins if (i + 0.5) * b > 0.5 * L and w < cut), None)
    length = min(max(below * b, 0.5 * L), 1.5 * L) if below is not None else L
    return length, ratio, w_p


def onto_plug_axis(
    points_m: np.ndarray, radius_m: float, cfg: CableConfig, view: PlugView | None
) -> np.ndarray:
    """The plug's points moved from the cable's axis depth to the plug's (step 8): perception
    moved every point ``axis_offset_m`` (the cable's radius) along its viewing ray, the plug
    is thicker, so its points go the rest of its measured radius (unchanged without a view or
    a radius)."""
    extra = radius_m - cfg.axis_offset_m if cfg.axis_offset_m > 0 else 0.0
    if view is None or not np.isfinite(extra) or extra <= 0:
        return points_m
    ray = points_m - view.camera_position_m
    norm = np.sqrt((ray * ray) @ _ONES)  # a matmul: np.linalg.norm over an axis of 3 is slow
    return points_m + ray * (extra / np.maximum(norm, 1e-9))[:, None]


def split_plug(
    points_m: np.ndarray,
    radius_m: np.ndarray | Callable[[np.ndarray], np.ndarray],
    cfg: CableConfig,
    view: PlugView | None = None,
    jaws_m: np.ndarray | None = None,
) -> tuple[np.ndarray, PlugEstimate | None]:
    """(cable points, plug) by the module's rule; ``radius_m`` (N,): each point's local radius
    (distance transform of the dark mask, in metres), or a function giving the radii of the
    points at given indices (only those near the end are needed; ``cable_cloud`` computes them
    there only); ``view``: the frame, for the tip's
    corrections (steps 6, 7; without it the tip is the front point); ``jaws_m``: the jaws'
    centre (world) while the gripper holds the cable (step 1: the end farthest from it). The
    plug is None when not identified (then every point is returned as cable)."""
    L = cfg.plug_length_m
    if L <= 0 or len(points_m) < 3 * MIN_SEGMENT_POINTS:
        return points_m, None
    p = points_m.astype(np.float64)
    jaws = None if jaws_m is None else np.asarray(jaws_m, np.float64)
    found = _axis_from_end(p, L, jaws)
    if found is None:
        return points_m, None
    a, d, near = found  # near: the profile's points
    index = None  # step 1b's kept points, as indices into the points given (for radius_m)
    if jaws is not None:  # step 1b
        kept = _attached_to_end(d, L)
        if kept is not None:
            points_m, p = points_m.take(kept, axis=0), p.take(kept, axis=0)
            found = _axis_from_end(p, L, jaws)
            if found is None:
                return points_m, None
            a, d, near = found
            index = kept
    b = L / BINS_PER_LENGTH
    n_bins = PROFILE_BINS
    rows = near if index is None else index.take(near)
    radii = radius_m(rows) if callable(radius_m) else np.asarray(radius_m).take(rows)
    radii, d_near = np.asarray(radii, np.float64), d.take(near)
    prof = thickness_profile(radii, d_near, b, n_bins)
    got = _plug_length(prof, L, b, cfg, lambda: sparse_thickness(radii, d_near, 1.5 * L, 2.5 * L))
    if got is None:
        return points_m, None
    length, ratio, w_p = got
    # rows taken by index: boolean selection is 3x slower
    on_plug, on_cable = np.flatnonzero(d < length), np.flatnonzero(d >= length)
    if len(on_plug) < MIN_SEGMENT_POINTS:
        return points_m, None
    p_plug = p.take(on_plug, axis=0)
    q = onto_plug_axis(p_plug, w_p, cfg, view)
    c, a_plug = principal_axis(q)
    a_plug = a_plug if a_plug @ a >= 0 else -a_plug
    offset = max(cfg.axis_offset_m, w_p) if np.isfinite(w_p) and view is not None else None
    tip, occluded = front_of_plug((q - c) @ a_plug, c, a_plug, cfg, view, offset)
    if view is not None and np.isfinite(w_p):  # step 9
        radii = section_radii_m(d.take(on_plug), prof, b, w_p)
        a_plug = plug_axis(p_plug, radii, a_plug, view.camera_position_m, cfg)
    plug = PlugEstimate(tip, a_plug, length, ratio, len(on_plug), occluded)
    return points_m.take(on_cable, axis=0), plug
