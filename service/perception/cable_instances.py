"""Which thin curve in a color image is THE cable: local contrast, instances, a choice.

Nothing here depends on absolute brightness or colour: a cable is a structure narrower than a
few percent of the view that differs from both of its sides, dark on light or light on dark, in
any colour channel.

1. **Analysis image**: the color image area-averaged to ``analysis_px`` on its short side (a
   factor s; a thin cable stays a dark or light line of lower contrast).
2. **Local contrast**: per colour channel, the black-hat (closing - image: dark structures
   narrower than the structuring element) and the top-hat (image - opening: light ones), a
   square element a little wider than the widest cable expected (``max_width_frac`` of the
   short side); per polarity the largest response over the channels. A step edge (a cabinet's
   side, a box's edge, a shadow's border) is preserved by closing and opening and gives no
   response; a wide dark region gives none inside.
3. **Threshold per image**, per polarity: high = the largest of Otsu's threshold on the
   response, its median + 6 robust sigmas (1.4826 MAD) and ``min_contrast`` of full scale;
   low = high / 2, kept where connected to a high pixel (hysteresis: a thin lit cable whose
   contrast varies along it stays one piece).
4. **Instances**: the mask's skeleton (Zhang-Suen, ``skeleton``), cut at its junctions into
   branches; a branch's width is twice the mask's distance transform along it. At each junction
   (clusters joined by branches shorter than a width: the two forks of one crossing) the branch
   ends are paired when one continues the other within ``link_max_deg`` (the best pairs first),
   so crossing cables stay apart and a cable touching a dark object leaves the object's
   branches behind. A chain of paired branches is a candidate.
5. **Rejections** (the first that applies is the candidate's reason): wider than the widest
   cable (with depth: the width test below instead); shorter than ``min_length_frac`` of the
   short side (with depth: ``min_length_m`` at its depth); length / width below
   ``min_elongation``; a bend sharper than ``max_turn_deg`` between successive chords two widths
   long (texture, clutter, lettering); more than half of it along the image's edge. With depth:
   no depth along it, beyond the workspace, a width that does not match a cable of
   ``cable_diameter_m`` at its depth (f d / Z), or flush with what is beside it (the nearer of
   the depths a width to either side is less than half a diameter behind it: a box's edge, a
   shadow, a painted line; a cable hangs in front of the wall or lies on it by its diameter).
6. **Choice**: the accepted candidate with the largest length x contrast x (1 + 2 x its overlap
   with the previous frame's cable, ``prior``): the longest, clearest curve, and the same one
   as before; never the largest blob (a shadow beside a cable is fainter than the cable). None
   accepted: no cable.
7. **Region of interest** (with a prior, at 30 Hz): rules 1-6 first on the analysis cells
   around the prior's skeleton, grown by ``roi_margin_frac`` of the short side (how far the
   cable may move in a frame) and by the closing's reach (the side of the structuring element:
   inside that the response is the whole image's), the prior's polarity only; thresholds are
   set on that region (rule 3, per image region). The whole image as above when no cable is
   accepted there or the chosen one comes within the reach of a side of the region that is not
   the image's (it may go on outside).

:meth:`CableChoice.mask` gives the chosen cable's pixels at full resolution: inside a corridor
around its skeleton, the pixels of its best channel on its side of the level halfway between the
cable's value and its background's (the plug, as dark as its cable, is included).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import cv2
import numpy as np

from drivers.protocol import Intrinsics
from service.perception import pixel_kernels as pk
from service.perception import skeleton as sk
from service.perception.config import DetectorConfig

MAD_SIGMAS = 6.0
ROBUST_SIGMA = 1.4826  # MAD -> sigma for a normal distribution
DARK, LIGHT = "dark", "light"
_CLOSE_3 = np.ones((3, 3), np.uint8)
BORDER_SHARE = 0.5  # a candidate with more of its skeleton than this along the image's edge
# the pixels kept reach this many (95th-percentile) radii from the skeleton: a plug twice as
# thick as its cable is kept whole
CORRIDOR_RADII = 2.0
CORRIDOR_STEP_DIV = 4.0  # the corridor's polyline has a vertex every corridor / 4 pixels
# a cable stands in front of what is beside it by at least half its diameter (lying on a wall:
# its whole diameter); an edge, a shadow or a painted line is flush with one side
STANDOFF_DIAMETERS = 0.5
STANDOFF_MIN_POINTS = 10
OCCLUDER_DIAMETERS = 2.0  # a side this much nearer than the cable is in front of it
_NO_CELLS = np.zeros((0, 0), np.uint8)  # no contrast mask: the corridor and the level alone
ROI_MAX_SHARE = 0.8  # a region around the prior larger than this share of the image: the image


@dataclass(frozen=True)
class Candidate:
    """One chain of branches and what the rule found; pixel figures at full resolution.
    points_uv: (N, 2) float (u, v) of its skeleton, branch after branch (``paths`` splits it into
    its branches, each in path order); reason: "" when accepted."""

    polarity: str
    points_uv: np.ndarray
    breaks: tuple[int, ...]
    length_px: float
    width_px: float
    max_width_px: float
    radius_p95_px: float
    contrast: float  # the median response along the skeleton, 0..1 of full scale
    turn_deg: float
    branches: int
    reason: str = ""
    score: float = 0.0
    depth_m: float | None = None
    expected_width_px: float | None = None
    prior_overlap: float = 0.0
    channel: int = 0  # the colour channel and level its pixels are told by (CableChoice.mask)
    level: float = 0.0
    corridor_px: float = 0.0

    def paths(self) -> list[np.ndarray]:
        """The skeleton's branches, each an (n, 2) float (u, v) path."""
        return np.split(self.points_uv, self.breaks[1:-1]) if self.breaks else [self.points_uv]


