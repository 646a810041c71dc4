"""p1, the tangent there and the plug's extension, against curves with a known end."""

import numpy as np
import pytest

from modeling.clouds import polyline_cloud
from service.config import ServiceConfig
from service.modeling.model import fit_cable

CFG = ServiceConfig().modeling


def _bend(kappa0=1.0, kappa1=8.0, length_m=0.40):
    """A cable leaving the plug at (0, -0.54, 0.30) along +y (so the tangent out of the cable is
    exactly -y) and bending down with a curvature growing along it, κ(s) = κ0 + κ1 s (60° down
    after 40 cm), as in the simulator's scenes; a little sideways drift in x."""
    s = np.linspace(0.0, length_m, 2000)
    theta = kappa0 * s + 0.5 * kappa1 * s * s
    ds = np.diff(s, prepend=0.0)
    y = -0.54 + np.cumsum(np.cos(theta) * ds)
    z = 0.30 - np.cumsum(np.sin(theta) * ds)
    x = 0.05 * s * s
    return np.stack([x, y, z], axis=1)


def _angle_deg(u, v):
    return np.degrees(np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1)))


@pytest.mark.parametrize("seed", range(3))
def test_the_tip_refit_follows_the_end_better_than_the_whole_fit(seed):
    pts = polyline_cloud(_bend(), n=3000, noise_m=0.0015, seed=seed)
    local = fit_cable(pts, CFG)
    whole = fit_cable(pts, CFG.model_copy(update={"tip_window_m": 0.0}))
    assert local.valid and whole.valid
    out = np.array([0.0, -1.0, 0.0])
    err_local = _angle_deg(local.T_world_tip[:3, 0], out)
    err_whole = _angle_deg(whole.T_world_tip[:3, 0], out)
    assert err_local < 2.0 < err_whole
    # origin: the cable's end moved the plug's length along -y
    plug = CFG.profiles["power"].plug_length_m
    truth = np.array([0.0, -0.54 - plug, 0.30])
    assert np.linalg.norm(local.T_world_tip[:3, 3] - truth) < 0.004


def test_the_measured_plug_tip_sets_the_extension_within_the_tolerance():
    pts = polyline_cloud(_bend(), n=3000, noise_m=0.001)
    p1_y = float(pts[:, 1].min())
    plug = CFG.profiles["power"].plug_length_m
    hinted = fit_cable(pts, CFG, plug_tip_m=np.array([0.0, p1_y - plug - 0.012, 0.30]))
    assert hinted.T_world_tip[1, 3] == pytest.approx(p1_y - plug - 0.012, abs=0.002)
    tol = CFG.plug_length_tolerance_m
    short = fit_cable(pts, CFG, plug_tip_m=np.array([0.0, p1_y - plug + tol + 0.01, 0.30]))
    assert short.T_world_tip[1, 3] == pytest.approx(p1_y - plug + tol, abs=0.002)
    # a measured plug far beyond the cable's end: the curve does not lead to it, refused
    absurd = fit_cable(pts, CFG, plug_tip_m=np.array([0.0, p1_y - 0.5, 0.30]))
    assert not absurd.valid and "no longer fits the plug" in absurd.reason
    off = fit_cable(
        pts,
        CFG.model_copy(update={"use_plug_tip": False}),
        plug_tip_m=np.array([0.0, p1_y - 0.5, 0.30]),
    )
    assert off.T_world_tip[1, 3] == pytest.approx(p1_y - plug, abs=0.002)


def test_a_plug_tip_near_the_tangent_line_is_the_origin_one_far_from_it_is_not():
    """The cable's end leaves along -y at (0, -0.54, 0.30): a measured plug tip 6 mm beside the
    line p1 + L(-y) is taken as it is (a bowed cable's tangent misses the rigid plug's axis);
    one 3 cm beside it is not believed, the origin stays on the line."""
    pts = polyline_cloud(_bend(), n=3000, noise_m=0.001)
    p1_y = float(pts[:, 1].min())
    plug = CFG.profiles["power"].plug_length_m
    near = np.array([0.006, p1_y - plug, 0.30])
    fit = fit_cable(pts, CFG, plug_tip_m=near)
    assert np.linalg.norm(fit.T_world_tip[:3, 3] - near) < 1e-9
    assert CFG.plug_tip_offset_max_m < 0.03
    far = np.array([0.03, p1_y - plug, 0.30])
    fit = fit_cable(pts, CFG, plug_tip_m=far)
    on_line = np.array([0.0, p1_y - plug, 0.30])
    assert np.linalg.norm(fit.T_world_tip[:3, 3] - on_line) < 0.004


def _rotated_about_z(v, deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ v


@pytest.mark.parametrize("tilt_deg", [2.0, 6.0])
def test_the_plug_axis_turns_the_tip_x_by_its_weight_in_their_plane(tilt_deg):
    """x = normalize((1 - w) t + w a): in the plane of t and a, at atan2(w sin θ, 1 - w + w cos θ)
    from the tangent t (θ between them)."""
    pts = polyline_cloud(_bend(), n=3000, noise_m=0.0, seed=0)
    alone = fit_cable(pts, CFG)
    t = alone.T_world_tip[:3, 0]
    a = _rotated_about_z(t, tilt_deg)
    blended = fit_cable(pts, CFG, plug_direction=a)
    x = blended.T_world_tip[:3, 0]
    w, th = CFG.plug_axis_weight, np.radians(_angle_deg(t, a))  # ~tilt_deg: t is not level
    want = np.degrees(np.arctan2(w * np.sin(th), 1 - w + w * np.cos(th)))
    assert abs(_angle_deg(x, t) - want) < 1e-6
    assert abs(_angle_deg(x, t) + _angle_deg(x, a) - np.degrees(th)) < 1e-6  # between them
    assert abs(np.cross(t, a) @ x) < 1e-9  # in their plane
    assert np.allclose(blended.samples_m, alone.samples_m)  # only the tip's x moves


@pytest.mark.parametrize(
    "axis",
    [None, np.array([np.nan, 1.0, 0.0]), np.zeros(3), "far"],
)
def test_no_far_or_bad_plug_axis_leaves_the_tangent(axis):
    pts = polyline_cloud(_bend(), n=3000, noise_m=0.0, seed=0)
    alone = fit_cable(pts, CFG)
    t = alone.T_world_tip[:3, 0]
    if isinstance(axis, str):
        axis = _rotated_about_z(t, CFG.plug_axis_max_deg + 5.0)
    fit = fit_cable(pts, CFG, plug_direction=axis)
    assert fit.valid and np.allclose(fit.T_world_tip, alone.T_world_tip)
