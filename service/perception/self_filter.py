"""The robot self-filter: the pixels where the arm itself is, so that its dark links and fingers
are never taken for the cable (MoveIt's robot_self_filter does the same on point clouds).

The arm's geometry comes from the service's own knowledge (the measured joints on `arm/state`
and the arm model), never from the simulator: every link is a capsule between consecutive link
origins of :meth:`ArmModel.link_origins_m` with its radius from ``LINK_RADII_M`` plus
``margin_m``, the palm and the three fingers as capsules at their open or closed positions (the
hand's dimensions below; the held cable between the fingers stays visible). Capsules are
projected with the camera intrinsics and drawn as thick lines; a capsule with an end behind
the camera is clipped to the near plane.

With the depth image the silhouette is refined in 3-D (as MoveIt's filter tests points against
the padded robot): a silhouette pixel whose measured point lies outside every padded capsule is
something seen beside or in front of the arm, not the arm, and is given back. The silhouette
is a conservative hull: seen from behind and above the hand, the palm's padded capsule covers
the held cable in front of the jaws, and without that stretch too little of the cable is left
to model. Pixels without a return stay masked (no evidence that they are not the arm).
"""

from __future__ import annotations

import cv2
import numpy as np

from drivers.protocol import Intrinsics
from service.kinematics.jaco import LINK_RADII_M, ArmModel
from service.perception import arm_kernels as ak

NEAR_M = 0.05
_NO_TEST = np.zeros((0, 0), bool)
#: The three-finger hand in the end-effector frame [m]: the palm PALM_Z_M behind the jaws'
#: centre along the approach axis, finger capsules from the palm to FINGER_TIP_Z_M, one finger
#: on +y and two on -y FINGER_SPREAD_M apart along x, at a half gap of ~4.5 cm open (the JACO's
#: hand opens to ~9 cm) or ~1.3 cm closed on a cable.
PALM_Z_M = -0.07
FINGER_TIP_Z_M = 0.02
FINGER_RADIUS_M = 0.01
FINGER_SPREAD_M = 0.015
FINGER_HALF_GAP_OPEN_M = 0.045
FINGER_HALF_GAP_CLOSED_M = 0.014


