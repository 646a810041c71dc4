"""The static layer of a camera image: wall, sockets (face, body, recessed hole) and floor.

It is ray cast exactly (planes, discs and cylinders along world y) over every pixel, once per
camera and static scene, and cached by `sim.render.Renderer`. Shading is Lambert with a light at
the camera ("headlight"): shade = ambient + (1 - ambient) * |n . d_hat|, so that light surfaces
stay light (>= ambient * their color) at any angle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.render_rays import CameraRays
from sim.render_scene import SceneGeometry, SocketGeometry

AMBIENT = 0.55

#: Labels of the static surfaces in the label image (capsules are labelled 0..M-1).
LABEL_NONE, LABEL_WALL, LABEL_SOCKET_FACE, LABEL_HOLE, LABEL_FLOOR = -1, -2, -3, -4, -5


@dataclass(frozen=True, eq=False)
class StaticLayer:
    """color: (H, W, 3) uint8; depth_m: (H, W) float32, 0 = no return; zbuf_m: the same depth
    with inf for no return (the capsules' z-buffer starts from it); label: (H, W) int16."""

    color: np.ndarray
    depth_m: np.ndarray
    zbuf_m: np.ndarray
    label: np.ndarray


class _Buffer:
    """A z-buffer over the whole image in float64 (inf = empty) with per-pixel shade factors."""

    def __init__(self, shape: tuple[int, int]):
        self.t = np.full(shape, np.inf)
        self.color = np.zeros(shape + (3,))
        self.label = np.full(shape, LABEL_NONE, dtype=np.int16)

    def offer(self, t, cos, rgb, label) -> None:
        """Write where ``t`` (nan = miss) is positive and nearer than what is there."""
        with np.errstate(invalid="ignore"):
            win = (t > 0) & (t < self.t)
        self.t[win] = t[win]
        shade = AMBIENT + (1.0 - AMBIENT) * np.clip(np.abs(cos[win]), 0.0, 1.0)
        self.color[win] = shade[:, None] * np.asarray(rgb, dtype=float)
        self.label[win] = label


def render_static(scene: SceneGeometry, rays: CameraRays) -> StaticLayer:
    """Ray cast the wall, the sockets and the floor of ``scene`` for one camera."""
    d = rays.directions()
    o = rays.origin_m
    norm = np.sqrt(rays.dd)
    buf = _Buffer(rays.dd.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_wall = (scene.wall_y - o[1]) / d[..., 1]
        hit = o + t_wall[..., None] * d
        for s in scene.sockets:  # the socket bodies replace the wall behind them
            rho2 = (hit[..., 0] - s.center_m[0]) ** 2 + (hit[..., 2] - s.center_m[2]) ** 2
            t_wall[rho2 < s.face_radius_m**2] = np.nan
        buf.offer(t_wall, d[..., 1] / norm, scene.wall_color, LABEL_WALL)
        if scene.floor_z is not None:
            t_floor = (scene.floor_z - o[2]) / d[..., 2]
            buf.offer(t_floor, d[..., 2] / norm, scene.floor_color, LABEL_FLOOR)
        for s in scene.sockets:
            socket_in_window(buf, scene, s, rays, d, o, norm)
    depth = np.where(np.isfinite(buf.t), buf.t, 0.0).astype(np.float32)
    color = np.clip(np.rint(buf.color), 0, 255).astype(np.uint8)
    return StaticLayer(color, depth, buf.t.astype(np.float32), buf.label)


class Offers(Protocol):
    """What the socket's cast writes into: a buffer, a window of one, the room's buffer."""

    def offer(self, t, cos, rgb, label) -> None: ...


class _Window:
    """A window [v0:v1, u0:u1] of a buffer (views: what `offer` writes lands in the buffer)."""

    def __init__(self, buf, v0: int, v1: int, u0: int, u1: int):
        self.t = buf.t[v0:v1, u0:u1]
        self.color = buf.color[v0:v1, u0:u1]
        self.label = buf.label[v0:v1, u0:u1]
        self.scale = getattr(buf, "scale", 1.0)
        self._offer = type(buf).offer

    def offer(self, t, cos, rgb, label) -> None:
        self._offer(self, t, cos, rgb, label)


def socket_window(s: SocketGeometry, wall_y: float, rays: CameraRays):
    """(v0, v1, u0, u1) the pixels socket ``s`` can cover: the image box of the corners of the
    box around its body, face and bore (the whole image when a corner is at or behind the lens,
    None when all are behind)."""
    h, w = rays.dd.shape
    cx, y_face, cz = s.center_m
    r = s.face_radius_m
    y_back = min(y_face - s.hole_depth_m, max(y_face - s.protrusion_m, wall_y))
    corners = np.array(
        [[cx + i * r, y, cz + k * r] for i in (-1, 1) for y in (y_back, y_face) for k in (-1, 1)]
    )
    pc = (corners - rays.origin_m) @ rays.R
    z = pc[:, 2]
    if np.all(z <= 1e-6):
        return None
    if np.any(z <= 1e-6):
        return 0, h, 0, w
    u = rays.fx * pc[:, 0] / z + rays.cx
    v = rays.fy * pc[:, 1] / z + rays.cy
    v0, v1 = int(np.clip(np.floor(v.min()) - 1, 0, h)), int(np.clip(np.ceil(v.max()) + 2, 0, h))
    u0, u1 = int(np.clip(np.floor(u.min()) - 1, 0, w)), int(np.clip(np.ceil(u.max()) + 2, 0, w))
    return (v0, v1, u0, u1) if v0 < v1 and u0 < u1 else None


def socket_in_window(buf, scene: SceneGeometry, s: SocketGeometry, rays: CameraRays, d, o, norm):
    """`_socket` cast only over the socket's pixel window (`socket_window`): the same pixels as
    over the whole image, a few thousand instead of 300k."""
    win = socket_window(s, scene.wall_y, rays)
    if win is None:
        return
    v0, v1, u0, u1 = win
    _socket(_Window(buf, v0, v1, u0, u1), scene, s, d[v0:v1, u0:u1], o, norm[v0:v1, u0:u1])


def _socket(buf: Offers, scene: SceneGeometry, s: SocketGeometry, d, o, norm) -> None:
    """Face (annulus), body side (cylinder along y in front of the wall), bore and bottom."""
    cx, y_face, cz = s.center_m
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    ox, oz = o[0] - cx, o[2] - cz
    t_face = (y_face - o[1]) / dy
    rho2 = (ox + t_face * dx) ** 2 + (oz + t_face * dz) ** 2
    face = np.where((rho2 >= s.hole_radius_m**2) & (rho2 <= s.face_radius_m**2), t_face, np.nan)
    buf.offer(face, dy / norm, scene.socket_face_color, LABEL_SOCKET_FACE)
    # body side: first root of |(o + t d - c)_xz|^2 = R^2, with y between the wall and the face
    a = dx**2 + dz**2
    b = ox * dx + oz * dz
    disc = b**2 - a * (ox**2 + oz**2 - s.face_radius_m**2)
    t_side = (-b - np.sqrt(disc)) / a
    y_side = o[1] + t_side * dy
    y_back = max(y_face - s.protrusion_m, scene.wall_y)
    t_side = np.where((y_side >= y_back) & (y_side <= y_face), t_side, np.nan)
    nx, nz = (ox + t_side * dx) / s.face_radius_m, (oz + t_side * dz) / s.face_radius_m
    buf.offer(t_side, (nx * dx + nz * dz) / norm, scene.socket_face_color, LABEL_SOCKET_FACE)
    # bore: rays entering the hole leave the bore cylinder (second root) or meet the bottom
    into_hole = rho2 < s.hole_radius_m**2
    disc_h = b**2 - a * (ox**2 + oz**2 - s.hole_radius_m**2)
    t_wall = (-b + np.sqrt(disc_h)) / a
    t_bottom = (y_face - s.hole_depth_m - o[1]) / dy
    t_hole = np.where(into_hole & (t_face > 0), np.fmin(t_wall, t_bottom), np.nan)
    buf.offer(t_hole, dy / norm, scene.hole_color, LABEL_HOLE)