@dataclass
class CableChoice:
    """The result of :func:`find_cable`. chosen: the cable's candidate (None: no cable);
    candidates: every candidate, accepted ones first by score, then the rejected."""

    found: bool
    reason: str
    chosen: Candidate | None = None
    candidates: list[Candidate] = field(default_factory=list)
    shape: tuple[int, int] = (0, 0)
    contrast_masks: dict = field(default_factory=dict)  # polarity -> the analysis image's mask
    # (the analysed cells of the small image, their responses, scale, their origin (x, y))
    analysis: tuple | None = field(default=None, repr=False)

    def told_apart(self, c: Candidate) -> Candidate:
        """The candidate with its channel, level and corridor (what :meth:`mask` needs)."""
        if c.corridor_px > 0 or self.analysis is None:
            return c
        small, resp_of, s, origin = self.analysis
        ch, level = _level(small, resp_of[c.polarity], c, s, origin)
        return _with(c, channel=ch, level=level, corridor_px=CORRIDOR_RADII * c.radius_p95_px + s)

    def box_uv(self, cand: Candidate | None = None) -> tuple[int, int, int, int] | None:
        """The integer box (u0, v0, u1, v1), u1/v1 exclusive, of a candidate's corridor."""
        c = self.told_apart(cand) if cand is not None else self.chosen
        if c is None or len(c.points_uv) == 0:
            return None
        h, w = self.shape
        r = int(np.ceil(c.corridor_px)) + 1
        u0, v0 = np.floor(c.points_uv.min(axis=0)).astype(int) - r
        u1, v1 = np.ceil(c.points_uv.max(axis=0)).astype(int) + r + 1
        return max(u0, 0), max(v0, 0), min(u1, w), min(v1, h)

    def mask(
        self, color: np.ndarray, cand: Candidate | None = None, box: tuple | None = None
    ) -> np.ndarray | None:
        """uint8 0/255 of the candidate's box (:meth:`box_uv`, or ``box`` when the caller has
        it): its pixels (module docstring)."""
        c = self.told_apart(cand) if cand is not None else self.chosen
        box = self.box_uv(c) if box is None else box
        if box is None or c is None:
            return None
        u0, v0, u1, v1 = box
        # the polyline through every few skeleton pixels (chords within a pixel of the
        # skeleton's path, against a corridor of ~10 px), its segments judged in one pass
        step = max(1, int(c.corridor_px / CORRIDOR_STEP_DIV))
        uv = np.ascontiguousarray(c.points_uv, np.float64)
        breaks = np.asarray(c.breaks if c.breaks else (0, len(uv)), np.int64)
        seg = pk.path_segments(uv, breaks, step, float(u0), float(v0))
        out = np.empty((v1 - v0, u1 - u0), np.uint8)
        small = self.contrast_masks.get(c.polarity)
        if small is None:
            small, sy, sx = _NO_CELLS, 0.0, 0.0
        else:
            sy, sx = small.shape[0] / self.shape[0], small.shape[1] / self.shape[1]
        chan = color[v0:v1, u0:u1, c.channel]
        # the radius of OpenCV's thick polyline (2 ceil(r) + 1 px across)
        radius = np.ceil(c.corridor_px) + 0.5
        dark = c.polarity == DARK
        pk.corridor_pixels(chan, seg, radius, c.level, dark, small, sy, sx, v0, u0, out)
        return out

    def full_mask(self, color: np.ndarray) -> np.ndarray:
        """The chosen cable's pixels as a uint8 0/255 image of the color image's size."""
        out = np.zeros(color.shape[:2], np.uint8)
        m, box = self.mask(color), self.box_uv()
        if m is not None and box is not None:
            u0, v0, u1, v1 = box
            out[v0:v1, u0:u1] = m
        return out


