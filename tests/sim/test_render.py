"""The renderer against geometry: rendered depth deprojects onto the true surfaces, nearer
surfaces occlude farther ones, holes are recessed, colors separate cable from wall, and every
pixel whose ray passes through a capsule shows it.

Deprojection and ray geometry here are written from the pinhole model and T_world_camera
directly, not through the renderer's helpers.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.camera import NO_NOISE, CameraModel, CameraModelError, head_camera, look_at, wrist_camera
from sim.render import (
    LABEL_FLOOR,
    LABEL_HOLE,
    LABEL_SOCKET_FACE,
    LABEL_WALL,
    Renderer,
    SceneGeometry,
    SceneGeometryError,
    SocketGeometry,
    render,
    render_with_labels,
)
from sim.render_example import SOURCE_SOCKET_M, TARGET_SOCKET_M, WALL_Y, example_scene

MM = 1e-3


def deproject(camera: CameraModel, u, v, depth):
    """World points of pixels (u, v) at depth along the optical axis (pinhole, OpenCV frame)."""
    k = camera.intrinsics
    pc = np.stack([(u - k.cx) * depth / k.fx, (v - k.cy) * depth / k.fy, depth], axis=-1)
    T = camera.T_world_camera
    return pc @ T[:3, :3].T + T[:3, 3]


def project(camera: CameraModel, p):
    """Pixel (u, v) and depth of a world point."""
    T = np.linalg.inv(camera.T_world_camera)
    pc = T[:3, :3] @ p + T[:3, 3]
    k = camera.intrinsics
    return k.fx * pc[0] / pc[2] + k.cx, k.fy * pc[1] / pc[2] + k.cy, pc[2]


def segment_distance(p, a, b):
    """Distance of points p (N, 3) to the segment a-b."""
    ab = b - a
    s = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def scene_with(capsules=(), sockets=None, floor_z=None, color=(20, 20, 20)):
    """A scene of the example's wall and sockets and the given (p0, p1, radius) capsules."""
    caps = list(capsules)
    if sockets is None:
        sockets = [
            SocketGeometry(np.array(SOURCE_SOCKET_M)),
            SocketGeometry(np.array(TARGET_SOCKET_M)),
        ]
    return SceneGeometry(
        wall_y=WALL_Y,
        sockets=sockets,
        capsules_p0=np.array([c[0] for c in caps]).reshape(-1, 3),
        capsules_p1=np.array([c[1] for c in caps]).reshape(-1, 3),
        capsules_radius_m=np.array([c[2] for c in caps], dtype=float),
        capsules_color=np.array([color] * len(caps), dtype=np.uint8).reshape(-1, 3),
        floor_z=floor_z,
    )


@pytest.fixture(params=["wrist", "head"])
def camera(request) -> CameraModel:
    return wrist_camera(noise=NO_NOISE) if request.param == "wrist" else head_camera(noise=NO_NOISE)


def test_shapes_and_types(camera):
    color, depth = render(example_scene(), camera)
    assert color.shape == (480, 640, 3) and color.dtype == np.uint8
    assert depth.shape == (480, 640) and depth.dtype == np.float32


def test_wall_pixels_deproject_onto_the_wall_plane(camera):
    color, depth, label = render_with_labels(scene_with(floor_z=0.0), camera)
    v, u = np.nonzero(label == LABEL_WALL)
    assert v.size > 10_000
    p = deproject(camera, u, v, depth[v, u].astype(float))
    assert np.max(np.abs(p[:, 1] - WALL_Y)) < 1 * MM
    floor_v, floor_u = np.nonzero(label == LABEL_FLOOR)
    if floor_v.size:
        q = deproject(camera, floor_u, floor_v, depth[floor_v, floor_u].astype(float))
        assert np.max(np.abs(q[:, 2])) < 1 * MM and np.all(q[:, 1] > WALL_Y - 1 * MM)


def test_known_wall_point_has_its_depth(camera):
    point = np.array([0.0, WALL_Y, 0.25])  # on the wall, clear of the sockets
    u, v, z = project(camera, point)
    _, depth = render(scene_with(), camera)
    assert depth[int(round(v)), int(round(u))] == pytest.approx(z, abs=0.01)  # within a pixel
    p = deproject(camera, np.rint(u), np.rint(v), float(depth[int(round(v)), int(round(u))]))
    assert abs(p[1] - WALL_Y) < 1 * MM


