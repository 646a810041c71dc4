"""Cable cloud (paper III-B) against synthetic scenes whose cable geometry is known."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from synthetic_scenes import distance_to_polyline, wrist_frame

from service.perception.cable_cloud import extract_cable_cloud
from service.perception.config import CableConfig, DetectorConfig
from service.perception.detectors import ClassicalCableDetector, Detection

CFG = CableConfig()
DET = ClassicalCableDetector(DetectorConfig())


@pytest.fixture(scope="module")
def scene():
    return wrist_frame(depth_sigma_m=0.001, seed=1)


def test_points_lie_on_the_true_cable(scene):
    frame, truth = scene
    est = extract_cable_cloud(frame, DET, CFG)
    assert est.found, est.reason
    assert est.points_m.dtype == np.float32 and est.points_m.shape[1] == 3
    d = distance_to_polyline(est.points_m.astype(float), truth.centerline_m) - truth.radius_m
    assert np.mean(np.abs(d) < 0.01) >= 0.95
    # coverage: every 2 cm of the cable (behind the plug) has kept points nearby
    cable = truth.centerline_m[40:]  # the plug's 40 centerline samples come first
    near = distance_to_polyline(cable[::10], est.points_m.astype(float))
    assert np.mean(near < 0.01) > 0.9


def test_center_pixel_is_the_middle_of_the_ordered_dark_pixels(scene):
    frame, _ = scene
    est = extract_cable_cloud(frame, DET, CFG)
    u0, v0, u1, v1 = (int(b) for b in est.box_uv)
    rgb = frame.color[v0:v1, u0:u1].astype(float)
    gray = 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]
    z = frame.depth_m[v0:v1, u0:u1]
    ok = (
        (gray <= CFG.dark_max_gray)
        & np.isfinite(z)
        & (z >= CFG.depth_min_m)
        & (z <= CFG.depth_max_m)
    )
    # not deeper than an 8-neighbour by more than the jump (the synthetic cable is one piece)
    zz = np.pad(np.where(ok, z, np.nan), 1, constant_values=np.nan)
    win = np.lib.stride_tricks.sliding_window_view(zz, (3, 3))
    zc = z[..., None, None]
    jump = (zc - np.where(np.isnan(win), zc, win)).max(axis=(-1, -2))
    ok &= ~(jump > CFG.depth_jump_m)
    pixels = sorted((int(v), int(u)) for v, u in zip(*np.nonzero(ok), strict=True))
    v, u = pixels[len(pixels) // 2]  # top to bottom, then left to right: the middle one
    assert est.center_pixel_uv == (u + u0, v + v0)
    assert est.dark_pixel_count == len(pixels)


def test_the_plug_is_found_and_removed(scene):
    frame, truth = scene
    est = extract_cable_cloud(frame, DET, CFG)
    c = truth.centerline_m  # plug tip first, then the plug's axis, then the cable
    tip_true, axis_true = c[0], (c[0] - c[39]) / np.linalg.norm(c[0] - c[39])
    assert est.plug is not None
    ang = np.degrees(np.arccos(np.clip(est.plug.direction @ axis_true, -1, 1)))
    assert ang < 10
    # the tip is measured on the visible surface: within the plug's radius of the true tip
    assert np.linalg.norm(est.plug.tip_m - tip_true) < truth.plug_r_m + 0.005
    assert abs(est.plug.length_m - truth.plug_len_m) < 0.012
    # no kept point is on the plug: projections along its axis stay behind the plug's root
    s = (est.points_m - c[39]) @ axis_true
    assert np.mean(s > 0.01) < 0.01


def test_no_plug_means_nothing_removed():
    frame, _ = wrist_frame(with_plug=False, depth_sigma_m=0.001, seed=2)
    est = extract_cable_cloud(frame, DET, CFG)
    keep_all = extract_cable_cloud(frame, DET, CFG.model_copy(update={"remove_plug": False}))
    assert est.found and est.plug is None
    assert len(est.points_m) == len(keep_all.points_m)


def test_pass_through_box_drops_a_dark_patch_far_from_the_cable(scene):
    frame, truth = scene
    color = frame.color.copy()
    est0 = extract_cable_cloud(frame, DET, CFG)
    u0, v0, u1, v1 = (int(b) for b in est0.box_uv)
    color[v1 - 30 : v1 - 5, u1 - 30 : u1 - 5] = 20  # on the wall, inside the box
    cfg = CFG.model_copy(update={"passthrough_half_m": (0.15, 0.15, 0.15)})
    est = extract_cable_cloud(dataclasses.replace(frame, color=color), DET, cfg)
    assert est.found
    assert np.all(np.abs(est.points_m - est.center_m) <= 0.15 + 1e-6)
    d = distance_to_polyline(est.points_m.astype(float), truth.centerline_m)
    assert d.max() < 0.02


class _Fixed:
    def __init__(self, dets):
        self.dets = dets

    def detect(self, color):
        return list(self.dets)


def test_bad_inputs_give_reasons(scene):
    frame, _ = scene
    h, w = frame.depth_m.shape
    r = dataclasses.replace
    cases = {
        "black": (r(frame, color=np.zeros_like(frame.color)), DET),
        "white": (r(frame, color=np.full_like(frame.color, 255)), DET),
        "depth zero": (r(frame, depth_m=np.zeros_like(frame.depth_m)), DET),
        "depth nan": (r(frame, depth_m=np.full_like(frame.depth_m, np.nan)), DET),
        "sizes": (r(frame, color=frame.color[:, : w // 2]), DET),
        "empty": (
            r(frame, color=np.zeros((0, 0, 3), np.uint8), depth_m=np.zeros((0, 0), np.float32)),
            DET,
        ),
        "no detection": (frame, _Fixed([])),
        "box outside": (frame, _Fixed([Detection((700.0, 500.0, 800.0, 600.0), 0.9)])),
        "box nan": (frame, _Fixed([Detection((np.nan, 0.0, 10.0, 10.0), 0.9)])),
        "box on the wall": (frame, _Fixed([Detection((600.0, 440.0, 640.0, 480.0), 0.9)])),
    }
    for name, (f, det) in cases.items():
        est = extract_cable_cloud(f, det, CFG)
        assert not est.found, name
        assert est.reason, name
        assert est.points_m is None, name


def test_max_points_thins_uniformly(scene):
    frame, _ = scene
    est = extract_cable_cloud(frame, DET, CFG.model_copy(update={"max_points": 500}))
    assert est.found and 250 <= len(est.points_m) <= 500


def test_dark_wall_pixels_touching_the_cable_are_not_cable(scene):
    # a dark stain on the wall right beside the cable: same connected dark region in the image,
    # 0.2 m and more behind the cable in depth
    frame, truth = scene
    color = frame.color.copy()
    dark = (color[..., 0] < 60).astype(np.uint8)
    vs, us = np.nonzero(dark)
    v, u = vs[len(vs) // 3], us[len(vs) // 3]
    ring = cv2.dilate(dark, np.ones((13, 13), np.uint8)).astype(bool) & ~dark.astype(bool)
    window = np.zeros_like(ring)
    window[v - 20 : v + 20, u - 20 : u + 20] = True
    color[ring & window] = 20
    assert (ring & window).sum() > 100
    est = extract_cable_cloud(dataclasses.replace(frame, color=color), DET, CFG)
    assert est.found and est.plug is not None
    d = distance_to_polyline(est.points_m.astype(float), truth.centerline_m)
    assert d.max() < 0.02


def test_axis_points_world_lie_a_radius_beyond_the_surface_on_the_pixels_ray():
    """Projected back, each point lands on its pixel; it is |Z d| + radius from the camera."""
    from drivers.protocol import Intrinsics
    from service.perception.cable_cloud import axis_points_world

    rng = np.random.default_rng(3)
    k = Intrinsics(640, 480, 610.0, 605.0, 318.5, 241.25)
    a, b = rng.normal(size=3), rng.normal(size=3)
    x = a / np.linalg.norm(a)
    y = np.cross(x, b)
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, np.cross(x, y)], axis=1)
    T[:3, 3] = (0.3, -0.2, 1.1)
    u, v = rng.integers(0, 640, 200), rng.integers(0, 480, 200)
    z = rng.uniform(0.2, 2.0, 200)
    p_world, z_axis = axis_points_world(u, v, z, k, T, 0.004)
    p_cam = (p_world.T - T[:3, 3]) @ T[:3, :3]  # world -> camera
    np.testing.assert_allclose(p_cam[:, 2], z_axis, atol=1e-12)
    np.testing.assert_allclose(k.fx * p_cam[:, 0] / p_cam[:, 2] + k.cx, u, atol=1e-9)
    np.testing.assert_allclose(k.fy * p_cam[:, 1] / p_cam[:, 2] + k.cy, v, atol=1e-9)
    surface = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=1)
    np.testing.assert_allclose(
        np.linalg.norm(p_cam, axis=1), np.linalg.norm(surface, axis=1) + 0.004, atol=1e-12
    )
    same, z_same = axis_points_world(u, v, z, k, T, 0.0)
    np.testing.assert_allclose(z_same, z, atol=0)


@pytest.mark.parametrize("seed", range(3))
def test_distance_at_equals_the_whole_masks_transform(seed):
    """The cropped transform at the query pixels against the whole mask's, on random tubes
    (the query pixels in part of the mask: the crop cuts through tubes)."""
    from service.perception.cable_cloud import distance_at

    rng = np.random.default_rng(seed)
    mask = np.zeros((300, 420), np.uint8)
    for _ in range(6):
        (x0, x1), (y0, y1) = rng.integers(0, 420, 2), rng.integers(0, 300, 2)
        cv2.line(mask, (int(x0), int(y0)), (int(x1), int(y1)), 255, int(rng.integers(2, 40)))
    vv, uu = np.nonzero(mask)
    part = np.flatnonzero((uu < 200) & (vv > 100))
    pick = rng.choice(part, min(400, len(part)), replace=False)
    u, v = uu[pick], vv[pick]
    whole = cv2.distanceTransform(mask, cv2.DIST_L2, 3)[v, u]
    np.testing.assert_allclose(distance_at(mask, u, v), whole, rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("seed", range(3))
def test_distance_at_of_the_outline_is_the_closed_whole_masks(seed):
    """With ``outline`` the crop's pinholes are filled as a closing of the whole mask fills
    them (random tubes pierced by random pinholes, some at the crop's rim), and the mask given
    is left as it was."""
    from service.perception.cable_cloud import body_outline, distance_at

    rng = np.random.default_rng(10 + seed)
    mask = np.zeros((300, 420), np.uint8)
    for _ in range(6):
        (x0, x1), (y0, y1) = rng.integers(0, 420, 2), rng.integers(0, 300, 2)
        cv2.line(mask, (int(x0), int(y0)), (int(x1), int(y1)), 255, int(rng.integers(2, 40)))
    mask[rng.integers(0, 300, 3000), rng.integers(0, 420, 3000)] = 0
    before = mask.copy()
    vv, uu = np.nonzero(mask)
    part = np.flatnonzero((uu < 200) & (vv > 100))
    pick = rng.choice(part, min(400, len(part)), replace=False)
    u, v = uu[pick], vv[pick]
    closed = mask.copy()
    body_outline(closed)
    assert (closed != mask).sum() > 100  # the pinholes matter
    whole = cv2.distanceTransform(closed, cv2.DIST_L2, 3)[v, u]
    np.testing.assert_allclose(distance_at(mask, u, v, True), whole, rtol=1e-6, atol=1e-5)
    assert np.array_equal(mask, before)


def test_distance_at_a_blob_wider_than_the_margin_uses_the_whole_mask():
    from service.perception.cable_cloud import CROP_MARGIN_PX, distance_at

    mask = np.zeros((300, 420), np.uint8)
    mask[10:290, 10:410] = 255
    v, u = np.mgrid[145:155, 205:215].reshape(2, -1)  # ~140 px inside: beyond any crop's edge
    whole = cv2.distanceTransform(mask, cv2.DIST_L2, 3)[v, u]
    assert whole.min() > 2 * CROP_MARGIN_PX
    np.testing.assert_allclose(distance_at(mask, u, v), whole, rtol=1e-6)
    np.testing.assert_allclose(distance_at(mask, u, v, True), whole, rtol=1e-6)