def _with(c: Candidate, **changes) -> Candidate:
    """``dataclasses.replace(c, **changes)`` without its field walk and ``__init__`` (a few
    per candidate and frame: that cost five times the copy)."""
    out = object.__new__(Candidate)
    out.__dict__.update(c.__dict__)
    out.__dict__.update(changes)
    return out


def analysis_scale(shape: tuple[int, int], cfg: DetectorConfig) -> float:
    """The factor (>= 1) that brings the short side to ``analysis_px``."""
    return max(1.0, min(shape) / cfg.analysis_px)


def hysteresis(resp: np.ndarray, cfg: DetectorConfig, min_len: float) -> tuple[np.ndarray, float]:
    """(uint8 0/1 mask, high threshold) of a response image by the module's rule 3; pieces that
    cannot hold a curve ``min_len`` pixels long (fewer pixels, or a box diagonal below a quarter
    of it: coiled tighter than a cable bends) are left out before any skeleton is made."""
    med, mad, otsu = sk.levels(sk.histogram(resp))
    hi = max(otsu, med + MAD_SIGMAS * ROBUST_SIGMA * mad, 255.0 * cfg.min_contrast)
    # the weak level as cv2.threshold(resp, hi / 2 - 1 / 2) kept it: resp > hi / 2 - 1 / 2
    return sk.hysteresis_fill(resp, 0.5 * hi - 0.5, hi, min_len, 0.25 * min_len), hi


def quantile(x: np.ndarray, q: float) -> float:
    """The q-quantile of a non-empty array (the nearest rank; np.partition: np.percentile's
    overhead is 10x the work for a few hundred values)."""
    k = min(len(x) - 1, max(0, int(round(q * (len(x) - 1)))))
    return float(np.partition(x, k)[k])


class _UnionFind:
    def __init__(self, n: int) -> None:
        self.p = list(range(n))

    def find(self, i: int) -> int:
        while self.p[i] != i:
            self.p[i] = self.p[self.p[i]]
            i = self.p[i]
        return i

    def union(self, a: int, b: int) -> None:
        self.p[self.find(a)] = self.find(b)


