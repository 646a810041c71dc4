"""Synthetic RGB-D frames with known truth, drawn independently of the code under test.

Head camera: exact ray casting of the wall (plane y = wall_y), socket faces (discs standing
``proud_m`` in front of it), holes (a bore with a dark bottom), and a seated plug's dark face.
Wrist camera: a dark tube (the cable) and a thicker dark end (the plug) splatted densely with a
z-buffer in front of a light wall. Scenes are built in a "scene" frame and may be yawed about
world z, so the wall normal in world is (−sin yaw, cos yaw, 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.protocol import Intrinsics, RGBDFrame

WALL_RGB = (215, 212, 205)
FACE_RGB = (235, 235, 228)
DARK_RGB = (25, 22, 20)
FLOOR_RGB = (150, 140, 125)


def look_at(eye, target) -> np.ndarray:
    """T_scene_camera of an optical frame (x right, y down, z forward) at eye looking at target."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, eye
    return T


def yaw(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


@dataclass
class SocketTruth:
    center_world_m: np.ndarray
    normal_world: np.ndarray


def _rays(k: Intrinsics, T_sc: np.ndarray):
    vv, uu = np.mgrid[0 : k.height, 0 : k.width].astype(np.float64)
    d_cam = np.stack([(uu - k.cx) / k.fx, (vv - k.cy) / k.fy, np.ones_like(uu)], axis=-1)
    return d_cam, d_cam @ T_sc[:3, :3].T


def head_frame(
    sockets=((-0.15, 0.40, "empty"), (0.15, 0.40, "plug")),
    wall_y=-0.60,
    proud_m=0.01,
    hole_r_m=0.008,
    face_r_m=0.035,
    bore_m=0.02,
    plug_len_m=0.045,
    plug_r_m=0.012,
    eye=(0.0, 0.40, 1.05),
    target=(0.0, -0.60, 0.38),
    yaw_deg=0.0,
    depth_sigma_m=0.0,
    color_sigma=0.0,
    seed=0,
    size=(640, 480),
    f_px=525.0,
    floor_z=None,
) -> tuple[RGBDFrame, list[SocketTruth]]:
    """A head-camera frame and the truth of every empty socket (its face centre, normal)."""
    w, h = size
    k = Intrinsics(w, h, f_px, f_px, (w - 1) / 2, (h - 1) / 2)
    T_sc = look_at(eye, target)
    eye_s = T_sc[:3, 3]
    _, d = _rays(k, T_sc)
    best_t = np.full((h, w), np.inf)
    rgb = np.zeros((h, w, 3), np.uint8)

    def hit(plane_y, inside_fn, color, behind_m=0.0, axis=1):
        """Surfaces at plane (y or z = plane_y) hit within inside_fn; behind_m > 0: an opening
        whose return comes from behind_m further back (a bore: dark walls and bottom)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (plane_y - eye_s[axis]) / d[..., axis]
        p = eye_s + t[..., None] * d
        m = (t > 0) & (t < best_t) & inside_fn(p)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_back = t + behind_m / np.abs(d[..., 1])
        best_t[m] = t_back[m]
        rgb[m] = color

    hit(wall_y, lambda p: np.ones(p.shape[:2], bool), WALL_RGB)
    if floor_z is not None:
        hit(floor_z, lambda p: p[..., 1] > wall_y, FLOOR_RGB, axis=2)
    truths = []
    for x, z, kind in sockets:
        fy = wall_y + proud_m
        rr = lambda p, x=x, z=z: np.hypot(p[..., 0] - x, p[..., 2] - z)  # noqa: E731
        hit(fy, lambda p, rr=rr: (rr(p) <= face_r_m) & (rr(p) > hole_r_m), FACE_RGB)
        if kind == "plug":
            hit(fy + plug_len_m, lambda p, rr=rr: rr(p) <= plug_r_m, DARK_RGB)
        else:
            hit(fy, lambda p, rr=rr: rr(p) <= hole_r_m, DARK_RGB, behind_m=bore_m)
            truths.append((x, fy, z))
    rng = np.random.default_rng(seed)
    depth = (best_t * (d @ T_sc[:3, 2])).astype(np.float32)  # z along the optical axis
    depth[~np.isfinite(depth)] = np.nan
    depth += rng.normal(0.0, depth_sigma_m, depth.shape).astype(np.float32) if depth_sigma_m else 0
    if color_sigma:
        rgb = np.clip(rgb + rng.normal(0, color_sigma, rgb.shape), 0, 255).astype(np.uint8)
    T_ws = yaw(yaw_deg)
    frame = RGBDFrame(rgb, depth, k, T_ws @ T_sc, 0, 0, "head_camera")
    out = [
        SocketTruth(T_ws[:3, :3] @ np.array(c) + T_ws[:3, 3], T_ws[:3, :3] @ [0.0, 1.0, 0.0])
        for c in truths
    ]
    return frame, out


@dataclass
class CableTruth:
    centerline_m: np.ndarray  # (M, 3) world, from the plug's tip end to the far end
    radius_m: float
    plug_len_m: float
    plug_r_m: float


def cable_centerline(wall_y=-0.60, tip_x=0.05, tip_z=0.40, length_m=0.5, sag_m=0.12, n=400):
    """A sagging cable from the wall (plug end, smallest y) towards the robot, slightly curved
    sideways: y from the wall to wall + 0.8 length; x and z quadratic in y."""
    s = np.linspace(0.0, 1.0, n)
    y = wall_y + 0.06 + 0.8 * length_m * s
    x = tip_x + 0.08 * s**2
    z = tip_z - 4 * sag_m * s * (1 - s) * 0.5 - 0.05 * s
    return np.stack([x, y, z], axis=-1)


def _tube_points(c: np.ndarray, r: float, step_m: float) -> np.ndarray:
    seg = np.diff(c, axis=0)
    L = np.linalg.norm(seg, axis=1)
    s = np.concatenate([[0], np.cumsum(L)])
    ss = np.arange(0, s[-1], step_m)
    cc = np.stack([np.interp(ss, s, c[:, i]) for i in range(3)], axis=-1)
    t = np.gradient(cc, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    a = np.cross(t, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(t, a)
    th = np.linspace(0, 2 * np.pi, max(int(2 * np.pi * r / step_m), 12), endpoint=False)
    return (
        cc[:, None, :]
        + r * (np.cos(th)[None, :, None] * a[:, None] + np.sin(th)[None, :, None] * b[:, None])
    ).reshape(-1, 3)


def wrist_frame(
    wall_y=-0.60,
    radius_m=0.004,
    plug_len_m=0.045,
    plug_r_m=0.009,
    with_plug=True,
    eye=(-0.45, -0.12, 0.72),
    target=(0.0, -0.40, 0.28),
    depth_sigma_m=0.0,
    seed=0,
    size=(640, 480),
    f_px=615.0,
    centerline=None,
) -> tuple[RGBDFrame, CableTruth]:
    """A wrist-camera frame of the cable (dark tube) with its plug (thicker, at the wall end)."""
    w, h = size
    k = Intrinsics(w, h, f_px, f_px, (w - 1) / 2, (h - 1) / 2)
    T_wc = look_at(eye, target)
    c = cable_centerline(wall_y) if centerline is None else centerline
    tang = c[0] - c[1]
    tang /= np.linalg.norm(tang)
    plug_c = np.stack([c[0] + tang * s for s in np.linspace(0, plug_len_m, 40)])
    pts = _tube_points(c, radius_m, 0.0006)
    if with_plug:
        pts = np.concatenate([pts, _tube_points(plug_c, plug_r_m, 0.0006)])
    _, d = _rays(k, T_wc)
    eye_w = T_wc[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wall_y - eye_w[1]) / d[..., 1]
    depth = np.where(t > 0, t * (d @ T_wc[:3, 2]), np.nan).astype(np.float32)
    rgb = np.empty((h, w, 3), np.uint8)
    rgb[:] = WALL_RGB
    p_cam = (pts - eye_w) @ T_wc[:3, :3]
    u = np.round(k.fx * p_cam[:, 0] / p_cam[:, 2] + k.cx).astype(int)
    v = np.round(k.fy * p_cam[:, 1] / p_cam[:, 2] + k.cy).astype(int)
    ok = (u >= 0) & (u < w) & (v >= 0) & (v < h) & (p_cam[:, 2] > 0)
    u, v, z = u[ok], v[ok], p_cam[ok, 2]
    order = np.argsort(-z)  # far first; nearer points overwrite
    u, v, z = u[order], v[order], z[order]
    closer = z < np.nan_to_num(depth[v, u], nan=np.inf)
    depth[v[closer], u[closer]] = z[closer]
    rgb[v[closer], u[closer]] = DARK_RGB
    if depth_sigma_m:
        depth += (
            np.random.default_rng(seed).normal(0, depth_sigma_m, depth.shape).astype(np.float32)
        )
    full = np.concatenate([plug_c[::-1], c]) if with_plug else c
    frame = RGBDFrame(rgb, depth, k, T_wc, 0, 0, "wrist_camera")
    return frame, CableTruth(full, radius_m, plug_len_m, plug_r_m)


def distance_to_polyline(p: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance (N,) of points (N, 3) to the polyline c (M, 3)."""
    a, b = c[:-1], c[1:]
    ab = b - a
    out = np.full(len(p), np.inf)
    for i in range(0, len(p), 2000):
        q = p[i : i + 2000, None, :]
        t = np.clip(((q - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0, 1)
        dist = np.linalg.norm(q - (a + t[..., None] * ab), axis=-1).min(axis=1)
        out[i : i + 2000] = dist
    return out
