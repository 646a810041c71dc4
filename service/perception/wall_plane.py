"""The wall plane from the head camera's depth: RANSAC (Open3D) then a least-squares refit.

Open3D's ``segment_plane`` holds the GIL while it runs (it does not release it, and the service's
100 Hz loop waits for it): it runs on an evenly strided subsample of at most
``plane_ransac_points`` points, which is plenty to find the plane, and the consensus (which
points are within ``plane_distance_m`` of it) and the refit use every point.

Paper III-A: "RANSAC is applied to detect the wall plane from the point cloud ... the x axis of
the target socket frame is set along this normal vector."
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from drivers.protocol import Intrinsics
from service.perception.camera_geometry import deproject, valid_depth
from service.perception.config import SocketConfig

MAX_PLANE_TRIES = 3
LOCAL_MIN_POINTS = 30


@dataclass(frozen=True)
class WallPlane:
    """n · p + offset = 0 in the camera frame, n a unit vector pointing out of the wall (towards
    the camera, so the camera's origin has signed distance ``offset_m`` > 0).

    inlier_ratio: RANSAC inliers / sampled valid points. depth_range_m: the inliers' depths'
    5th to 95th percentile.
    """

    normal_camera: np.ndarray
    offset_m: float
    inlier_ratio: float
    inlier_count: int
    depth_range_m: tuple[float, float]

    def signed_distance_m(self, p_camera: np.ndarray) -> np.ndarray:
        """Distance [m] of camera-frame points from the plane, > 0 in front of the wall."""
        return np.asarray(p_camera) @ self.normal_camera + self.offset_m

    def project(self, p_camera: np.ndarray) -> np.ndarray:
        """The foot of the perpendicular from ``p_camera`` (3,) onto the plane."""
        return p_camera - self.signed_distance_m(p_camera) * self.normal_camera

    def intersect_ray(self, ray_camera: np.ndarray, height_m: float = 0.0) -> np.ndarray | None:
        """Where the ray from the camera's origin along ``ray_camera`` meets the plane parallel to
        the wall ``height_m`` in front of it (None when it does not, in front of the camera)."""
        den = float(ray_camera @ self.normal_camera)
        if abs(den) < 1e-9:
            return None
        t = (height_m - self.offset_m) / den
        return None if t <= 0 else t * ray_camera


def sample_points(depth_m: np.ndarray, k: Intrinsics, cfg: SocketConfig) -> np.ndarray:
    """Camera-frame points (N, 3) of the valid depth pixels on a grid of ``plane_stride_px``."""
    s = cfg.plane_stride_px
    sub = depth_m[s // 2 :: s, s // 2 :: s]
    vv, uu = np.nonzero(valid_depth(sub, cfg.depth_min_m, cfg.depth_max_m))
    return deproject(uu * s + s // 2, vv * s + s // 2, sub[vv, uu], k)


def refit(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane (unit normal n, offset d with n·p + d = 0) through ``points``: n is
    the singular vector of the centred points with the smallest singular value."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[2]
    return n, float(-n @ c)


def ransac_inliers(points: np.ndarray, cfg: SocketConfig) -> np.ndarray:
    """Which of ``points`` (N, 3) lie within ``plane_distance_m`` of the plane that RANSAC
    (``segment_plane``, ``plane_iterations``) finds among every k-th of them, at most
    ``plane_ransac_points``: a boolean mask (N,)."""
    step = -(-len(points) // cfg.plane_ransac_points)  # ceil
    sub = np.ascontiguousarray(points[::step], dtype=np.float64)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sub))
    model, _ = pcd.segment_plane(cfg.plane_distance_m, 3, cfg.plane_iterations)
    a, b, c, d = (float(x) for x in model)
    return np.abs(points @ np.array([a, b, c]) + d) <= cfg.plane_distance_m * np.hypot(
        a, np.hypot(b, c)
    )


def fit_wall_plane(
    depth_m: np.ndarray, k: Intrinsics, R_world_camera: np.ndarray, cfg: SocketConfig
) -> WallPlane | str:
    """The wall plane, or the reason there is none.

    RANSAC (``segment_plane``, inlier distance ``plane_distance_m``) on the sampled points; the
    winning plane is refit by least squares on its inliers and oriented towards the camera. A plane
    tilted more than ``wall_max_tilt_deg`` from vertical in world (a floor, a table) is set aside
    and RANSAC runs again on the remaining points, up to MAX_PLANE_TRIES planes.
    """
    pts = sample_points(depth_m, k, cfg)
    total = len(pts)
    if total < cfg.plane_min_points:
        return f"wall plane: {total} valid depth points, need {cfg.plane_min_points}"
    o3d.utility.random.seed(cfg.plane_seed)
    max_tilt_sin = np.sin(np.radians(cfg.wall_max_tilt_deg))
    remaining = pts
    for _ in range(MAX_PLANE_TRIES):
        if len(remaining) < cfg.plane_min_points:
            break
        inl = ransac_inliers(remaining, cfg)
        n, d = refit(remaining[inl])
        if d < 0:
            n, d = -n, -d
        if abs(float((R_world_camera @ n)[2])) <= max_tilt_sin:
            return _checked(n, d, remaining[inl], total, cfg)
        remaining = remaining[~inl]
    return f"wall plane: no plane within {cfg.wall_max_tilt_deg} deg of vertical"


def _checked(n: np.ndarray, d: float, inliers: np.ndarray, total: int, cfg: SocketConfig):
    ratio = len(inliers) / total
    if ratio < cfg.plane_min_inlier_ratio:
        return f"wall plane: inlier ratio {ratio:.2f} below {cfg.plane_min_inlier_ratio}"
    z_lo, z_hi = np.percentile(inliers[:, 2], [5, 95])
    return WallPlane(n, d, ratio, len(inliers), (float(z_lo), float(z_hi)))


def local_wall_plane(
    depth_m: np.ndarray,
    k: Intrinsics,
    u: float,
    v: float,
    R_world_camera: np.ndarray,
    cfg: SocketConfig,
) -> WallPlane | None:
    """The wall plane around a candidate hole at pixel (u, v): RANSAC (``segment_plane``) on the
    valid depth of a window ``local_window_m`` wide around it (at the window's median depth),
    least-squares refit on the inliers, oriented towards the camera; None when the window has
    fewer than ``LOCAL_MIN_POINTS`` returns, the plane holds less than half of them, or it is
    tilted more than ``wall_max_tilt_deg`` from vertical. For a room where no single plane
    covers ``plane_min_inlier_ratio`` of the view: the socket's wall is the plane around it."""
    h, w = depth_m.shape
    iu, iv = int(round(u)), int(round(v))
    if not (0 <= iu < w and 0 <= iv < h):
        return None
    r0 = 8
    seed = depth_m[max(iv - r0, 0) : iv + r0 + 1, max(iu - r0, 0) : iu + r0 + 1]
    ok = valid_depth(seed, cfg.depth_min_m, cfg.depth_max_m)
    if not ok.any():
        return None
    z = float(np.median(seed[ok]))
    half = max(int(0.5 * cfg.local_window_m * k.fx / z), 6)
    v0, v1, u0, u1 = (
        max(iv - half, 0),
        min(iv + half + 1, h),
        max(iu - half, 0),
        min(iu + half + 1, w),
    )
    step = max(1, half // 20)
    sub = depth_m[v0:v1:step, u0:u1:step]
    vv, uu = np.nonzero(valid_depth(sub, cfg.depth_min_m, cfg.depth_max_m))
    if len(vv) < LOCAL_MIN_POINTS:
        return None
    pts = deproject(uu * step + u0, vv * step + v0, sub[vv, uu], k)
    o3d.utility.random.seed(cfg.plane_seed)
    inl = pts[ransac_inliers(pts, cfg)]
    if len(inl) < max(0.5 * len(pts), 3):
        return None
    n, d = refit(inl)
    if d < 0:
        n, d = -n, -d
    if abs(float((R_world_camera @ n)[2])) > np.sin(np.radians(cfg.wall_max_tilt_deg)):
        return None
    z_lo, z_hi = np.percentile(inl[:, 2], [5, 95])
    return WallPlane(n, d, len(inl) / len(pts), len(inl), (float(z_lo), float(z_hi)))
