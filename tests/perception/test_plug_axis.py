"""The plug's axis from the visible surface of a stepped body of revolution (a 10 mm head over
the front 16 mm of a 7 mm body, as the simulator's HDMI plug), ray cast here analytically,
seen obliquely by a pinhole camera: moved per cross-section, the axis is recovered; moved by one
radius (the defect ``plug_axis`` fixes) it tilts towards the camera."""

from __future__ import annotations

import numpy as np
from synthetic_scenes import look_at

from service.perception.config import CableConfig
from service.perception.plug_axis import plug_axis, principal_axis

SECTIONS = (
    (0.0, 0.016, 0.010),
    (0.016, 0.040, 0.007),
)  # (from, to along the plug from its tip, radius)
OFFSET_M = 0.004  # what perception already moved every point along its ray


def _visible_surface(eye, tip, axis, n=160):
    """Nearest hits of a fan of rays from ``eye`` on the sections' cylindrical sides."""
    T = look_at(eye, tip - 0.02 * axis)
    g = np.linspace(-0.06, 0.06, n)
    gu, gv = np.meshgrid(g, g)
    d = np.stack([gu, gv, np.ones_like(gu)], -1).reshape(-1, 3) @ T[:3, :3].T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    best = np.full(len(d), np.inf)
    w = eye - tip
    for lo, hi, r in SECTIONS:
        dp = d - (d @ axis)[:, None] * axis  # |(w + t d) x a|² = r²: a quadratic in t
        wp = w - (w @ axis) * axis
        A, B, C = (dp * dp).sum(1), 2 * dp @ wp, wp @ wp - r * r
        disc = B * B - 4 * A * C
        t = (-B - np.sqrt(np.maximum(disc, 0))) / (2 * A)
        s = -(w + t[:, None] * d) @ axis  # distance behind the tip
        hit = (disc > 0) & (t > 0) & (s >= lo) & (s <= hi)
        best = np.where(hit & (t < best), t, best)
    ok = np.isfinite(best)
    p = eye + best[ok, None] * d[ok]
    s = -(p - tip) @ axis
    radius = np.select([s < SECTIONS[0][1]], [SECTIONS[0][2]], SECTIONS[1][2])
    return p + OFFSET_M * d[ok], radius  # as perception hands them over


def _angle_deg(u, v):
    return float(np.degrees(np.arccos(np.clip(abs(u @ v), -1.0, 1.0))))


def _case(eye):
    tip = np.array([0.1, -0.6, 0.3])
    axis = np.array([0.15, -1.0, -0.25])
    axis /= np.linalg.norm(axis)
    return _visible_surface(np.asarray(eye, float), tip, axis), axis


def test_a_stepped_plug_seen_obliquely_gives_its_axis():
    cfg = CableConfig()
    for eye in ([0.25, -0.25, 0.55], [-0.1, -0.3, 0.6], [0.3, -0.35, 0.2]):
        (p, radius), axis = _case(eye)
        assert len(p) > 300
        _, first = principal_axis(p)
        got = plug_axis(p, radius, first if first @ axis > 0 else -first, np.asarray(eye), cfg)
        assert got @ axis > 0
        assert _angle_deg(got, axis) < 1.5  # 0.25-1.1: cross-sections the head half hides


def test_one_radius_for_the_whole_plug_tilts_its_axis():
    """The defect: every point moved by one radius, the head's points stay nearer the camera."""
    (p, radius), axis = _case([0.25, -0.25, 0.55])
    ray = p - np.array([0.25, -0.25, 0.55])
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    _, uniform = principal_axis(p + (np.median(radius) - OFFSET_M) * ray)
    assert _angle_deg(uniform, axis) > 4.0  # 5.6
