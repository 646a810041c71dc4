"""The dynamic layer: capsules (cable segments, plug, links, fingers) ray cast into a z-buffer.

All capsules of a frame are cast in one numba kernel (`sim.render_kernels`; per-capsule
constants are prepared here with numpy):

1. Box: each capsule's pixel box is the union of the image boxes of the cubes around its two
   end spheres (a capsule is the convex hull of its end spheres, and a perspective projection
   maps the convex hull of points in front of the camera onto the convex hull of their images:
   the box is conservative).
2. Spans: on each box row, the pixels whose rays meet the capsule's infinite cylinder form an
   interval, the solution of a quadratic in x (h(x) >= 0 below). Only those pixels (rounded
   outwards) become candidates: a diagonal arm link does not pay for its whole box.
3. Cast every candidate (below) against the z-buffer and write depth, shaded color and label
   where a capsule is the nearest surface.

Ray p(t) = o + t d (t = depth, see `sim.render_rays`), capsule axis p0 + s a, |a| = 1,
s in [0, L], radius r, w = o - p0. The first hit (Quilez's capsule intersection):

- the lateral cylinder: |w + t d - ((w + t d) . a) a|^2 = r^2, i.e.
  A t^2 + 2 b t + C = 0 with A = d.d - (d.a)^2, b = w.d - (w.a)(d.a), C = w.w - (w.a)^2 - r^2,
  t = (-b - sqrt(h)) / A, h = b^2 - A C. h < 0: the ray misses the infinite cylinder, hence the
  capsule. The hit counts when its axial coordinate s = w.a + t (d.a) lies in [0, L];
- and the end spheres p_e (e = 0, 1), with w_e = o - p_e:
  (d.d) t^2 + 2 (w_e.d) t + (w_e.w_e - r^2) = 0, first root; the nearest of the three hits.

Shading: AMBIENT + (1 - AMBIENT) |n . d| / |d| with n the outward normal at the hit. For the
root t = (-b - sqrt(h)) / A of either quadratic, (A t + b) = -sqrt(h) is exactly the (scaled)
n . d (for the cylinder the axial parts cancel since n is normal to a), so |n . d| = sqrt(h) / r
comes free with the cast.
"""

from __future__ import annotations

import threading
from typing import Protocol

import numpy as np

from sim.render_rays import CameraRays
from sim.render_scene import SceneGeometry
from sim.render_static import AMBIENT


class Capsules(Protocol):
    """The capsule arrays the boxes and the constants are computed from (a scene, or the
    clean pass's arrays)."""

    capsules_p0: np.ndarray
    capsules_p1: np.ndarray
    capsules_radius_m: np.ndarray


def capsule_boxes(scene: Capsules, rays: CameraRays) -> np.ndarray:
    """(M, 4) int pixel boxes (v0, v1, u0, u1), v1/u1 exclusive, clipped to the image; empty
    (v0 >= v1 or u0 >= u1) for capsules out of view (`sim.render_kernels.capsule_boxes`)."""
    from sim import render_kernels

    h, w = rays.dd.shape
    if len(scene.capsules_p0) == 0:
        return np.zeros((0, 4), dtype=np.int64)
    return render_kernels.capsule_boxes(
        np.ascontiguousarray(scene.capsules_p0, dtype=np.float64),
        np.ascontiguousarray(scene.capsules_p1, dtype=np.float64),
        np.ascontiguousarray(scene.capsules_radius_m, dtype=np.float64),
        np.asarray(rays.origin_m, dtype=np.float64), np.asarray(rays.R, dtype=np.float64),
        float(rays.fx), float(rays.fy), float(rays.cx), float(rays.cy), h, w,
    )  # fmt: skip


def _capsule_constants(scene: Capsules, rays: CameraRays) -> np.ndarray:
    """(M, 11) float64 per capsule: a0 a1 a2 and w0 x y 1 (the coefficients of a . d and
    w0 . d in camera x, y, 1), w.a, c0 = |w0|^2 - r^2, L, 1 / r, C = c0 - (w.a)^2."""
    p0, p1, r = scene.capsules_p0, scene.capsules_p1, scene.capsules_radius_m
    axis = p1 - p0
    length = np.linalg.norm(axis, axis=1)
    safe = np.maximum(length, 1e-12)[:, None]
    a = np.where(length[:, None] > 1e-12, axis / safe, [1.0, 0.0, 0.0])
    w0 = rays.origin_m - p0
    wa = np.einsum("ij,ij->i", w0, a)
    c0 = np.einsum("ij,ij->i", w0, w0) - r**2
    return np.column_stack([a @ rays.R, w0 @ rays.R, wa, c0, length, 1.0 / r, c0 - wa**2])


