"""The render kernels' capsule boxes against the pinhole projection of the capsules' surfaces."""

from __future__ import annotations

import numpy as np

from sim.camera import NO_NOISE, wrist_camera
from sim.render_kernels import capsule_boxes
from sim.render_rays import CameraRays


def _boxes(rays: CameraRays, p0, p1, r):
    h, w = rays.dd.shape
    return capsule_boxes(
        np.asarray(p0, float), np.asarray(p1, float), np.asarray(r, float), rays.origin_m,
        rays.R, float(rays.fx), float(rays.fy), float(rays.cx), float(rays.cy), h, w,
    )  # fmt: skip


def test_a_box_holds_the_capsule_surface_and_little_more():
    cam = wrist_camera(noise=NO_NOISE)
    rays = CameraRays.of(cam)
    T_cam_world = np.linalg.inv(cam.T_world_camera)
    k = cam.intrinsics
    rng = np.random.default_rng(5)
    ahead = cam.T_world_camera[:3, 3] + 0.7 * cam.T_world_camera[:3, 2]
    p0 = ahead + rng.uniform(-0.15, 0.15, (20, 3))
    p1 = p0 + rng.uniform(-0.1, 0.1, (20, 3))
    r = rng.uniform(0.002, 0.03, 20)
    boxes = _boxes(rays, p0, p1, r)
    for i in range(20):  # points on the capsule's surface: the segment's points plus r in any
        s = rng.uniform(0, 1, (4000, 1))  # direction
        n = rng.normal(size=(4000, 3))
        q = p0[i] + s * (p1[i] - p0[i]) + r[i] * n / np.linalg.norm(n, axis=1, keepdims=True)
        pc = q @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
        u = k.fx * pc[:, 0] / pc[:, 2] + k.cx
        v = k.fy * pc[:, 1] / pc[:, 2] + k.cy
        inside = (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
        v0, v1, u0, u1 = boxes[i]
        assert np.all((u[inside] >= u0) & (u[inside] < u1) & (v[inside] >= v0) & (v[inside] < v1))
        if inside.all():  # conservative by the cube around each end sphere, not by much
            assert u1 - u0 <= u.max() - u.min() + 3 + 2 * 1.8 * k.fx * r[i] / pc[:, 2].min()


def test_a_capsule_around_the_lens_covers_the_image_and_one_behind_it_nothing():
    cam = wrist_camera(noise=NO_NOISE)
    rays = CameraRays.of(cam)
    o, z = cam.T_world_camera[:3, 3], cam.T_world_camera[:3, 2]
    boxes = _boxes(rays, [o - 0.1 * z, o - 0.5 * z], [o + 0.1 * z, o - 0.4 * z], [0.01, 0.01])
    k = cam.intrinsics
    assert boxes[0].tolist() == [0, k.height, 0, k.width]
    assert boxes[1].tolist() == [0, 0, 0, 0]