def _branches(mask: np.ndarray):
    """Skeleton branches of a 0/1 mask: (points (N, 2) row/col, offsets, end junctions, the
    distance transform)."""
    pad = np.zeros((mask.shape[0] + 2, mask.shape[1] + 2), np.uint8)
    pad[1:-1, 1:-1] = mask
    dist = cv2.distanceTransform(pad, cv2.DIST_L2, 3)
    skel = pad.copy()
    rr, cc = sk.thin(skel)
    jl = sk.junction_labels(skel, rr, cc)
    pts, off, ends = sk.trace_branches(skel, rr, cc, jl, 2)
    return pts, off, ends, dist


def _link(ends, tang, keep, width, length, cfg: DetectorConfig) -> _UnionFind:
    """Union-find over branches: ends paired at junctions by straight continuation; junction
    clusters joined by a short branch between them (one crossing seen as two forks) merge."""
    nb = len(ends)
    uf = _UnionFind(nb)
    jmax = int(ends.max()) + 1 if nb else 1
    juf = _UnionFind(jmax)
    bridge = np.zeros(nb, bool)
    for b in range(nb):
        a, c = ends[b]
        if a > 0 and c > 0 and length[b] <= max(3.0 * width[b], 3.0):
            juf.union(a, c)
            bridge[b] = True
    at: dict[int, list[tuple[int, int]]] = {}
    for b in range(nb):
        if not keep[b] or bridge[b]:
            continue
        for e in range(2):
            if ends[b, e] > 0:
                at.setdefault(juf.find(int(ends[b, e])), []).append((b, e))
    cos_max = np.cos(np.radians(cfg.link_max_deg))
    for members in at.values():
        pairs = []
        for i in range(len(members)):
            for j in range(i + 1, len(members)):
                (b1, e1), (b2, e2) = members[i], members[j]
                if b1 == b2:
                    continue
                c = -float(tang[b1, e1] @ tang[b2, e2])  # straight on: opposite outward tangents
                if c >= cos_max:
                    pairs.append((c, i, j))
        used = set()
        for _, i, j in sorted(pairs, reverse=True):
            if i in used or j in used:
                continue
            used |= {i, j}
            uf.union(members[i][0], members[j][0])
    return uf


