"""Per-camera pixel rays, computed once per camera and reused by every frame.

The ray of pixel (u, v) (integer pixel centres) is p(t) = o + t * d(u, v) with
d = R_world_camera @ [x_u, y_v, 1], x_u = (u - cx) / fx, y_v = (v - cy) / fy. Because the optical
z component of d is 1, the ray parameter t of a hit IS its depth along the optical axis, the
value a depth camera reports. Every quantity the ray casts need is linear in (x_u, y_v), so a
dot product c . d is ``(R^T c) . [x_u, y_v, 1]``, a broadcast of a row by a column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.camera import CameraModel


@dataclass(frozen=True, eq=False)
class CameraRays:
    """x_u: (W,) and y_v: (H,) normalised image coordinates; dd: (H, W) |d|^2 = x^2 + y^2 + 1;
    R: (3, 3) rotation world <- camera; origin_m: (3,) the optical centre in ``world``;
    fx, fy, cx, cy: the intrinsics [px]; inv_norm: (H * W,) float32 1 / |d|, flat."""

    x_u: np.ndarray
    y_v: np.ndarray
    dd: np.ndarray
    R: np.ndarray
    origin_m: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float
    inv_norm: np.ndarray

    @classmethod
    def of(cls, camera: CameraModel) -> CameraRays:
        k = camera.intrinsics
        x_u = (np.arange(k.width, dtype=float) - k.cx) / k.fx
        y_v = (np.arange(k.height, dtype=float) - k.cy) / k.fy
        dd = x_u[None, :] ** 2 + y_v[:, None] ** 2 + 1.0
        T = camera.T_world_camera
        inv_norm = (1.0 / np.sqrt(dd)).astype(np.float32).ravel()
        return cls(
            x_u, y_v, dd, T[:3, :3].copy(), T[:3, 3].copy(), k.fx, k.fy, k.cx, k.cy, inv_norm
        )

    def dot(self, c_world: np.ndarray, rows: slice = slice(None), cols: slice = slice(None)):
        """c . d(u, v) for a world vector c, over the pixel block [rows, cols], shape (h, w)."""
        cc = self.R.T @ c_world
        return (cc[0] * self.x_u[cols])[None, :] + (cc[1] * self.y_v[rows] + cc[2])[:, None]

    def directions(self) -> np.ndarray:
        """World ray directions d, shape (H, W, 3) (not unit: optical z component 1)."""
        return np.stack([self.dot(e) for e in np.eye(3)], axis=-1)

    def key(self) -> tuple:
        return (
            self.x_u.size,
            self.y_v.size,
            self.fx,
            self.fy,
            self.cx,
            self.cy,
            self.R.tobytes(),
            self.origin_m.tobytes(),
        )
