"""Pinhole geometry of an RGB-D frame: frame validation, deprojection, camera -> world.

The camera's optical frame is x right, y down, z forward (OpenCV); depth is metres along z.
"""

from __future__ import annotations

import math

import numpy as np

from drivers.protocol import Intrinsics, RGBDFrame


def frame_problem(frame: RGBDFrame) -> str | None:
    """Why ``frame`` cannot be used (shapes, dtypes, intrinsics, pose), or None when it can.

    Checked: color uint8 (H, W, 3), depth float (H, W) of the same H, W, intrinsics of that size
    with finite positive focal lengths, a finite (4, 4) rigid T_world_camera.
    """
    if not isinstance(frame, RGBDFrame):
        return f"expected an RGBDFrame, got {type(frame).__name__}"
    color, depth = frame.color, frame.depth_m
    if not isinstance(color, np.ndarray) or color.ndim != 3 or color.shape[2] != 3:
        got = getattr(color, "shape", type(color).__name__)
        return f"color must be an (H, W, 3) array, got {got}"
    if color.dtype != np.uint8:
        return f"color must be uint8, got {color.dtype}"
    if color.shape[0] < 8 or color.shape[1] < 8:
        return f"color image too small: {color.shape[1]}x{color.shape[0]}"
    if not isinstance(depth, np.ndarray) or depth.ndim != 2 or depth.dtype.kind != "f":
        got = getattr(depth, "shape", type(depth).__name__)
        return f"depth must be a float (H, W) array, got {got} {getattr(depth, 'dtype', '')}"
    if depth.shape != color.shape[:2]:
        h, w = color.shape[:2]
        return f"color {w}x{h} and depth {depth.shape[1]}x{depth.shape[0]} differ"
    k = frame.intrinsics
    if (k.width, k.height) != (color.shape[1], color.shape[0]):
        return (
            f"intrinsics are for {k.width}x{k.height}, image is {color.shape[1]}x{color.shape[0]}"
        )
    if not all(math.isfinite(x) for x in (k.fx, k.fy, k.cx, k.cy)) or k.fx <= 0 or k.fy <= 0:
        return f"intrinsics must be finite with fx, fy > 0, got fx={k.fx} fy={k.fy}"
    T = np.asarray(frame.T_world_camera, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        return f"T_world_camera must be a finite (4, 4) matrix, got shape {T.shape}"
    if not is_rotation(T[:3, :3].tolist()):
        return "T_world_camera's rotation is not orthonormal"
    return None


def is_rotation(R: list[list[float]], tol: float = 1e-4) -> bool:
    """True when the 3x3 ``R`` (nested lists) is orthonormal within ``tol`` per entry of
    R R^T - I and right-handed (det > 0). In Python floats: numpy's calls on a 3x3 matrix cost
    ten times the arithmetic, once per frame."""
    for i in range(3):
        for j in range(3):
            dot = R[i][0] * R[j][0] + R[i][1] * R[j][1] + R[i][2] * R[j][2]
            if abs(dot - (1.0 if i == j else 0.0)) > tol:
                return False
    (a, b, c), (d, e, f), (g, h, k) = R
    return a * (e * k - f * h) - b * (d * k - f * g) + c * (d * h - e * g) >= 0


def deproject(u: np.ndarray, v: np.ndarray, z_m: np.ndarray, k: Intrinsics) -> np.ndarray:
    """Camera-frame points (N, 3) [m] of pixels (u, v) at depths z [m] (paper eq. 1).

    Inverse of the perspective projection u = fx X / Z + cx, v = fy Y / Z + cy (eq. 1 with the
    principal point): X = (u - cx) Z / fx, Y = (v - cy) Z / fy.
    """
    z = np.asarray(z_m, dtype=np.float64)
    x = (np.asarray(u, dtype=np.float64) - k.cx) * z / k.fx
    y = (np.asarray(v, dtype=np.float64) - k.cy) * z / k.fy
    return np.stack([x, y, z], axis=-1)


def project(p_camera: np.ndarray, k: Intrinsics) -> np.ndarray:
    """Pixels (N, 2) of camera-frame points (N, 3) (eq. 1 with the principal point)."""
    p = np.atleast_2d(p_camera)
    return np.stack([k.fx * p[:, 0] / p[:, 2] + k.cx, k.fy * p[:, 1] / p[:, 2] + k.cy], axis=-1)


def transform(T_a_b: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    """Points (N, 3) in frame b mapped into frame a."""
    return np.asarray(p_b) @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def valid_depth(depth_m: np.ndarray, lo_m: float, hi_m: float) -> np.ndarray:
    """Mask of depths that are returns within [lo_m, hi_m] (0 and NaN are no return)."""
    with np.errstate(invalid="ignore"):
        return (depth_m >= lo_m) & (depth_m <= hi_m)
