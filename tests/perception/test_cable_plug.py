"""The plug's tip from its visible surface: a capsule nose seen by a pinhole camera (ray cast
here, independently of the code), free or hidden inside a socket's face."""

from __future__ import annotations

import numpy as np
from synthetic_scenes import look_at as _look_at

from drivers.protocol import Intrinsics
from service.perception.cable_plug import PlugView, front_of_plug, nose_occluded
from service.perception.config import CableConfig

K = Intrinsics(640, 480, 600.0, 600.0, 319.5, 239.5)
R_NOSE = 0.009


def _cast(T_wc, tip, axis, length, radius, wall_y=None):
    """Depth image and visible world points of a capsule (tip end at ``tip``, its axis ``axis``
    pointing out of the cable) in front of a far background (3 m), optionally behind a wall
    plane y = wall_y standing at the tip (the socket's face: nothing beyond it is seen). Rays
    are marched in 0.25 mm steps through the plug's neighbourhood only (plain and certain)."""
    o = T_wc[:3, 3]
    p0 = tip - axis * length
    c = (T_wc[:3, :3].T @ np.stack([p0 - o, tip - o]).T).T  # ends in the camera frame
    uv = np.stack([K.fx * c[:, 0] / c[:, 2] + K.cx, K.fy * c[:, 1] / c[:, 2] + K.cy], 1)
    pad = 40
    u_lo, v_lo = (np.floor(uv.min(axis=0)) - pad).astype(int)
    u_hi, v_hi = (np.ceil(uv.max(axis=0)) + pad).astype(int)
    v, u = np.mgrid[v_lo:v_hi, u_lo:u_hi]
    d = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], -1) @ T_wc[:3, :3].T
    t_mid = float(np.linalg.norm(tip - o))
    best = np.full(u.shape, np.inf)
    for t in np.arange(t_mid - 0.1, t_mid + 0.1, 0.00025):
        w = o + d * t - p0
        s = np.clip(w @ axis, 0.0, length)
        inside = np.linalg.norm(w - s[..., None] * axis, axis=-1) <= radius
        if wall_y is not None:
            inside &= (o[1] + d[..., 1] * t) >= wall_y  # hidden behind the face
        best = np.where(inside & (best == np.inf), t, best)
    back = np.full(u.shape, 3.0)
    if wall_y is not None:
        back = (wall_y - o[1]) / d[..., 1]
    seen = np.minimum(best, back)
    depth = np.full((K.height, K.width), 3.0, np.float32)
    depth[v_lo:v_hi, u_lo:u_hi] = seen
    hit = np.isfinite(best) & (best <= back)
    return depth, o + d[hit] * best[hit][:, None]


def _tip_estimate(pts, axis, view, cfg):
    # perception's points were moved axis_offset_m along their rays (cable_cloud.axis_points_world)
    ray = pts - view.camera_position_m
    pts = pts + cfg.axis_offset_m * ray / np.linalg.norm(ray, axis=1, keepdims=True)
    c = pts.mean(axis=0)
    return front_of_plug((pts - c) @ axis, c, axis, cfg, view)


def test_a_free_round_nose_gives_the_tip_not_the_silhouette():
    axis = np.array([0.0, -1.0, 0.1]) / np.linalg.norm([0.0, -1.0, 0.1])
    tip = np.array([0.0, -0.45, 0.30])
    T = _look_at(np.array([0.10, -0.05, 0.80]), tip)  # behind and above, as the wrist camera
    depth, pts = _cast(T, tip, axis, 0.05, R_NOSE)
    cfg = CableConfig(plug_nose_radius_m=R_NOSE)
    est, occluded = _tip_estimate(pts, axis, PlugView(depth, K, T), cfg)
    assert occluded is False
    raw = float(((pts - tip) @ axis).max())  # the silhouette reaches several mm beyond the tip
    assert raw > 0.005
    assert abs(float((est - tip) @ axis)) < 0.002


def test_a_nose_inside_a_socket_face_is_seen_as_cut_at_the_face():
    axis = np.array([0.0, -1.0, 0.0])
    tip = np.array([0.0, -0.45, 0.30])  # seated: the tip at the face plane y = -0.45
    T = _look_at(np.array([0.10, -0.05, 0.80]), tip)
    depth, pts = _cast(T, tip, axis, 0.05, R_NOSE, wall_y=-0.45)
    cfg = CableConfig(plug_nose_radius_m=R_NOSE)
    est, occluded = _tip_estimate(pts, axis, PlugView(depth, K, T), cfg)
    assert occluded is True
    assert abs(float((est - tip) @ axis)) < 0.002


def test_probe_depth_decides_occlusion():
    T = _look_at(np.array([0.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    point = np.array([0.0, 1.0, 0.0])  # straight ahead, 1 m deep
    near = np.full((K.height, K.width), 0.95, np.float32)
    far = np.full((K.height, K.width), 1.30, np.float32)
    holes = np.zeros((K.height, K.width), np.float32)  # no returns: nothing to tell
    a = np.array([0.0, 1.0, 0.0])
    assert nose_occluded(point - 0.009 * a, a, 0.009, PlugView(near, K, T))
    assert not nose_occluded(point - 0.009 * a, a, 0.009, PlugView(far, K, T))
    assert not nose_occluded(point - 0.009 * a, a, 0.009, PlugView(holes, K, T))


def test_without_a_view_the_front_point_is_the_tip():
    s = np.array([-0.03, -0.01, 0.0, 0.004, 0.005])
    c, a = np.zeros(3), np.array([0.0, -1.0, 0.0])
    tip, occluded = front_of_plug(s, c, a, CableConfig(), None)
    assert occluded is None
    np.testing.assert_allclose(tip, [0.0, -0.004, 0.0])  # the 2nd furthest: one outlier ignored


def test_a_dark_bore_a_gap_beyond_the_held_plug_is_not_its_end():
    """Held in front of a socket, the hole's bore (dark, ranged) lies a gap beyond the plug's
    tip along its axis; the held stretch's farthest points are the bore's, but the plug is the
    one moulded onto the cable: its tip is found, the bore dropped."""
    from service.perception.cable_plug import split_plug

    rng = np.random.default_rng(3)
    jaws, x = np.zeros(3), np.array([0.0, -1.0, 0.0])  # the held stretch leaves along x

    def tube(s0, s1, radius, n):
        s = rng.uniform(s0, s1, n)
        side = rng.normal(0.0, radius / 3, (n, 3)) * [1.0, 0.0, 1.0]
        return jaws + s[:, None] * x + side, np.full(n, radius)

    parts = [tube(0.02, 0.20, 0.004, 1800), tube(0.20, 0.25, 0.009, 800)]
    bore = tube(0.27, 0.285, 0.005, 300)  # 2 cm beyond the plug's tip
    for with_bore in (False, True):
        pts, radii = (np.concatenate(a) for a in zip(*(parts + [bore] * with_bore), strict=True))
        cable, plug = split_plug(pts, radii, CableConfig(), None, jaws)
        assert plug is not None, f"bore {with_bore}: no plug identified"
        assert abs(float(plug.tip_m @ x) - 0.25) < 0.004, f"bore {with_bore}: tip {plug.tip_m}"
        assert np.all(cable @ x < 0.25)  # neither plug nor bore left in the cable
