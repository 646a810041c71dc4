"""Socket pose (paper III-A) against ray-cast synthetic scenes with known truth."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from synthetic_scenes import head_frame

from service.perception.config import SocketConfig
from service.perception.socket_pose import estimate_socket_pose

CFG = SocketConfig()


def angle_deg(a, b) -> float:
    return float(
        np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
    )


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"depth_sigma_m": 0.006, "color_sigma": 3.0, "seed": 1},
        {"yaw_deg": 12.0, "depth_sigma_m": 0.006, "seed": 2},
        {"sockets": ((0.10, 0.30, "empty"), (-0.20, 0.45, "plug")), "seed": 3},
        {"eye": (0.25, 0.30, 0.95), "depth_sigma_m": 0.004, "seed": 4},
    ],
)
def test_pose_matches_truth(kw):
    frame, truth = head_frame(**kw)
    est = estimate_socket_pose(frame, CFG)
    assert est.found, est.reason
    T = est.T_world_socket
    assert np.linalg.norm(T[:3, 3] - truth[0].center_world_m) < 0.005
    assert angle_deg(T[:3, 0], truth[0].normal_world) < 2.0
    assert angle_deg(est.normal, truth[0].normal_world) < 2.0
    # roll rule: y horizontal, z up-ish, right-handed
    assert abs(T[2, 1]) < 1e-9 and T[2, 2] > 0
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    assert np.linalg.det(T[:3, :3]) > 0
    # the projection onto the wall plane lies a face protrusion (10 mm) behind the face centre
    back = (T[:3, 3] - est.position_on_plane_m) @ truth[0].normal_world
    assert 0.004 < back < 0.016
    assert 0 < est.confidence <= 1 and 0 < est.inlier_ratio <= 1


def test_pixel_is_the_projection_of_the_true_centre():
    frame, truth = head_frame()
    est = estimate_socket_pose(frame, CFG)
    T_cw = np.linalg.inv(frame.T_world_camera)
    p = T_cw[:3, :3] @ truth[0].center_world_m + T_cw[:3, 3]
    k = frame.intrinsics
    uv = (k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy)
    assert np.hypot(est.pixel_uv[0] - uv[0], est.pixel_uv[1] - uv[1]) < 0.5


def test_the_seated_plug_is_rejected_and_reported_as_runner_up():
    # the plug's dark round face is a circle too; depth plausibility must reject it
    frame, truth = head_frame(sockets=((0.15, 0.40, "plug"), (-0.15, 0.40, "empty")))
    est = estimate_socket_pose(frame, CFG)
    assert est.found
    assert np.linalg.norm(est.T_world_socket[:3, 3] - truth[0].center_world_m) < 0.005
    assert any("plug" in c.reason for c in est.candidates)


def test_only_a_plugged_socket_is_not_found():
    frame, _ = head_frame(sockets=((0.0, 0.40, "plug"),))
    est = estimate_socket_pose(frame, CFG)
    assert not est.found and "no plausible hole" in est.reason


def test_two_empty_sockets_are_ambiguous():
    frame, _ = head_frame(sockets=((0.15, 0.40, "empty"), (-0.15, 0.40, "empty")))
    est = estimate_socket_pose(frame, CFG)
    assert not est.found and "ambiguous" in est.reason
    assert est.T_world_socket is None


def _replace(frame, **kw):
    return dataclasses.replace(frame, **kw)


def test_bad_inputs_give_reasons():
    frame, _ = head_frame()
    h, w = frame.depth_m.shape
    cases = {
        "black": _replace(frame, color=np.zeros_like(frame.color)),
        "white": _replace(frame, color=np.full_like(frame.color, 255)),
        "depth zero": _replace(frame, depth_m=np.zeros_like(frame.depth_m)),
        "depth nan": _replace(frame, depth_m=np.full_like(frame.depth_m, np.nan)),
        "sizes": _replace(frame, depth_m=frame.depth_m[: h // 2]),
        "empty": _replace(
            frame, color=np.zeros((0, 0, 3), np.uint8), depth_m=np.zeros((0, 0), np.float32)
        ),
        "gray image": _replace(frame, color=frame.color[..., 0]),
        "float color": _replace(frame, color=frame.color.astype(np.float32)),
        "bad pose": _replace(frame, T_world_camera=np.full((4, 4), np.nan)),
    }
    for name, f in cases.items():
        est = estimate_socket_pose(f, CFG)
        assert not est.found, name
        assert est.reason, name
        assert est.T_world_socket is None, name


def test_a_floor_is_not_taken_for_the_wall():
    # camera looking down steeply: the floor (z = 0) fills the lower image; wall plane wins only
    # by the verticality rule, not by size
    frame, truth = head_frame(
        eye=(0.0, 0.3, 1.6), target=(0.0, -0.5, 0.0), floor_z=0.0, sockets=((0.0, 0.35, "empty"),)
    )
    n_floor = np.isfinite(frame.depth_m) & (frame.color[..., 0] == 150)
    assert n_floor.mean() > 0.5  # the floor is the largest plane
    est = estimate_socket_pose(frame, CFG)
    assert est.found, est.reason
    assert abs(est.normal[2]) < 0.03


def test_no_circle_on_a_bare_wall():
    frame, _ = head_frame(sockets=())
    est = estimate_socket_pose(frame, CFG)
    assert not est.found and est.reason


def test_many_dark_dots_are_not_a_socket():
    frame, _ = head_frame(sockets=())
    color = frame.color.copy()
    rng = np.random.default_rng(0)
    for u, v in rng.integers([60, 60], [580, 420], size=(40, 2)):
        cv2.circle(color, (int(u), int(v)), 3, (25, 22, 20), -1)
    est = estimate_socket_pose(_replace(frame, color=color), CFG)
    assert not est.found
    assert "ambiguous" in est.reason
    assert sum(c.score > 0 for c in est.candidates) >= 2


def test_camera_frame_output_without_a_transform():
    frame, truth = head_frame()
    T_wc = frame.T_world_camera
    # no transform: "world" is the camera frame, where "vertical" means nothing: no tilt rule
    cfg = CFG.model_copy(update={"wall_max_tilt_deg": 90.0})
    est = estimate_socket_pose(_replace(frame, T_world_camera=np.eye(4)), cfg)
    p_cam = np.linalg.inv(T_wc) @ np.append(truth[0].center_world_m, 1)
    assert np.linalg.norm(est.T_world_socket[:3, 3] - p_cam[:3]) < 0.005
    assert est.normal[2] < 0  # out of the wall = towards the camera: negative optical z


def test_a_prior_settles_two_empty_sockets_but_never_overrides_a_clear_winner():
    frame, truth = head_frame(sockets=((0.15, 0.40, "empty"), (-0.15, 0.40, "empty")))
    for t in truth:
        est = estimate_socket_pose(frame, CFG, prior_m=t.center_world_m + [0.01, 0.0, -0.01])
        assert est.found, est.reason
        assert np.linalg.norm(est.T_world_socket[:3, 3] - t.center_world_m) < 0.005
    far = estimate_socket_pose(frame, CFG, prior_m=np.array([0.0, -0.59, 0.0]))
    assert not far.found and "ambiguous" in far.reason
    # one empty socket and a plug: the prior next to the plug does not make the plug the target
    frame, truth = head_frame(sockets=((0.15, 0.40, "plug"), (-0.15, 0.40, "empty")))
    est = estimate_socket_pose(frame, CFG, prior_m=np.array([0.15, -0.59, 0.40]))
    assert est.found
    assert np.linalg.norm(est.T_world_socket[:3, 3] - truth[0].center_world_m) < 0.005


def _furnished(frame, keep_px: int):
    """The frame with everything but a square of ``keep_px`` around the image centre hidden
    behind furniture: boxes at 0.6-1.0 m, dark and light, tilted planes (no single plane covers
    30 % of the view any more)."""
    color, depth = frame.color.copy(), frame.depth_m.copy()
    h, w = depth.shape
    rng = np.random.default_rng(7)
    vv, uu = np.mgrid[0:h, 0:w]
    outside = (np.abs(uu - w / 2) > keep_px) | (np.abs(vv - h / 2) > keep_px)
    for i in range(6):  # six slabs of furniture, each a plane at its own depth and slant
        band = outside & (((uu * 6) // w) == i)
        z = 0.6 + 0.07 * i + 0.0008 * (vv - h / 2) * (i % 2) + 0.0006 * (uu - w / 2) * (1 - i % 2)
        depth[band] = z[band] + rng.normal(0, 0.002, band.sum())
        color[band] = (40 + 50 * i) % 230
    return dataclasses.replace(frame, color=color, depth_m=depth)


def test_socket_in_a_furnished_room_is_found_against_its_local_wall():
    frame, truth = head_frame(depth_sigma_m=0.003, seed=5)
    T_cw = np.linalg.inv(frame.T_world_camera)
    p = T_cw[:3, :3] @ truth[0].center_world_m + T_cw[:3, 3]
    k = frame.intrinsics
    u, v = k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy
    keep = int(max(abs(u - k.width / 2), abs(v - k.height / 2))) + 40
    room = _furnished(frame, keep)
    from service.perception.wall_plane import fit_wall_plane

    # the premise: the whole view's RANSAC finds no wall any more
    assert isinstance(fit_wall_plane(room.depth_m, k, room.T_world_camera[:3, :3], CFG), str)
    est = estimate_socket_pose(room, CFG)
    assert est.found, est.reason
    assert np.linalg.norm(est.T_world_socket[:3, 3] - truth[0].center_world_m) < 0.005
    assert angle_deg(est.normal, truth[0].normal_world) < 3.0


def test_furniture_alone_yields_no_socket():
    frame, _ = head_frame(sockets=(), depth_sigma_m=0.003, seed=6)
    room = _furnished(frame, 60)
    assert not estimate_socket_pose(room, CFG).found