def test_socket_face_point_deprojects_onto_the_face(camera):
    center = np.array(TARGET_SOCKET_M)
    for offset in ([0.02, 0.0, 0.0], [0.0, 0.0, -0.02], [-0.015, 0.0, 0.015]):
        u, v, _ = project(camera, center + offset)
        u, v = int(round(u)), int(round(v))
        _, depth = render(scene_with(), camera)
        p = deproject(camera, u, v, float(depth[v, u]))
        assert abs(p[1] - center[1]) < 1 * MM
        rho = np.hypot(p[0] - center[0], p[2] - center[2])
        assert 0.008 < rho < 0.035


def test_every_socket_face_pixel_lies_on_the_face_or_the_body(camera):
    s = SocketGeometry(np.array(TARGET_SOCKET_M), protrusion_m=0.02)
    color, depth, label = render_with_labels(scene_with(sockets=[s]), camera)
    v, u = np.nonzero(label == LABEL_SOCKET_FACE)
    assert v.size > 100
    p = deproject(camera, u, v, depth[v, u].astype(float))
    rho = np.hypot(p[:, 0] - s.center_m[0], p[:, 2] - s.center_m[2])
    on_face = (
        (np.abs(p[:, 1] - s.center_m[1]) < MM)
        & (rho > s.hole_radius_m - MM)
        & (rho < s.face_radius_m + MM)
    )
    on_body = (
        (np.abs(rho - s.face_radius_m) < MM)
        & (p[:, 1] > s.center_m[1] - 0.02 - MM)
        & (p[:, 1] < s.center_m[1] + MM)
    )
    assert np.all(on_face | on_body)
    assert color[v, u].mean() > 150  # light


def test_hole_is_dark_and_recessed(camera):
    s = SocketGeometry(np.array(TARGET_SOCKET_M), hole_radius_m=0.01, hole_depth_m=0.03)
    color, depth = render(scene_with(sockets=[s]), camera)
    u, v, z_face = project(camera, s.center_m)
    u, v = int(round(u)), int(round(v))
    assert depth[v, u] == 0 or depth[v, u] > z_face + 2 * MM
    p = deproject(camera, u, v, float(depth[v, u]))
    assert p[1] < s.center_m[1] - 2 * MM  # behind the face
    assert color[v, u].max() < 60


def test_capsule_pixels_lie_on_the_capsule_surface(camera):
    rng = np.random.default_rng(3)
    caps = []
    for _ in range(12):
        a = rng.uniform([-0.25, -0.55, 0.1], [0.25, -0.2, 0.45])
        b = a + rng.normal(size=3) * 0.08
        caps.append((a, b, rng.uniform(0.003, 0.04)))
    _, depth, label = render_with_labels(scene_with(caps), camera)
    seen = 0
    for i, (a, b, r) in enumerate(caps):
        v, u = np.nonzero(label == i)
        seen += v.size
        p = deproject(camera, u, v, depth[v, u].astype(float))
        assert np.max(np.abs(segment_distance(p, a, b) - r), initial=0.0) < 1 * MM
    assert seen > 500


def test_every_ray_through_a_capsule_shows_a_capsule(camera):
    """Completeness: a pixel whose ray passes well inside a capsule that nothing occludes is
    drawn (no culling bug in boxes or spans)."""
    a, b, r = np.array([-0.1, -0.45, 0.2]), np.array([0.15, -0.35, 0.4]), 0.03
    _, depth, label = render_with_labels(scene_with([(a, b, r)]), camera)
    k, T = camera.intrinsics, camera.T_world_camera
    u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
    d = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, float)], -1) @ T[:3, :3].T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    # distance of each pixel's ray (a line) to the axis segment: the squared distance of the
    # segment point a + s (b - a) to the line is convex in s, so clamping its minimiser is exact
    o = T[:3, 3]
    pa = (a - o) - ((a - o) @ d.reshape(-1, 3).T).reshape(u.shape)[..., None] * d
    pab = (b - a) - (d @ (b - a))[..., None] * d
    s = np.clip(-np.sum(pa * pab, -1) / np.sum(pab * pab, -1), 0.0, 1.0)
    dist = np.linalg.norm(pa + s[..., None] * pab, axis=-1)
    inside = dist < r - 2 * MM
    assert inside.sum() > 200
    assert np.all(label[inside] == 0)
    assert np.all(label[dist > r + 2 * MM] != 0)