class SelfFilter:
    """``mask(q_rad, intrinsics, T_world_camera)`` -> bool (H, W), True on the arm."""

    def __init__(self, margin_m: float = 0.01, model: ArmModel | None = None) -> None:
        if not margin_m >= 0:
            raise ValueError(f"self-filter: margin_m >= 0 expected, got {margin_m}")
        self.model = model or ArmModel()
        self.margin_m = margin_m

    def capsules_world(
        self, q_rad: np.ndarray, closed: bool | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p0 (M, 3), p1 (M, 3), radius (M,)) of the arm's capsules in world [m]: the links,
        the palm (link_6 to ``PALM_Z_M`` behind the jaws) and the three fingers (palm to just
        past the jaws, at their half gap: open, or closed on a cable when ``closed``)."""
        links = self.model.link_origins_m(q_rad)  # base, link_1..link_6, end effector
        T_ee = self.model.forward_kinematics(q_rad)
        R, o = T_ee[:3, :3], T_ee[:3, 3]
        palm = o + PALM_Z_M * R[:, 2]
        half_gap = FINGER_HALF_GAP_CLOSED_M if closed else FINGER_HALF_GAP_OPEN_M
        f_xy = [(0.0, half_gap), (FINGER_SPREAD_M, -half_gap), (-FINGER_SPREAD_M, -half_gap)]
        f0 = [o + R @ np.array([x, y, PALM_Z_M]) for x, y in f_xy]
        f1 = [o + R @ np.array([x, y, FINGER_TIP_Z_M]) for x, y in f_xy]
        p0 = np.vstack([links[:6], links[6:7], f0])
        p1 = np.vstack([links[1:7], palm[None], f1])
        radius = (
            np.array([*LINK_RADII_M[:6], LINK_RADII_M[6], *[FINGER_RADIUS_M] * 3]) + self.margin_m
        )
        return p0, p1, radius

    def mask(
        self,
        q_rad: np.ndarray,
        k: Intrinsics,
        T_world_camera: np.ndarray,
        closed: bool | None = None,
        depth_m: np.ndarray | None = None,
        test: np.ndarray | None = None,
    ) -> np.ndarray:
        """Pixels covered by the arm in a (k.height, k.width) image (``closed``: the fingers'
        state from `arm/state`; None draws them open, the larger envelope). With ``depth_m``
        (metres, 0/NaN without a return), silhouette pixels whose point lies outside every
        padded capsule are not the arm (module docstring); ``test`` (bool (H, W)) limits that
        test to some pixels (e.g. the dark ones: only they can be taken for the cable)."""
        out = np.zeros((k.height, k.width), np.uint8)
        p0, p1, radius = self.capsules_world(q_rad, closed)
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
        mask = out.astype(bool)
        if depth_m is not None and depth_m.shape == mask.shape:
            mask &= ~outside_capsules(mask, depth_m, k, T_world_camera, (p0, p1, radius), test)
        return mask


def outside_capsules(
    mask: np.ndarray,
    depth_m: np.ndarray,
    k: Intrinsics,
    T_world_camera: np.ndarray,
    capsules: tuple[np.ndarray, np.ndarray, np.ndarray],
    test: np.ndarray | None = None,
) -> np.ndarray:
    """The pixels of ``mask`` (and ``test``) with a return whose deprojected point lies farther
    than its radius from every capsule's segment (bool (H, W))."""
    out = np.zeros(mask.shape, bool)
    p0, p1, radius = (np.ascontiguousarray(a, dtype=np.float64) for a in capsules)
    ak.outside_capsules(
        np.ascontiguousarray(mask, dtype=bool),
        _depth(depth_m),
        _NO_TEST if test is None else np.ascontiguousarray(test, dtype=bool),
        float(k.fx), float(k.fy), float(k.cx), float(k.cy),
        np.ascontiguousarray(T_world_camera, dtype=np.float64),
        p0, p1, radius, out,
    )  # fmt: skip
    return out


def _depth(depth_m: np.ndarray) -> np.ndarray:
    """A depth image as the kernels are compiled for: C-contiguous float32 or float64."""
    if depth_m.dtype not in (np.float32, np.float64):
        return np.ascontiguousarray(depth_m, dtype=np.float32)
    return np.ascontiguousarray(depth_m)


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


def behind_the_jaws(
    dark: np.ndarray,
    depth_m: np.ndarray,
    k: Intrinsics,
    T_world_camera: np.ndarray,
    T_world_ee: np.ndarray,
    ahead_m: tuple[float, float],
) -> np.ndarray:
    """Dark pixels that are not on the held stretch of cable (bool (H, W)).

    While the gripper holds the cable, the model must describe the stretch between the jaws and
    the plug: the grasp pose puts the end effector's x axis along the cable towards the tip, so
    that stretch lies at distances ``ahead_m`` = (lo, hi) in front of the jaws along x. Dark
    pixels whose point lies outside that slab (the cable hanging behind the hand towards its
    anchor, the far wall's shadows) are returned, to be removed before detection, and so are
    dark pixels without a depth (the empty sockets' holes). Only dark pixels with a depth are
    deprojected, so this stays cheap. ``dark``: bool (H, W), the dark pixels (gray level at most
    ``[perception.cable] dark_max_gray``, those that can be taken for the cable).
    """
    out = np.zeros(dark.shape, bool)
    T_ee = np.asarray(T_world_ee, dtype=np.float64)
    ak.off_the_slab(
        np.ascontiguousarray(dark, dtype=bool),
        _depth(depth_m),
        float(k.fx), float(k.fy), float(k.cx), float(k.cy),
        np.ascontiguousarray(T_world_camera, dtype=np.float64),
        np.ascontiguousarray(T_ee[:3, 3]), np.ascontiguousarray(T_ee[:3, 0]),
        float(ahead_m[0]), float(ahead_m[1]), out,
    )  # fmt: skip
    return out