def draw_capsules(
    scene: SceneGeometry,
    rays: CameraRays,
    color: np.ndarray,
    depth_m: np.ndarray,
    zbuf_m: np.ndarray,
    label: np.ndarray | None = None,
):
    """Ray cast every capsule of ``scene`` into ``color`` (H, W, 3) uint8 and ``depth_m`` (H, W)
    float32 (0 = empty), in place, where it is nearer than what ``zbuf_m`` (H, W) float32
    (inf = empty, the static layer's depth; used as scratch) holds; also ``label``."""
    if len(scene.capsules_p0) == 0:
        return
    m = len(scene.capsules_p0)
    _cast_clean(
        scene.capsules_p0, scene.capsules_p1, scene.capsules_radius_m, scene.capsules_color,
        rays, color, depth_m, zbuf_m, label, np.arange(m),
    )  # fmt: skip


def _cast_clean(p0, p1, r, rgb, rays, color, depth_m, zbuf_m, label, label_of) -> None:
    from sim import render_kernels

    caps = _Caps(p0, p1, r)
    boxes = capsule_boxes(caps, rays)
    k = _capsule_constants(caps, rays)
    scratch_label = np.empty(zbuf_m.size, dtype=np.int16) if label is None else label.reshape(-1)
    render_kernels.cast_clean(
        boxes, k, rays.x_u, rays.y_v, float(rays.fx), float(rays.cx), rays.inv_norm,
        float(AMBIENT), rgb.astype(np.float64), zbuf_m.reshape(-1), depth_m.reshape(-1),
        color.reshape(-1, 3), scratch_label, np.asarray(label_of, dtype=np.int16),
    )  # fmt: skip


def draw_capsule_subset(
    scene: SceneGeometry, index: np.ndarray, rays: CameraRays, color, depth_m, zbuf_m, label,
    z_static_m,
):  # fmt: skip
    """Draw the capsules ``index`` of ``scene`` (labelled by their index in the scene) as
    `draw_capsules` / `draw_capsules_dressed` would, over images whose z-buffer ``zbuf_m`` and
    ``z_static_m`` (the surfaces already drawn, inf = empty) may hold other capsules."""
    if len(index) == 0:
        return
    index = np.asarray(index, dtype=np.intp)
    p0, p1 = scene.capsules_p0[index], scene.capsules_p1[index]
    r, rgb = scene.capsules_radius_m[index], scene.capsules_color[index]
    if scene.dressing is None:
        _cast_clean(p0, p1, r, rgb, rays, color, depth_m, zbuf_m, label, index)
        return
    m = len(scene.capsules_p0)
    gloss = scene.capsules_gloss if scene.capsules_gloss is not None else np.zeros(m)
    draw_capsule_arrays(
        p0, p1, r, rgb, gloss[index], scene.dressing, rays, color, depth_m, zbuf_m, label,
        label_of=index, z_static_m=z_static_m,
    )  # fmt: skip


def draw_capsules_dressed(
    scene: SceneGeometry, rays: CameraRays, color, depth_m, zbuf_m, label, z_static_m=None
):
    """`draw_capsules` for a scene with a `Dressing`: lamp-lit, glossy, edge-covered capsules."""
    m = len(scene.capsules_p0)
    gloss = scene.capsules_gloss if scene.capsules_gloss is not None else np.zeros(m)
    draw_capsule_arrays(
        scene.capsules_p0,
        scene.capsules_p1,
        scene.capsules_radius_m,
        scene.capsules_color,
        gloss,
        scene.dressing,
        rays,
        color,
        depth_m,
        zbuf_m,
        label,
        z_static_m=z_static_m,
    )


class _Caps:
    """The capsule arrays `capsule_boxes` and `_capsule_constants` read."""

    def __init__(self, p0, p1, r):
        self.capsules_p0, self.capsules_p1, self.capsules_radius_m = p0, p1, r


