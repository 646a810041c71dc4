"""The static layer of a dressed (cluttered) scene: textured, lamp-lit wall and floor with the
furniture's soft shadows, boxes, plates, the sockets, and a second cable.

Exact ray casts as in `sim.render_static` (planes, discs, cylinders, slabs for the boxes, the
capsule cast of `sim.render_capsules` for the second cable). Lighting of wall and floor comes
from world-space light maps (``LIGHT_CELL_M`` cells) built once per dressing: the irradiance of a
round ceiling lamp (``Dressing.light_m``, ``light_radius_m``, sampled at ``LIGHT_SAMPLES``
points) with the boxes' shadows, so a camera that moves (on the wrist) only samples them.
Boxes are lit by the same lamp (Lambert, no self-shadowing). A fixed-pattern grain
(``Dressing.grain``) stands in for the sensor's texture.
"""

from __future__ import annotations

import cv2
import numpy as np

from sim.render_dressing import LABEL_CLUTTER_CABLE, LABEL_FURNITURE, BoxGeometry, Dressing
from sim.render_rays import CameraRays
from sim.render_scene import SceneGeometry
from sim.render_static import (
    LABEL_FLOOR,
    LABEL_NONE,
    LABEL_WALL,
    StaticLayer,
    socket_in_window,
)

LIGHT_CELL_M = 0.02
LIGHT_SAMPLES = 6
#: The wall's colour (albedo x light) is baked at this cell (its texture and stains vary over
#: centimetres at least).
TEXTURE_CELL_M = 0.005
#: Light maps are relative to the wall's irradiance at this height below the lamp (socket height).
REFERENCE_Z_M = 0.35
WALL_MAP_X_M, WALL_MAP_Z_M = (-2.0, 2.0), (-1.0, 2.5)
FLOOR_MAP_X_M, FLOOR_MAP_DY_M = (-2.0, 2.0), (0.0, 2.5)


class _Pixels:
    """Pixels with a z value (``t``), a colour and a label: a whole buffer or a window of one."""

    t: np.ndarray
    color: np.ndarray
    label: np.ndarray

    def offer_rgb(self, t, rgb_of, label) -> np.ndarray:
        """Write where ``t`` wins; ``rgb_of(win)`` gives the (N, 3) colours of the winners."""
        with np.errstate(invalid="ignore"):
            win = (t > 0) & (t < self.t)
        self.t[win] = t[win]
        self.color[win] = rgb_of(win)
        self.label[win] = label
        return win


class _Buffer(_Pixels):
    """A z-buffer (float64, inf = empty) with colour and label; `offer` takes a colour image
    (H, W, 3) or one RGB triple and a shade (H, W) or scalar."""

    def __init__(self, shape: tuple[int, int]):
        self.t = np.full(shape, np.inf)
        self.color = np.zeros(shape + (3,))
        self.label = np.full(shape, LABEL_NONE, dtype=np.int16)
        self.scale = 1.0  # multiplies the colours of `offer` (the lamp's light at a socket)

    def offer(self, t, cos, rgb, label) -> None:
        """The interface of `sim.render_static` (headlight shading) for the sockets."""
        with np.errstate(invalid="ignore"):
            win = (t > 0) & (t < self.t)
        self.t[win] = t[win]
        shade = 0.55 + 0.45 * np.clip(np.abs(cos[win]), 0.0, 1.0)
        self.color[win] = (self.scale * shade)[:, None] * np.asarray(rgb, dtype=float)
        self.label[win] = label


