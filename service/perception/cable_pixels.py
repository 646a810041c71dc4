"""Which pixels of a detector's box are the cable's (paper III-B: "the black pixels in this
region"), before any deprojection.

Rule: dark (gray <= ``dark_max_gray``) with a valid depth; then cut along depth edges (a pixel
deeper by more than ``depth_jump_m`` than a dark 8-neighbour is dropped: the cable is
continuous in depth along its surface, a dark thing seen beside it but behind it is not, e.g.
another socket's hole peeking out from under the cable, a stain on the wall); of the connected
pieces (8-connected) those at least ``min_component_fraction`` as large as the largest are the
cable (two pieces when a finger hides its middle). Dark pixels without a depth return link the
pieces they touch: a depth sensor drops returns along a thin cable's silhouette, and at a metre
a 7 mm cable is 3-4 pixels wide, so the dropouts cut it into fragments that each look small
(the simulator's HDMI cable lost the 5 cm behind its plug that way, and with it the plug's
thickness step). A deeper pixel cut at a depth edge has a return, so it links nothing.

A piece seen through its surroundings is a recess, not the cable (:func:`is_recess`): the cable
hangs in front of the wall, so just outside its silhouette the scene is farther than the cable
(by at least its radius, even lying on the wall); a socket's hole is dark and returns the depth
of its bore, behind the face around it. Such pieces, among the second and later ones the size
test would keep, are dropped (the target socket's hole, 3-5 cm ahead of the held plug, held
10-20 % of the plug's pixels and was kept as a second piece: the plug's end, and the model's
tip, jumped to the hole). The largest piece is the one the detector boxed and is not tested
(testing it cost 0.6 ms a frame, 60 % of this stage).

A thin cable keeps few returns: a 3 mm cable at 0.6-1 m is 2-4 pixels wide, all silhouette,
and a sensor that drops returns at depth edges leaves one pixel in five or ten with a depth; the
stretch a hand holds in front of the camera is then a few dozen points, too few to model. When
fewer than ``FILL_BELOW_FRACTION`` of the kept pieces' pixels have a return, each of their
pixels without one but within ``FILL_RADIUS_PX`` of ranged ones takes those neighbours' mean
depth (the cable's surface is continuous along it; the neighbours are on the cable, not behind
it: the depth-edge cut ran first). A cable measured densely (the presets': 40-70 % of their
pixels ranged) is left as measured.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from service.perception.config import CableConfig
from service.perception.pixel_kernels import cable_pieces
from service.perception.scratch import scratch

_WINDOW_3 = np.ones((3, 3), np.uint8)
_WINDOW_5 = np.ones((5, 5), np.uint8)
RING_PX = 2  # the surroundings: non-dark pixels with depth within 2 px of the piece
MIN_RING_PIXELS = 10  # fewer surroundings with depth: no evidence, the piece is kept
FILL_BELOW_FRACTION = 0.35  # pieces with fewer ranged pixels than this share get depth filled
FILL_RADIUS_PX = 2  # a pixel without a return takes the depth of ranged ones this near


@dataclass(frozen=True)
class CablePixels:
    """uu, vv: the cable's pixels in the box (row-major order); body: the dark pixels for the
    thickness profile (every dark pixel but those of the dropped pieces: a cylinder's depth
    jumps at its limbs, and a sensor drops returns at silhouettes)."""

    uu: np.ndarray
    vv: np.ndarray
    body: np.ndarray  # uint8 0/255; a scratch array (service.perception.scratch)
    z_m: np.ndarray | None = None  # each pixel's depth [m]; None: the box's depth at it


def is_recess(
    piece: np.ndarray, dark: np.ndarray, ranged: np.ndarray, z: np.ndarray, margin_m: float
) -> bool:
    """True when the piece (uint8 0/255, the same shape as the others: a window around it) is
    seen behind its surroundings: the median over its ring (non-dark pixels with depth within
    RING_PX) of (ring depth - the deepest piece pixel within RING_PX of it) is below
    ``-margin_m``. Along a cable's silhouette that difference is >= the cable's radius."""
    ring = cv2.bitwise_and(cv2.dilate(piece, _WINDOW_5), cv2.bitwise_and(ranged, ~dark))
    if cv2.countNonZero(ring) < MIN_RING_PIXELS:
        return False
    z_piece = np.full(z.shape, -np.inf, np.float32)
    cv2.copyTo(z, cv2.bitwise_and(piece, ranged), z_piece)
    deepest = cv2.dilate(z_piece, _WINDOW_5)
    on = ring > 0
    diff = z[on] - deepest[on]
    diff = diff[np.isfinite(diff)]
    return bool(diff.size >= MIN_RING_PIXELS and np.median(diff) < -margin_m)


def drop_recesses(
    labels: np.ndarray,
    stats: np.ndarray,
    area: np.ndarray,
    candidates: np.ndarray,
    dark: np.ndarray,
    ranged: np.ndarray,
    z: np.ndarray,
    margin_m: float,
) -> None:
    """Set ``area`` to 0 for the candidate pieces (label indices) that are recesses."""
    h, w = labels.shape
    pad = RING_PX + 1
    for i in candidates:
        x, y, bw, bh = stats[i, :4]
        win = (
            slice(max(y - pad, 0), min(y + bh + pad, h)),
            slice(max(x - pad, 0), min(x + bw + pad, w)),
        )
        piece = cv2.compare(labels[win], int(i), cv2.CMP_EQ)  # type: ignore[call-overload]
        if is_recess(piece, dark[win], ranged[win], z[win], margin_m):
            area[i] = 0


def _box_depth(z_m: np.ndarray) -> np.ndarray:
    """The box's depth as float32 for OpenCV: a view when it is already (OpenCV reads strided
    rows), else a scratch copy."""
    if z_m.dtype == np.float32:
        return z_m
    z = scratch("box_depth", z_m.shape, np.float32)
    np.copyto(z, z_m, casting="same_kind")
    return z


def uses_mask(seen: np.ndarray | None, shape: tuple[int, ...]) -> bool:
    """True when :func:`cable_pixels` takes the detector's mask ``seen`` for a box of ``shape``
    (the gray image is then not needed)."""
    return seen is not None and seen.shape == shape


def cable_pixels(
    gray: np.ndarray | None, z_m: np.ndarray, cfg: CableConfig, seen: np.ndarray | None = None
) -> CablePixels:
    """The cable's pixels of a box by the module's rule (``body`` is a scratch array: valid until
    the next call on this thread). ``seen``: the detector's mask of the cable's pixels in the box
    (uint8 0/255, whatever their colour), used in place of the dark threshold; ``gray`` (the
    box's gray image, for the dark threshold) may then be None."""
    # uint8 0/255 masks and OpenCV calls into scratch arrays throughout: numpy's bool temporaries
    # and freshly mapped outputs cost more than the work here
    z, shape = _box_depth(z_m), z_m.shape
    dark = scratch("dark", shape, np.uint8)
    if seen is not None and uses_mask(seen, shape):
        np.copyto(dark, seen)
    else:
        if gray is None:
            raise ValueError("cable_pixels: a gray box image is needed without the detector's mask")
        # OpenCV's stubs take no scalar for the second operand; it accepts one
        cv2.compare(gray, cfg.dark_max_gray, cv2.CMP_LE, dst=dark)  # type: ignore[call-overload]
    labels = scratch("labels", shape, np.int32)
    dmin, dmax = cfg.depth_min_m, cfg.depth_max_m
    nz = cv2.findNonZero(dark)  # (u, v) row-major like np.nonzero, 10x faster
    nz = np.zeros((0, 2), np.int32) if nz is None else nz.reshape(-1, 2)
    uu, vv, stats = cable_pieces(nz, z, dmin, dmax, cfg.depth_jump_m, labels)
    n = len(stats)
    area = stats[:, cv2.CC_STAT_AREA].copy()
    area[0] = 0
    if n > 1 and cfg.recess_margin_m is not None:
        cand = np.flatnonzero(area >= cfg.min_component_fraction * area.max())
        cand = cand[cand != int(np.argmax(area))]  # the largest: the box's cable (and the cost)
        if len(cand):
            ranged = scratch("ranged", shape, np.uint8)
            cv2.inRange(z, dmin, dmax, dst=ranged)
            drop_recesses(labels, stats, area, cand, dark, ranged, z, cfg.recess_margin_m)
    keep = area >= cfg.min_component_fraction * area.max() if n > 1 else area > 0
    keep &= area > 0
    if not keep[1:].all():
        ok = keep[labels[vv, uu]]  # look labels up at the cut's pixels only, not the whole box
        dark[vv[~ok], uu[~ok]] = 0  # dark is not needed any more: it becomes the body
        uu, vv = uu[ok], vv[ok]
    if len(uu) >= FILL_BELOW_FRACTION * int(area[keep].sum()):
        return CablePixels(uu, vv, dark)
    return fill_sparse_depth(uu, vv, z, dark, labels > 0, keep[labels])


def fill_sparse_depth(
    uu: np.ndarray,
    vv: np.ndarray,
    z: np.ndarray,
    body: np.ndarray,
    link: np.ndarray,
    kept: np.ndarray,
) -> CablePixels:
    """The cable's pixels when fewer than FILL_BELOW_FRACTION of them have a depth (module
    docstring): the ranged ones (uu, vv) and those of the kept pieces (``kept``: bool, per
    pixel) without a return but within FILL_RADIUS_PX of a ranged one, which take the mean depth
    of the ranged ones in that window; row-major order as before."""
    ranged = np.zeros(z.shape, np.float32)
    ranged[vv, uu] = 1.0
    depth = np.zeros(z.shape, np.float32)
    depth[vv, uu] = z[vv, uu]
    size = (2 * FILL_RADIUS_PX + 1,) * 2
    weight = cv2.boxFilter(ranged, -1, size, normalize=False)
    total = cv2.boxFilter(depth, -1, size, normalize=False)
    fill_v, fill_u = np.nonzero(kept & (link > 0) & (ranged == 0) & (weight > 0.5))
    u = np.concatenate([uu, fill_u]).astype(uu.dtype, copy=False)
    v = np.concatenate([vv, fill_v]).astype(vv.dtype, copy=False)
    z_px = np.concatenate([z[vv, uu], total[fill_v, fill_u] / weight[fill_v, fill_u]])
    order = np.lexsort((u, v))
    return CablePixels(u[order], v[order], body, z_px[order])
