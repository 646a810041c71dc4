"""The robot self-filter: the pixels where the arm itself is, so that its dark links and fingers
are never taken for the cable (MoveIt's robot_self_filter does the same on point clouds).

The arm's geometry comes from the service's own knowledge (the measured joints on `arm/state`
and the arm model), never from the simulator: every link is a capsule between consecutive link
origins of :meth:`ArmModel.link_origins_m` with its radius from ``LINK_RADII_M`` plus
``margin_m``, and the hand is one capsule from link_6 to ``hand_reach_m`` past the jaws' centre
along the approach axis, of radius ``hand_radius_m`` (it covers the open fingers). Capsules are
projected with the camera intrinsics and drawn as thick lines; a capsule with an end behind
the camera is clipped to the near plane.
"""

from __future__ import annotations

import cv2
import numpy as np

from drivers.jaco.model import LINK_RADII_M, ArmModel
from drivers.protocol import Intrinsics

NEAR_M = 0.05


class SelfFilter:
    """``mask(q_rad, intrinsics, T_world_camera)`` -> bool (H, W), True on the arm."""

    def __init__(self, margin_m: float = 0.01, hand_radius_m: float = 0.05,
                 hand_reach_m: float = 0.03, model: ArmModel | None = None) -> None:
        if margin_m < 0 or hand_radius_m <= 0:
            raise ValueError(f"self-filter: margin_m >= 0 and hand_radius_m > 0 expected, got "
                             f"{margin_m}, {hand_radius_m}")
        self.model = model or ArmModel()
        self.margin_m = margin_m
        self.hand_radius_m = hand_radius_m
        self.hand_reach_m = hand_reach_m

    def capsules_world(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p0 (M, 3), p1 (M, 3), radius (M,)) of the arm's capsules in world [m]."""
        links = self.model.link_origins_m(q_rad)  # base, link_1..link_6, end effector
        T_ee = self.model.forward_kinematics(q_rad)
        jaws_end = T_ee[:3, 3] + self.hand_reach_m * T_ee[:3, 2]
        p0 = np.vstack([links[:6], links[6:7]])
        p1 = np.vstack([links[1:7], jaws_end[None]])
        radius = np.array([*LINK_RADII_M[:6], self.hand_radius_m]) + self.margin_m
        return p0, p1, radius

    def mask(self, q_rad: np.ndarray, k: Intrinsics, T_world_camera: np.ndarray) -> np.ndarray:
        """Pixels covered by the arm in a (k.height, k.width) image."""
        out = np.zeros((k.height, k.width), np.uint8)
        p0, p1, radius = self.capsules_world(q_rad)
        T_cw = np.linalg.inv(T_world_camera)
        a = p0 @ T_cw[:3, :3].T + T_cw[:3, 3]
        b = p1 @ T_cw[:3, :3].T + T_cw[:3, 3]
        f = max(k.fx, k.fy)
        for pa, pb, r in zip(a, b, radius, strict=True):
            seg = _clip_near(pa, pb)
            if seg is None:
                continue
            pa, pb = seg
            ua, ub = _pixel(pa, k), _pixel(pb, k)
            if ua is None or ub is None:
                continue
            _draw_cone(out, np.array(ua, float), np.array(ub, float), r * f / pa[2], r * f / pb[2])
        return out.astype(bool)


def _draw_cone(out: np.ndarray, ua: np.ndarray, ub: np.ndarray, ra: float, rb: float) -> None:
    """A projected capsule: discs of radius ra, rb [px] at its ends (each end's own depth) and
    the quadrilateral joining them (a conservative hull of the perspective silhouette)."""
    lim = 4 * max(out.shape)
    ra, rb = min(ra, lim), min(rb, lim)
    cv2.circle(out, (int(round(ua[0])), int(round(ua[1]))), int(np.ceil(ra)), 1, -1)
    cv2.circle(out, (int(round(ub[0])), int(round(ub[1]))), int(np.ceil(rb)), 1, -1)
    d = ub - ua
    n = np.hypot(*d)
    if n < 1e-9:
        return
    perp = np.array([-d[1], d[0]]) / n
    quad = np.array([ua + ra * perp, ub + rb * perp, ub - rb * perp, ua - ra * perp])
    cv2.fillConvexPoly(out, np.round(quad).astype(np.int32), 1)


def _clip_near(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The part of segment a-b in front of the near plane z = NEAR_M (camera frame)."""
    if a[2] < NEAR_M and b[2] < NEAR_M:
        return None
    if a[2] < NEAR_M:
        a = b + (a - b) * (b[2] - NEAR_M) / (b[2] - a[2])
    elif b[2] < NEAR_M:
        b = a + (b - a) * (a[2] - NEAR_M) / (a[2] - b[2])
    return a, b


def _pixel(p: np.ndarray, k: Intrinsics) -> tuple[int, int] | None:
    u = k.fx * p[0] / p[2] + k.cx
    v = k.fy * p[1] / p[2] + k.cy
    lim = 1e5
    if not (abs(u) < lim and abs(v) < lim):
        return None
    return int(round(u)), int(round(v))


def behind_the_jaws(color: np.ndarray, depth_m: np.ndarray, k: Intrinsics, T_world_camera: np.ndarray,
                    T_world_ee: np.ndarray, dark_max_gray: int, ahead_m: tuple[float, float]) -> np.ndarray:
    """Dark pixels that are not on the held stretch of cable (bool (H, W)).

    While the gripper holds the cable, the model must describe the stretch between the jaws and
    the plug: the grasp pose puts the end effector's x axis along the cable towards the tip, so
    that stretch lies at distances ``ahead_m`` = (lo, hi) in front of the jaws along x. Dark
    pixels whose point lies outside that slab (the cable hanging behind the hand towards its
    anchor, the far wall's shadows) are returned, to be removed before detection, and so are
    dark pixels without a depth (the empty sockets' holes). Only dark pixels with a depth are
    deprojected, so this stays cheap.
    """
    gray = color.mean(axis=2) if color.ndim == 3 else color
    dark = gray <= dark_max_gray
    has_depth = (depth_m > 0) & np.isfinite(depth_m)
    out = dark & ~has_depth  # dark without a return (socket holes, edges): never the held cable
    v, u = np.nonzero(dark & has_depth)
    if len(u) == 0:
        return out
    z = depth_m[v, u].astype(np.float64)
    p_cam = np.stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z], axis=1)
    p_world = p_cam @ T_world_camera[:3, :3].T + T_world_camera[:3, 3]
    s = (p_world - T_world_ee[:3, 3]) @ T_world_ee[:3, 0]
    off = (s < ahead_m[0]) | (s > ahead_m[1])
    out[v[off], u[off]] = True
    return out