def render_room(scene: SceneGeometry, rays: CameraRays) -> StaticLayer:
    """Ray cast the dressed static scene of ``scene`` for one camera."""
    dr = scene.dressing
    if dr is None:
        raise ValueError("render_room needs a dressed scene (scene.dressing)")
    d = rays.directions()
    o = rays.origin_m
    norm = np.sqrt(rays.dd)
    buf = _Buffer(rays.dd.shape)
    wall_map = dr.light_map("wall", lambda: _wall_light_map(dr, scene.wall_y))
    with np.errstate(divide="ignore", invalid="ignore"):
        t_wall = (scene.wall_y - o[1]) / d[..., 1]
        hit = o + t_wall[..., None] * d
        for s in scene.sockets:
            rho2 = (hit[..., 0] - s.center_m[0]) ** 2 + (hit[..., 2] - s.center_m[2]) ** 2
            t_wall[rho2 < s.face_radius_m**2] = np.nan
        if dr.floor_z is not None:
            t_wall[hit[..., 2] < dr.floor_z] = np.nan
        x, z = hit[..., 0], hit[..., 2]

        wall_tex = dr.light_map("wall_texture", lambda: _wall_texture(dr, wall_map))

        def wall_rgb(win):  # albedo x light, baked at TEXTURE_CELL_M (both vary slowly)
            return _sample(
                wall_tex, x[win], z[win], WALL_MAP_X_M[0], WALL_MAP_Z_M[0], TEXTURE_CELL_M
            )

        buf.offer_rgb(t_wall, wall_rgb, LABEL_WALL)
        if dr.floor_z is not None:
            floor_map = dr.light_map("floor", lambda: _floor_light_map(dr, scene.wall_y))
            t_floor = (dr.floor_z - o[2]) / d[..., 2]
            fhit = o + t_floor[..., None] * d
            t_floor[fhit[..., 1] < scene.wall_y] = np.nan
            fx, fy = fhit[..., 0], fhit[..., 1]

            def floor_rgb(win):
                light = _sample(
                    floor_map, fx[win], fy[win], FLOOR_MAP_X_M[0], scene.wall_y + FLOOR_MAP_DY_M[0]
                )
                grain = 1.0 + 0.03 * np.sin(37.0 * fx[win] + 11.0 * fy[win])
                return (light * grain)[:, None] * np.asarray(dr.floor_color, dtype=float)

            buf.offer_rgb(t_floor, floor_rgb, LABEL_FLOOR)
    for s in scene.sockets:
        buf.scale = float(
            _sample(wall_map, np.array([s.center_m[0]]), np.array([s.center_m[2]]), *_origin())[0]
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            socket_in_window(buf, scene, s, rays, d, o, norm)
    buf.scale = 1.0
    for box in dr.boxes:
        _box(buf, box, dr, rays, d, o, scene.wall_y)
    color = buf.color
    if dr.grain > 0:  # a fixed pattern per dressing, from the noise bank (free)
        from sim.render_noise import gaussian_from_bank

        rng = np.random.default_rng([dr.seed, 7])
        flat = gaussian_from_bank((color.size // 3, 3), rng)
        color = color + dr.grain * flat.reshape(color.shape)
    color = np.clip(np.rint(color), 0, 255).astype(np.uint8)
    color = cv2.LUT(color, dr.tone_lut())  # the camera's curve; capsules are drawn toned
    depth = np.where(np.isfinite(buf.t), buf.t, 0.0).astype(np.float32)
    zbuf = buf.t.astype(np.float32)
    label = buf.label
    if len(dr.cable_p0):
        from sim.render_capsules import draw_capsule_arrays

        n = len(dr.cable_p0)
        draw_capsule_arrays(
            dr.cable_p0,
            dr.cable_p1,
            np.full(n, dr.cable_radius_m),
            np.broadcast_to(np.asarray(dr.cable_color, dtype=np.uint8), (n, 3)),
            np.full(n, dr.cable_gloss),
            dr,
            rays,
            color,
            depth,
            zbuf,
            label,
            label_of=np.full(n, LABEL_CLUTTER_CABLE, dtype=np.int16),
        )
    return StaticLayer(color, depth, zbuf, label)


def _origin() -> tuple[float, float]:
    return WALL_MAP_X_M[0], WALL_MAP_Z_M[0]


def _sample(
    light_map: np.ndarray, a: np.ndarray, b: np.ndarray, a0: float, b0: float, cell=LIGHT_CELL_M
):
    """Bilinear samples (N,) or (N, C) of a map (rows along b, columns along a, ``cell`` [m])
    at world (a, b)."""
    channels = light_map.shape[2:]
    if a.size == 0:
        return np.zeros((0, *channels))
    n = a.size
    cols = 1024  # OpenCV's maps are limited to 32767 columns
    pad = -n % cols
    mx = np.pad((a - a0) / cell, (0, pad)).astype(np.float32).reshape(-1, cols)
    my = np.pad((b - b0) / cell, (0, pad)).astype(np.float32).reshape(-1, cols)
    out = cv2.remap(light_map, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1, *channels)[:n].astype(float)


def _wall_texture(dr: Dressing, light_map: np.ndarray) -> np.ndarray:
    """(rows, cols, 3) float32 wall colour (albedo x light) over the light map's extent at
    TEXTURE_CELL_M."""
    xs = np.arange(*WALL_MAP_X_M, TEXTURE_CELL_M)
    zs = np.arange(*WALL_MAP_Z_M, TEXTURE_CELL_M)
    X, Z = np.meshgrid(xs, zs)
    light = _sample(light_map, X.ravel(), Z.ravel(), WALL_MAP_X_M[0], WALL_MAP_Z_M[0])
    rgb = dr.wall_albedo(X.ravel(), Z.ravel()) * light[:, None]
    return rgb.reshape(X.shape + (3,)).astype(np.float32)


def _lamp_points(dr: Dressing) -> np.ndarray:
    """LIGHT_SAMPLES points on the lamp's horizontal disc (a fixed spiral)."""
    k = np.arange(LIGHT_SAMPLES) + 0.5
    rho = dr.light_radius_m * np.sqrt(k / LIGHT_SAMPLES)
    phi = k * 2.399963  # the golden angle
    return np.asarray(dr.light_m) + np.stack([rho * np.cos(phi), rho * np.sin(phi), 0 * k], -1)


def _irradiance(dr: Dressing, p: np.ndarray, n: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """ambient + (1 - ambient) x the lamp's irradiance at points p (N, 3) of normal n (3,) with
    the furniture's shadows, relative to the unshadowed irradiance at point ``ref`` (3,)."""
    e = np.zeros(len(p))
    e_ref = 0.0
    casters = [b for b in dr.boxes if b.label == LABEL_FURNITURE]
    for lamp in _lamp_points(dr):
        v = lamp - p
        dist = np.linalg.norm(v, axis=1)
        cos = np.clip(v @ n / dist, 0.0, None)
        lit = np.ones(len(p), dtype=bool)
        for box in casters:
            lit &= ~_segment_hits_box(p, v, box)
        e += lit * cos / dist**2
        v_ref = lamp - ref
        e_ref += max(float(v_ref @ n), 0.0) / float(np.linalg.norm(v_ref)) ** 3
    return dr.ambient + (1.0 - dr.ambient) * np.minimum(e / e_ref, 1.25)


def _segment_hits_box(p: np.ndarray, v: np.ndarray, box: BoxGeometry) -> np.ndarray:
    """Whether p + s v, s in (1e-4, 1), crosses the box (slab test, per axis)."""
    t_near = np.full(len(p), -np.inf)
    t_far = np.full(len(p), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            t1 = (box.min_m[k] - p[:, k]) / v[:, k]
            t2 = (box.max_m[k] - p[:, k]) / v[:, k]
            t_near = np.fmax(t_near, np.fmin(t1, t2))
            t_far = np.fmin(t_far, np.fmax(t1, t2))
    return (t_near <= t_far) & (t_far > 1e-4) & (t_near < 1.0)


def _wall_light_map(dr: Dressing, wall_y: float) -> np.ndarray:
    xs = np.arange(*WALL_MAP_X_M, LIGHT_CELL_M)
    zs = np.arange(*WALL_MAP_Z_M, LIGHT_CELL_M)
    X, Z = np.meshgrid(xs, zs)
    p = np.stack([X.ravel(), np.full(X.size, wall_y + 1e-4), Z.ravel()], -1)
    ref = np.array([dr.light_m[0], wall_y, REFERENCE_Z_M])
    return _irradiance(dr, p, np.array([0.0, 1.0, 0.0]), ref).reshape(X.shape).astype(np.float32)


def _floor_light_map(dr: Dressing, wall_y: float) -> np.ndarray:
    xs = np.arange(*FLOOR_MAP_X_M, LIGHT_CELL_M)
    ys = wall_y + np.arange(*FLOOR_MAP_DY_M, LIGHT_CELL_M)
    X, Y = np.meshgrid(xs, ys)
    assert dr.floor_z is not None  # called for a dressing with a floor only
    p = np.stack([X.ravel(), Y.ravel(), np.full(X.size, dr.floor_z + 1e-4)], -1)
    ref = np.array([dr.light_m[0], wall_y, REFERENCE_Z_M])
    n_ref = np.array([0.0, 1.0, 0.0])
    e = _irradiance(dr, p, np.array([0.0, 0.0, 1.0]), ref + 0 * n_ref)
    return e.reshape(X.shape).astype(np.float32)


def box_pixel_box(box: BoxGeometry, rays: CameraRays) -> tuple[int, int, int, int]:
    """(v0, v1, u0, u1) the pixels a box can cover (the whole image when a corner is at or
    behind the lens; empty when it is wholly behind)."""
    h, w = rays.dd.shape
    corners = np.array(
        [[(box.min_m, box.max_m)[i][0], (box.min_m, box.max_m)[j][1], (box.min_m, box.max_m)[k][2]]
         for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    )  # fmt: skip
    pc = (corners - rays.origin_m) @ rays.R
    z = pc[:, 2]
    if np.all(z <= 1e-6):
        return 0, 0, 0, 0
    if np.any(z <= 1e-6):
        return 0, h, 0, w
    u = rays.fx * pc[:, 0] / z + rays.cx
    v = rays.fy * pc[:, 1] / z + rays.cy
    v0, v1 = int(np.clip(np.floor(v.min()) - 1, 0, h)), int(np.clip(np.ceil(v.max()) + 2, 0, h))
    u0, u1 = int(np.clip(np.floor(u.min()) - 1, 0, w)), int(np.clip(np.ceil(u.max()) + 2, 0, w))
    return v0, v1, u0, u1


def _reference_irradiance(dr: Dressing, wall_y: float) -> float:
    """The lamp's irradiance (1 / m^2) on the wall at the light maps' reference point."""
    ref = np.array([dr.light_m[0], wall_y, REFERENCE_Z_M])
    v = _lamp_points(dr) - ref
    return float(np.mean(v[:, 1] / np.linalg.norm(v, axis=1) ** 3))


def _box(
    buf: _Buffer, box: BoxGeometry, dr: Dressing, rays: CameraRays, d, o, wall_y: float
) -> None:
    """Slab-test the rays of the box's pixel box; Lambert-lit by the lamp."""
    v0, v1, u0, u1 = box_pixel_box(box, rays)
    if v0 >= v1 or u0 >= u1:
        return
    dd = d[v0:v1, u0:u1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (box.min_m - o) / dd
        t2 = (box.max_m - o) / dd
        tmin = np.minimum(t1, t2)
        t_near = np.nanmax(tmin, axis=-1)
        t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (t_near <= t_far) & (t_near > 0)
    t = np.where(hit, t_near, np.nan)
    axis = np.argmax(np.nan_to_num(tmin, nan=-np.inf), axis=-1)
    sub = _Sub(buf, v0, v1, u0, u1)
    e_ref = dr.light_map("reference", lambda: _reference_irradiance(dr, wall_y))
    albedo = np.asarray(box.color, dtype=float)

    def rgb(win):
        p = o + t[win][:, None] * dd[win]
        ax = axis[win]
        n = np.zeros((ax.size, 3))
        n[np.arange(ax.size), ax] = -np.sign(dd[win][np.arange(ax.size), ax])
        to_lamp = np.asarray(dr.light_m) - p
        dist = np.linalg.norm(to_lamp, axis=1)
        cos = np.clip(np.einsum("ij,ij->i", n, to_lamp) / dist, 0.0, 1.0)
        shade = dr.ambient + (1.0 - dr.ambient) * np.minimum(cos / dist**2 / e_ref, 1.25)
        view = -dd[win] / np.linalg.norm(dd[win], axis=1, keepdims=True)
        half = to_lamp / dist[:, None] + view
        half /= np.linalg.norm(half, axis=1, keepdims=True)
        spec = box.gloss * 120.0 * np.clip(np.einsum("ij,ij->i", n, half), 0, 1) ** 30
        return shade[:, None] * albedo + spec[:, None]

    sub.offer_rgb(t, rgb, box.label)


class _Sub(_Pixels):
    """A window [v0:v1, u0:u1] of a `_Buffer` with the same `offer_rgb`."""

    def __init__(self, buf: _Buffer, v0, v1, u0, u1):
        self.t = buf.t[v0:v1, u0:u1]
        self.color = buf.color[v0:v1, u0:u1]
        self.label = buf.label[v0:v1, u0:u1]
