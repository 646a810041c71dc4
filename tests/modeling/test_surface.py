"""From the visible surface to the axis: a straight cable seen by a camera, points on the half
of its surface that faces the camera, pixels uniform across its image."""

import numpy as np
import pytest

from service.config import ServiceConfig
from service.modeling.model import fit_cable

CFG = ServiceConfig().modeling
R = CFG.profiles["power"].cable_radius_m
CAMERA = np.array([-0.6, 0.1, 0.8])


def _visible_surface(n=4000, seed=0):
    """Axis: x = 0.02, z = 0.30 along y in [-0.54, -0.20]; the points a far camera at CAMERA
    sees: w uniform in [-r, r] across the image, depth offset sqrt(r² - w²) towards it."""
    rng = np.random.default_rng(seed)
    y = rng.uniform(-0.54, -0.20, n)
    axis = np.stack([np.full(n, 0.02), y, np.full(n, 0.30)], axis=1)
    view = CAMERA - axis
    view[:, 1] = 0.0  # across the cable (its tangent is y)
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    side = np.cross(view, [0.0, 1.0, 0.0])
    w = rng.uniform(-R, R, n)
    pts = axis + w[:, None] * side + np.sqrt(R * R - w * w)[:, None] * view
    return pts.astype(np.float32), axis


def _axis_distance_mm(samples):
    return 1000 * np.hypot(samples[:, 0] - 0.02, samples[:, 2] - 0.30)


def test_without_the_camera_the_samples_lie_towards_it_by_pi_over_4_r():
    pts, _ = _visible_surface()
    fit = fit_cable(pts, CFG, "power")
    assert _axis_distance_mm(fit.samples_m) == pytest.approx(1000 * np.pi / 4 * R, abs=0.3)


def test_with_the_camera_the_samples_and_the_tip_lie_on_the_axis():
    pts, _ = _visible_surface()
    fit = fit_cable(pts, CFG, "power", camera_position_m=CAMERA)
    assert _axis_distance_mm(fit.samples_m).max() < 0.3
    tip = fit.T_world_tip[:3, 3]
    assert np.hypot(tip[0] - 0.02, tip[2] - 0.30) < 0.001  # the surface is 3.1 mm off
    assert fit.T_world_grasp[:3, 3] == pytest.approx(fit.samples_m[fit.grasp_index])