def test_nearer_capsule_occludes_the_farther(camera):
    o = camera.T_world_camera[:3, 3]
    target = np.array([0.0, -0.45, 0.3])
    ray = (target - o) / np.linalg.norm(target - o)
    side = np.cross(ray, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    near_c, far_c = target - 0.1 * ray, target + 0.05 * ray
    caps = [
        (far_c - 0.05 * side, far_c + 0.05 * side, 0.02),
        (near_c - 0.05 * side, near_c + 0.05 * side, 0.01),
    ]
    _, depth, label = render_with_labels(scene_with(caps), camera)
    u, v, z_near_axis = project(camera, near_c)
    u, v = int(round(u)), int(round(v))
    assert label[v, u] == 1
    p = deproject(camera, u, v, float(depth[v, u]))
    assert abs(segment_distance(p[None], *caps[1][:2])[0] - 0.01) < 1 * MM
    assert np.sum(label == 0) > 0  # the far one shows around the near one


def test_cable_is_dark_and_wall_light(camera):
    color, _, label = render_with_labels(example_scene(), camera)
    cable_px = color[(label >= 0) & (label <= 50)]  # the plug and the cable's segments
    wall_px = color[label == LABEL_WALL]
    assert cable_px.size and wall_px.size
    assert cable_px.max() < 40 and wall_px.min() > 100
    assert np.median(wall_px) - np.median(cable_px) > 120


def test_seated_plug_covers_the_source_hole():
    camera = head_camera(noise=NO_NOISE)
    plug = example_scene()
    scene = scene_with([(plug.capsules_p0[0], plug.capsules_p1[0], plug.capsules_radius_m[0])])
    _, _, label = render_with_labels(scene, camera)
    u, v, _ = project(camera, np.array(SOURCE_SOCKET_M))
    assert label[int(round(v)), int(round(u))] == 0  # the plug, capsule 0
    u, v, _ = project(camera, np.array(TARGET_SOCKET_M))
    assert label[int(round(v)), int(round(u))] == LABEL_HOLE  # the target's hole stays visible


def test_capsule_behind_the_camera_or_around_it_is_safe():
    camera = wrist_camera(noise=NO_NOISE)
    eye = camera.T_world_camera[:3, 3]
    behind = eye - camera.T_world_camera[:3, 2] * 0.3
    caps = [
        (behind, behind + [0.05, 0, 0], 0.02),  # wholly behind
        (eye - [0.2, 0, 0], eye + [0.2, 0, 0], 0.05),
    ]  # the lens inside a capsule
    color, depth = render(scene_with(caps), camera)
    assert np.all(np.isfinite(depth)) and np.all(depth >= 0)


def test_static_layer_is_cached_per_camera_and_scene():
    renderer = Renderer()
    camera = head_camera(noise=NO_NOISE)
    for sway in (0.0, 0.05, 0.1):
        renderer.render(example_scene(sway_m=sway), camera)
    assert renderer.static_builds == 1
    renderer.render(example_scene(floor_z=None), camera)
    moved = head_camera(look_at([0.1, 0.4, 1.0], [0.0, -0.6, 0.38]), noise=NO_NOISE)
    renderer.render(example_scene(), moved)
    assert renderer.static_builds == 3


def test_empty_scene_and_no_capsules():
    camera = head_camera(noise=NO_NOISE)
    _, depth = render(scene_with(sockets=[]), camera)
    assert np.all(depth > 0)  # the head camera sees only wall
    scene = scene_with(sockets=[])
    away = head_camera(look_at([0, 0, 1.0], [0, 2.0, 1.0]), noise=NO_NOISE)  # faces away
    _, depth = render(scene, away)
    assert np.all(depth == 0)


def test_default_cameras_see_their_regions():
    wrist = wrist_camera()
    corners = [[x, y, z] for x in (-0.25, 0.25) for y in (-0.6, -0.2) for z in (0.12, 0.45)]
    for p in corners:
        u, v, z = project(wrist, np.array(p))
        assert 0 <= u < 640 and 0 <= v < 480 and wrist.min_depth_m < z < wrist.max_depth_m, p
    head = head_camera()
    for p in (SOURCE_SOCKET_M, TARGET_SOCKET_M, (-0.25, WALL_Y, 0.3), (0.25, WALL_Y, 0.45)):
        u, v, z = project(head, np.array(p))
        assert 40 <= u < 600 and 40 <= v < 440 and head.min_depth_m < z < head.max_depth_m, p


def test_bad_geometry_is_rejected_with_the_reason():
    with pytest.raises(SceneGeometryError, match="radii"):
        scene_with([(np.zeros(3), np.ones(3), -0.01)])
    with pytest.raises(SceneGeometryError, match="finite"):
        scene_with([(np.full(3, np.nan), np.ones(3), 0.01)])
    with pytest.raises(SceneGeometryError, match="hole_radius_m"):
        SocketGeometry(np.zeros(3), face_radius_m=0.01, hole_radius_m=0.02)
    with pytest.raises(CameraModelError, match="rigid"):
        wrist_camera(T_world_camera=np.diag([2.0, 1.0, 1.0, 1.0]))


def test_capsule_shading_is_lambert_with_a_headlight(camera):
    """color = base * (AMBIENT + (1 - AMBIENT) |n . view|), n from the hit point's geometry."""
    from sim.render_static import AMBIENT

    a, b, r = np.array([-0.15, -0.4, 0.3]), np.array([0.15, -0.45, 0.32]), 0.03
    base = np.array([200.0, 120.0, 60.0])
    scene = scene_with([(a, b, r)], color=tuple(int(c) for c in base))
    color, depth, label = render_with_labels(scene, camera)
    v, u = np.nonzero(label == 0)
    assert v.size > 300
    p = deproject(camera, u, v, depth[v, u].astype(float))
    ab = b - a
    s = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    n = (p - (a + s[:, None] * ab)) / r
    view = p - camera.T_world_camera[:3, 3]
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    shade = AMBIENT + (1 - AMBIENT) * np.abs(np.sum(n * view, axis=1))
    expected = shade[:, None] * base
    assert np.max(np.abs(color[v, u] - expected)) <= 2.0
    assert shade.max() > 0.99 and shade.min() < 0.75  # lit face-on, darker at the silhouette


def test_random_scenes_and_cameras_never_give_invalid_depth():
    """Fuzz (seeded): capsules anywhere, some around or behind the lens, cameras anywhere."""
    rng = np.random.default_rng(11)
    renderer = Renderer()
    for _ in range(6):
        eye = rng.uniform([-1.0, -0.5, 0.0], [1.0, 1.0, 1.5])
        camera = wrist_camera(
            look_at(eye, rng.uniform([-0.3, -0.6, 0.0], [0.3, 0.0, 0.6])), noise=NO_NOISE
        )
        p0 = np.vstack([rng.uniform([-1, -0.6, -0.2], [1, 1, 1.5], size=(30, 3)), eye])
        p1 = p0 + rng.normal(scale=0.3, size=p0.shape)
        caps = [(a, b, r) for a, b, r in zip(p0, p1, rng.uniform(0.002, 0.1, len(p0)), strict=True)]
        color, depth, label = renderer.render(scene_with(caps, floor_z=0.0), camera, labels=True)
        assert np.all(np.isfinite(depth)) and np.all(depth >= 0)
        seen = label >= 0
        v, u = np.nonzero(seen)
        p = deproject(camera, u, v, depth[v, u].astype(float))
        for i in np.unique(label[seen]):
            on = label[v, u] == i
            a, b, r = caps[i]
            assert np.max(np.abs(segment_distance(p[on], a, b) - r)) < 1 * MM


def test_two_cameras_rendered_in_threads_equal_serial_renders():
    import threading

    scene, cams = example_scene(), [wrist_camera(noise=NO_NOISE), head_camera(noise=NO_NOISE)]
    serial = [render(scene, c) for c in cams]
    out: dict[int, tuple] = {}
    threads = [
        threading.Thread(target=lambda i=i: out.__setitem__(i, Renderer().render(scene, cams[i])))
        for i in range(2)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        np.testing.assert_array_equal(out[i][0], serial[i][0])
        np.testing.assert_array_equal(out[i][1], serial[i][1])