def _candidates(resp, polarity: str, s: float, cfg: DetectorConfig, w_max, min_len_px, origin):
    """(The candidates of one polarity's response (analysis image cells from ``origin``, (x, y))
    by rules 3-5 without the depth tests, pixel figures at full resolution; the thresholded
    mask.)"""
    mask, _ = hysteresis(resp, cfg, min_len_px / s)
    if not mask.any():
        return [], mask
    # a highlight along a round cable, or noise, leaves pinholes: the skeleton would ring them
    cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _CLOSE_3, dst=mask)
    pts, off, ends, dist = _branches(mask)
    nb = len(off) - 1
    if nb == 0:
        return [], mask
    d = dist[pts[:, 0], pts[:, 1]].astype(np.float64)
    cnt = np.diff(off)
    width = np.maximum(2.0 * np.add.reduceat(d, off[:-1]) / cnt - 1.0, 1.0)
    step = np.maximum(2, np.round(2.0 * width)).astype(np.int64)
    off, ends = sk.split_at_bends(pts, off, ends, step, np.radians(cfg.max_turn_deg))
    nb = len(off) - 1
    cnt = np.diff(off)
    # a line W pixels wide has its centre W/2 + 1/2 from the background (the distance to the
    # first pixel off it): W = 2 d - 1
    width = np.maximum(2.0 * np.add.reduceat(d, off[:-1]) / cnt - 1.0, 1.0)
    wide = np.maximum(np.maximum.reduceat(d, off[:-1]) * 2.0 - 1.0, 1.0)
    step = np.maximum(2, np.round(2.0 * width)).astype(np.int64)
    length, turn, tang = sk.branch_shape(pts, off, step)
    keep = width <= w_max
    uf = _link(ends, tang, keep, width, length, cfg)
    root = np.array([uf.find(b) for b in range(nb)])
    # the groups numbered by their root in increasing order (np.unique's inverse, cheaper)
    seen = np.zeros(nb, bool)
    seen[root] = True
    group = (np.cumsum(seen) - 1)[root]
    g_len = np.bincount(group, weights=length + 1.0) - 1.0
    # pieces far too short to be a cable are not worth a candidate (nor an overlay line)
    worth = np.flatnonzero(g_len * s >= 0.5 * min_len_px)
    out = []
    shift = np.asarray(origin, np.float64) - 0.5  # padded cell -> the image's cell centre
    order = np.argsort(group, kind="stable")
    starts = np.searchsorted(group[order], np.arange(group.max() + 2))
    idx_all, goff, r95, med = sk.group_points(pts, off, order, starts, worth, d, resp)
    uv_all = (pts[idx_all][:, ::-1].astype(np.float64) + shift) * s - 0.5
    # per group (its branches in ``order``): maxima in one call each, not per group; the
    # length-weighted width of a group of one branch is its width (numpy's sums of several
    # values are kept: reduceat adds in another order)
    first = starts[:-1]
    wide_g = np.maximum.reduceat(wide[order], first)
    turn_g = np.degrees(np.maximum.reduceat(turn[order], first))
    seg_n = np.diff(off)[order].tolist()
    bounds, starts_l = goff.tolist(), starts.tolist()
    for i, (g, r, m) in enumerate(zip(worth.tolist(), r95.tolist(), med.tolist(), strict=True)):
        a, b = starts_l[g], starts_l[g + 1]
        uv = uv_all[bounds[i] : bounds[i + 1]]
        out.append(
            Candidate(
                polarity=polarity,
                points_uv=uv,
                breaks=(0, *itertools.accumulate(seg_n[a:b])),
                length_px=float(g_len[g]) * s,
                width_px=_mean_width(width, length, order[a:b]) * s,
                max_width_px=float(wide_g[g]) * s,
                radius_p95_px=r * s,
                contrast=m / 255.0,
                turn_deg=float(turn_g[g]),
                branches=b - a,
            )
        )
    return out, mask


def _mean_width(width: np.ndarray, length: np.ndarray, members: np.ndarray) -> float:
    """The length-weighted mean width of a group's branches ``members``."""
    if len(members) == 1:
        b = members[0]
        return float(width[b] * length[b] / max(length[b], 1e-9))
    lw = length[members]
    return float((width[members] * lw).sum() / max(lw.sum(), 1e-9))


def _shape_reason(c: Candidate, w_max_px: float, shape, cfg: DetectorConfig, metric) -> str:
    """Rule 5's image tests (the length and the width in metres instead with depth: ``metric``;
    a cable near the camera, e.g. held in front of one on the hand, is wider than a share of the
    image, and its width at its depth is what tells it)."""
    short_side = min(shape)
    if not metric and c.width_px > w_max_px:
        return f"wide: {c.width_px:.1f} px > {w_max_px:.1f} px"
    min_len = cfg.min_length_frac * short_side
    if not metric and c.length_px < min_len:
        return f"short: {c.length_px:.0f} px < {min_len:.0f} px"
    if c.length_px < cfg.min_elongation * c.width_px:
        return f"stubby: length/width {c.length_px / c.width_px:.1f} < {cfg.min_elongation}"
    if c.turn_deg > cfg.max_turn_deg:
        return f"jagged: a {c.turn_deg:.0f} deg bend over two widths (> {cfg.max_turn_deg:.0f})"
    h, w = shape
    m = max(c.width_px, 2.0)  # a cable enters and leaves the view; the frame's edge runs along it
    uv = np.ascontiguousarray(c.points_uv, np.float64)
    edge = sk.edge_share(uv, m, float(w - 1 - m), float(h - 1 - m))
    if edge > BORDER_SHARE:
        return f"along the image's edge ({edge:.0%} of it)"
    return ""


