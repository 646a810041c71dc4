"""The render kernels against geometry: the capsule boxes against the pinhole projection of the
capsules' surfaces, the dressed cast's row spans against each ray's analytic first hit."""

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


def _first_hit(d, p0, p1, r):
    """The first hit t of each ray t d (rows of ``d``, from the origin) with the capsule p0-p1 of
    radius r, or inf: the smallest positive root among the two end spheres and the lateral
    cylinder where its hit lies between the ends (numpy)."""
    roots = []
    with np.errstate(invalid="ignore"):
        for c in (p0, p1):  # |t d - c|^2 = r^2
            a, b, k = np.sum(d * d, 1), -2 * d @ c, c @ c - r * r
            roots.append((-b - np.sqrt(b * b - 4 * a * k)) / (2 * a))
        length = np.linalg.norm(p1 - p0)
        axis = (p1 - p0) / length
        dp, cp = d - np.outer(d @ axis, axis), -p0 - (-p0 @ axis) * axis  # normal to the axis
        a, b, k = np.sum(dp * dp, 1), 2 * dp @ cp, cp @ cp - r * r
        t = (-b - np.sqrt(b * b - 4 * a * k)) / (2 * a)
        s = (t[:, None] * d - p0) @ axis
        roots.append(np.where((s >= 0) & (s <= length), t, np.nan))
        roots = np.stack(roots)
        return np.min(np.where(roots > 0, roots, np.inf), axis=0)


def test_the_vectorised_span_finds_each_rays_first_hit_and_covers_what_it_hits():
    from sim.render_kernels import span_coverage

    rng = np.random.default_rng(3)
    fx = 600.0
    x = np.linspace(-0.5, 0.5, 201)
    hits = covered = 0
    for _ in range(40):
        p0 = rng.uniform([-0.2, -0.2, 0.4], [0.2, 0.2, 1.2])
        p1 = p0 + rng.uniform(-0.3, 0.3, 3)
        r = rng.uniform(0.003, 0.05)
        y = rng.uniform(-0.3, 0.3)
        length = np.linalg.norm(p1 - p0)
        a, w0 = (p1 - p0) / length, -p0
        t_hit, t_front, alpha = np.empty(x.size), np.empty(x.size), np.empty(x.size)
        span_coverage(
            x, a[0], a[1] * y + a[2], w0[0], w0[1] * y + w0[2], y * y + 1.0, w0 @ a,
            w0 @ w0 - r * r, length, r, 1.0 / fx, t_hit, t_front, alpha,
        )  # fmt: skip
        rays = np.column_stack([x, np.full_like(x, y), np.ones_like(x)])
        truths = _first_hit(rays, p0, p1, r)
        for i, (d, truth) in enumerate(zip(rays, truths, strict=True)):
            if np.isinf(truth):
                assert np.isinf(t_hit[i])
                continue
            hits += 1
            assert abs(t_hit[i] - truth) < 1e-9 * truth
            q = t_hit[i] * d  # on the surface: at distance r from the segment
            s = np.clip((q - p0) @ a, 0.0, length)
            assert abs(np.linalg.norm(q - p0 - s * a) - r) < 1e-9
            assert t_front[i] == t_hit[i]
            # a ray that passes the axis more than half a pixel inside the surface: covered
            half = t_hit[i] * np.linalg.norm(d) * 0.5 / fx
            if _ray_to_segment_m(d, t_hit[i], p0, a, length) < r - half - 1e-4:
                assert alpha[i] == 1.0
                covered += 1
    assert hits > 250 and covered > 250, (hits, covered)


def _ray_to_segment_m(d, t_hit, p0, a, length):
    """The ray's closest approach to the segment, sampled along the ray around its hit (an
    independent estimate, good to ~1e-5 m here)."""
    q = np.linspace(0.5, 1.5, 4001)[:, None] * t_hit * d
    s = np.clip((q - p0) @ a, 0.0, length)
    return float(np.min(np.linalg.norm(q - p0 - s[:, None] * a, axis=1)))