def draw_capsule_arrays(
    p0,
    p1,
    r,
    rgb,
    gloss,
    dressing,
    rays,
    color,
    depth_m,
    zbuf_m,
    label,
    label_of=None,
    z_static_m=None,
):
    """Ray cast capsules (p0, p1 (M, 3), radius r (M,), rgb (M, 3) uint8, gloss (M,) 0..1) lit
    by ``dressing``'s lamp into the images, in place (as `draw_capsules`; ``label_of`` (M,)
    int16: the label of each capsule, default its index; ``z_static_m``: the static layer's
    depth (inf = empty) when ``zbuf_m`` is a copy of it, else it is copied). ``color`` holds
    tone-mapped colours (the camera's curve, `Dressing.tone_lut`), as the capsules' will be.

    Edges: every pixel within 1.5 pixels of a capsule's silhouette is a candidate; the ray's
    distance delta from the capsule's axis (its segment) against the pixel's footprint p at that
    depth gives the covered fraction of a box-filtered pixel,
    alpha = (min(delta + r, p/2) - max(delta - r, -p/2)) / p, so a cable thinner than a pixel
    still darkens it in proportion. A pixel's colour is alpha x the nearest capsule's lit
    colour + (1 - alpha) x what the static layer shows (alpha the largest over the capsules in
    front of it); depth and label are written only where a ray truly hits. Light: ambient +
    diffuse (wrapped Lambert toward the lamp, a weak headlight fill) times the albedo, plus a
    white Blinn-Phong highlight scaled by the gloss (`sim.render_kernels`)."""
    from sim import render_kernels

    m = len(p0)
    if m == 0:
        return
    z_ends = (np.stack([p0, p1]) - rays.origin_m) @ rays.R[:, 2]  # (2, M) optical depths
    r_inf = r + np.maximum(z_ends.max(0), 0.05) * 1.5 / rays.fx
    caps = _Caps(p0, p1, r_inf)
    boxes = capsule_boxes(caps, rays)
    k = _capsule_constants(caps, rays)
    area = np.maximum(boxes[:, 1] - boxes[:, 0], 0) * np.maximum(boxes[:, 3] - boxes[:, 2], 0)
    capacity = int(area.sum())
    if capacity == 0:
        return
    c0_true = k[:, 7] + r_inf**2 - r**2
    size = zbuf_m.size
    z_static = zbuf_m.reshape(-1).copy() if z_static_m is None else z_static_m.reshape(-1)
    best_alpha, best_owner, best_t, hit_owner = _scratch(size)
    zb = zbuf_m.reshape(-1)
    touched, touched_v, count = render_kernels.cast_boxes(
        boxes, k, c0_true, r.astype(np.float64), rays.x_u, rays.y_v, float(rays.fx),
        float(rays.cx), z_static, zb, best_alpha, best_owner, best_t, hit_owner, capacity,
    )  # fmt: skip
    axis = p1 - p0
    length = np.linalg.norm(axis, axis=1)
    axis = np.where(length[:, None] > 1e-12, axis / np.maximum(length, 1e-12)[:, None], 0.0)
    labels = np.arange(m, dtype=np.int16) if label_of is None else label_of.astype(np.int16)
    scratch_label = np.empty(size, dtype=np.int16) if label is None else label.reshape(-1)
    # shading in the camera's frame: capsules and lamp moved there once per frame
    lamp = np.asarray(dressing.light_m, dtype=np.float64)
    render_kernels.shade(
        touched, touched_v, count, rays.x_u, rays.y_v, rays.inv_norm,
        np.ascontiguousarray((p0 - rays.origin_m) @ rays.R), np.ascontiguousarray(axis @ rays.R),
        length, np.ascontiguousarray(rgb, dtype=np.float64), np.asarray(gloss, dtype=np.float64),
        (lamp - rays.origin_m) @ rays.R, float(dressing.ambient), zb, best_alpha, best_owner,
        best_t, hit_owner, color.reshape(-1, 3), depth_m.reshape(-1), scratch_label, labels,
        dressing.tone_lut()[0],
    )  # fmt: skip


_SCRATCH = threading.local()


def _scratch(size: int):
    """Per-thread per-pixel scratch of the dressed pass (best_alpha and hit_owner come back
    reset by the shading kernel; best_owner and best_t are written before they are read)."""
    cached = getattr(_SCRATCH, "arrays", None)
    if cached is None or cached[0].size != size:
        cached = (
            np.full(size, -1.0, dtype=np.float32),
            np.zeros(size, dtype=np.int32),
            np.zeros(size, dtype=np.float32),
            np.full(size, -1, dtype=np.int32),
        )
        _SCRATCH.arrays = cached
    return cached