def _depth_check(c: Candidate, depth_m: np.ndarray, k: Intrinsics, cfg: DetectorConfig):
    """(reason, depth, expected width px) of the depth tests of rule 5."""
    # the nearest quarter: a thin cable's pixels mix with the wall behind it
    share, Z = sk.depth_along(np.ascontiguousarray(c.points_uv, np.float64), depth_m, 0.25)
    if share < cfg.min_depth_fraction:
        return f"no depth: {share:.0%} of it has a return", None, None
    Z = float(Z)
    if not cfg.depth_min_m <= Z <= cfg.depth_max_m:
        return (
            f"outside the workspace: {Z:.2f} m not in [{cfg.depth_min_m}, {cfg.depth_max_m}] m",
            Z,
            None,
        )
    min_len = k.fx * cfg.min_length_m / Z
    if c.length_px < min_len:
        return f"short: {c.length_px * Z / k.fx:.3f} m < {cfg.min_length_m} m", Z, None
    exp = k.fx * cfg.cable_diameter_m / Z
    lo, hi = 0.5 * exp - 1.5, 2.0 * exp + 2.0
    if not lo <= c.width_px <= hi:
        return (
            f"width {c.width_px:.1f} px: a {cfg.cable_diameter_m * 1e3:.0f} mm cable at "
            f"{Z:.2f} m is {exp:.1f} px",
            Z,
            exp,
        )
    standoff = standoff_m(c, depth_m, OCCLUDER_DIAMETERS * cfg.cable_diameter_m)
    need = STANDOFF_DIAMETERS * cfg.cable_diameter_m
    if standoff is not None and standoff < need:
        return (
            f"flush: {standoff * 1e3:.1f} mm in front of its sides (a cable: >= {need * 1e3:.0f}"
            " mm; an edge, a shadow or a marking: 0)",
            Z,
            exp,
        )
    return "", Z, exp


def standoff_m(c: Candidate, depth_m: np.ndarray, occluder_m: float = np.inf) -> float | None:
    """How far the candidate stands in front of what is beside it: the median over its skeleton
    of (the nearer of the two depths a width to either side, along the normal, a side more than
    ``occluder_m`` nearer than the candidate left out) - its own depth; None with fewer than
    STANDOFF_MIN_POINTS points where it and a side have a return."""
    r = max(3.0, c.width_px)  # half a width to its edge, half a width beyond: its background
    breaks = np.asarray(c.breaks if c.breaks else (0, len(c.points_uv)), np.int64)
    uv = np.ascontiguousarray(c.points_uv, np.float64)
    d = sk.standoff_diffs(uv, breaks, depth_m, r, occluder_m)
    return quantile(d, 0.5) if len(d) >= STANDOFF_MIN_POINTS else None


def _overlap(c: Candidate, prior_uv: np.ndarray | None, tol_px: float, shape) -> float:
    """Share of the candidate's skeleton within about ``tol_px`` of the previous cable's: both
    on a grid of ``tol_px`` cells, the prior's cells grown by one."""
    if prior_uv is None or len(prior_uv) == 0 or len(c.points_uv) == 0:
        return 0.0
    h, w = shape
    gh, gw = int(h / tol_px) + 2, int(w / tol_px) + 2
    return sk.grid_overlap(
        np.ascontiguousarray(c.points_uv, np.float64),
        np.ascontiguousarray(prior_uv, np.float64),
        float(tol_px),
        gh,
        gw,
    )


def _level(small: np.ndarray, resp_by_channel, c: Candidate, s: float, origin) -> tuple[int, float]:
    """(best channel, level halfway between the cable's value and its background's); ``small``
    holds the analysis image's cells from ``origin`` (x, y)."""
    r0, r1, r2 = resp_by_channel
    uv = np.ascontiguousarray(c.points_uv, np.float64)
    ch, level = sk.channel_level(small, r0, r1, r2, uv, s, origin[0], origin[1], c.polarity == DARK)
    return int(ch), float(level)


def find_cable(
    color: np.ndarray,
    cfg: DetectorConfig,
    depth_m: np.ndarray | None = None,
    intrinsics: Intrinsics | None = None,
    prior: Candidate | None = None,
) -> CableChoice:
    """THE cable of an RGB uint8 image by the module's rule (never raises for image content).
    ``prior``: the previous frame's chosen cable: its skeleton for continuity, and its polarity
    is analysed first (the other only when that one yields no cable: half the work at 30 Hz),
    in a region of interest around it first (rule 7)."""
    if not isinstance(color, np.ndarray) or color.ndim != 3 or color.shape[2] != 3:
        return CableChoice(False, "not an RGB image")
    h, w = color.shape[:2]
    s = analysis_scale((h, w), cfg)
    size = (max(1, round(w / s)), max(1, round(h / s)))
    k = int(np.ceil(cfg.max_width_frac * min(h, w) / s)) + 2
    k += 1 - k % 2  # the structuring element's side (odd)
    se = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    reach = k - 1  # a closing's (opening's) value depends on the cells this near
    if prior is not None and len(prior.points_uv):
        roi = _roi_cells(prior, size, s, reach, cfg)
        if roi is not None:
            pol = (prior.polarity,)
            choice = _analyse(color, roi, size, s, se, pol, cfg, depth_m, intrinsics, prior)
            chosen = choice.chosen
            if (
                choice.found
                and chosen is not None
                and not _touches_roi(chosen, roi, size, s, reach)
            ):
                return choice
    order = (DARK, LIGHT) if prior is None or prior.polarity == DARK else (LIGHT, DARK)
    full = (0, 0, size[0], size[1])
    return _analyse(color, full, size, s, se, order, cfg, depth_m, intrinsics, prior)


def _roi_cells(prior: Candidate, size, s: float, reach: int, cfg: DetectorConfig):
    """The analysis image's cells (x0, y0, x1, y1) around the prior's skeleton: grown by the
    motion allowed between frames (``roi_margin_frac`` of the short side) and by the reach of the
    closing / opening, so that the response where the cable can be is the whole image's; None
    when that is most of the image anyway (no gain)."""
    sw, sh = size
    grow = cfg.roi_margin_frac * min(sw, sh) + reach
    lo = np.floor((prior.points_uv.min(axis=0) + 0.5) / s - grow).astype(int)
    hi = np.ceil((prior.points_uv.max(axis=0) + 0.5) / s + grow).astype(int)
    x0, y0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
    x1, y1 = min(int(hi[0]), sw), min(int(hi[1]), sh)
    if x1 <= x0 or y1 <= y0 or (x1 - x0) * (y1 - y0) > ROI_MAX_SHARE * sw * sh:
        return None
    return x0, y0, x1, y1


def _touches_roi(c: Candidate, roi, size, s: float, k: int) -> bool:
    """True when the candidate's skeleton comes within ``k`` cells (the closing's reach) of a
    side of the region that is not the image's side: the cable may go on outside it, and the
    response there is not the whole image's."""
    x0, y0, x1, y1 = roi
    sw, sh = size
    cu = (c.points_uv[:, 0] + 0.5) / s
    cv = (c.points_uv[:, 1] + 0.5) / s
    near = (x0 > 0 and cu.min() < x0 + k) or (y0 > 0 and cv.min() < y0 + k)
    return bool(near or (x1 < sw and cu.max() > x1 - k) or (y1 < sh and cv.max() > y1 - k))


def _small_image(color: np.ndarray, roi, size, s: float) -> np.ndarray:
    """The analysis image's cells ``roi`` of the color image (area average by s): an integral
    s averages whole blocks, so only the region's pixels are read; otherwise the whole image is
    averaged and cut."""
    x0, y0, x1, y1 = roi
    if s <= 1:
        return color[y0:y1, x0:x1]
    n = int(round(s))
    h, w = color.shape[:2]
    if n == s and size == (w // n, h // n):
        part = color[y0 * n : y1 * n, x0 * n : x1 * n]
        return cv2.resize(part, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    return cv2.resize(color, size, interpolation=cv2.INTER_AREA)[y0:y1, x0:x1]


def _analyse(color, roi, size, s, se, order, cfg, depth_m, intrinsics, prior) -> CableChoice:
    """Rules 2-6 on the analysis image's cells ``roi``, polarities in ``order`` (the second
    only when the first yields no cable and there is a prior)."""
    h, w = color.shape[:2]
    small = _small_image(color, roi, size, s)
    origin = (roi[0], roi[1])
    judged, resp_of, masks = [], {}, {}
    short = min(h, w)
    w_max = cfg.max_width_frac * short / s
    min_len = cfg.min_length_frac * short
    if depth_m is not None and intrinsics is not None:  # metres at the workspace's far end
        min_len = min(min_len, intrinsics.fx * cfg.min_length_m / cfg.depth_max_m)
    for i, pol in enumerate(order):
        op = cv2.MORPH_BLACKHAT if pol == DARK else cv2.MORPH_TOPHAT
        hat = cv2.morphologyEx(small, op, se)
        resp_of[pol] = (hat[:, :, 0], hat[:, :, 1], hat[:, :, 2])
        resp = np.empty(hat.shape[:2], np.uint8)
        sk.channel_max(hat, resp)
        cands, mask = _candidates(resp, pol, s, cfg, w_max, min_len, origin)
        masks[pol] = _embedded(mask, roi, size)
        judged += [_judged(c, (h, w), cfg, depth_m, intrinsics, prior) for c in cands]
        if prior is not None and i == 0 and any(not c.reason for c in judged):
            break
    judged.sort(key=lambda c: (c.reason != "", -c.score, -c.length_px))
    if not judged or judged[0].reason:
        why = judged[0].reason if judged else "no thin structure with contrast"
        reason = (
            f"no cable: none of {len(judged)} candidates is thin, long and smooth (best: {why})"
            if judged
            else f"no cable: {why}"
        )
        return CableChoice(False, reason, candidates=_longest_first(judged), shape=(h, w))
    choice = CableChoice(True, "", None, judged, (h, w), masks, (small, resp_of, s, origin))
    judged[0] = choice.told_apart(judged[0])  # the others' pixels only when asked for
    choice.chosen = judged[0]
    return choice


def _embedded(mask: np.ndarray, roi, size) -> np.ndarray:
    """The region's mask in the whole analysis image's frame (zero outside it)."""
    x0, y0, x1, y1 = roi
    if (x0, y0, x1, y1) == (0, 0, size[0], size[1]):
        return mask
    out = np.zeros((size[1], size[0]), np.uint8)
    out[y0:y1, x0:x1] = mask
    return out


def _judged(c: Candidate, shape, cfg, depth_m, intrinsics, prior) -> Candidate:
    """The candidate with its reason (rule 5) and score (rule 6)."""
    short = min(shape)
    metric = depth_m is not None and intrinsics is not None
    reason = _shape_reason(c, cfg.max_width_frac * short, shape, cfg, metric)
    z = exp = None
    if not reason and metric:
        reason, z, exp = _depth_check(c, depth_m, intrinsics, cfg)
    prior_uv = prior.points_uv if prior is not None else None
    ov = _overlap(c, prior_uv, 0.02 * short, shape) if not reason else 0.0
    score = 0.0 if reason else c.length_px * c.contrast * (1.0 + 2.0 * ov)
    return _with(c, reason=reason, score=score, depth_m=z, expected_width_px=exp, prior_overlap=ov)


def _longest_first(cands: list[Candidate]) -> list[Candidate]:
    return sorted(cands, key=lambda c: -c.length_px)
