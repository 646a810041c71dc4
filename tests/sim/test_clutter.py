"""Cluttered scenes: distractors in every scene and in both cameras' views, labelled apart from
the task; the task's geometry the clean scene's, nothing hiding the sockets or the cable and
nothing within the keep-out of the cable; the same seed the same room.

Images are rendered at a quarter of the cameras' resolution (the geometry does not change).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from drivers.protocol import Intrinsics
from sim.clutter import KEEP_OUT_M
from sim.config import SimConfig
from sim.render import (
    DISTRACTOR_LABELS,
    LABEL_CLUTTER_CABLE,
    LABEL_FURNITURE,
    LABEL_HOLE,
    LABEL_SOCKET_FACE,
    render_with_labels,
)
from sim.scenario import Scenario, make_world

SEEDS = range(4)


def small(camera, factor: int = 4):
    k = camera.intrinsics
    return replace(
        camera,
        intrinsics=Intrinsics(
            width=k.width // factor,
            height=k.height // factor,
            fx=k.fx / factor,
            fy=k.fy / factor,
            cx=(k.cx + 0.5) / factor - 0.5,
            cy=(k.cy + 0.5) / factor - 0.5,
        ),
    )


def worlds(seed: int):
    out = {}
    for kind in ("clean", "cluttered"):
        sc = Scenario.from_seed(seed, "power", "random", SimConfig(scene=kind))
        out[kind] = (sc, make_world(sc))
    return out


@pytest.fixture(scope="module", params=SEEDS)
def pair(request):
    return request.param, worlds(request.param)


def test_task_geometry_is_the_clean_scenes(pair):
    _, w = pair
    (sc0, w0), (sc1, w1) = w["clean"], w["cluttered"]
    assert np.array_equal(sc0.source_m, sc1.source_m)
    assert np.array_equal(sc0.target_m, sc1.target_m)
    assert np.array_equal(sc0.anchor_m, sc1.anchor_m)
    np.testing.assert_allclose(w0.rod.positions_m, w1.rod.positions_m, atol=1e-12)
    assert w0.dressing is None and w1.dressing is not None


def test_distractors_in_every_scene_and_both_views(pair):
    _, w = pair
    sc, world = w["cluttered"]
    scene = world.scene_geometry()
    n_cable = len(world.rod.positions_m) - 2
    for cam in (sc.wrist, sc.head):
        _, _, label = render_with_labels(scene, small(cam))
        seen = {int(v) for v in np.unique(label) if v in DISTRACTOR_LABELS}
        assert len(seen) >= 2, (cam.name, seen)
        assert LABEL_FURNITURE in seen or LABEL_CLUTTER_CABLE in seen, (cam.name, seen)
        # distractors are never labelled as the task's capsules
        assert ((label >= 0) & (label < n_cable)).sum() > 0


def test_clutter_hides_neither_sockets_nor_cable(pair):
    _, w = pair
    counts = {}
    for kind, (sc, world) in w.items():
        scene = world.scene_geometry()
        for cam in (sc.wrist, sc.head):
            _, _, label = render_with_labels(scene, small(cam, 2))
            counts[kind, cam.name] = (
                int(((label >= 0) & (label < len(world.rod.positions_m))).sum()),
                int(np.isin(label, [LABEL_SOCKET_FACE, LABEL_HOLE]).sum()),
            )
    for cam in ("wrist", "head"):
        clean_cable, clean_socket = counts["clean", cam]
        cable, socket = counts["cluttered", cam]
        # the antialiased edges may add or take a pixel here and there, never a whole stretch
        assert abs(cable - clean_cable) <= 0.03 * clean_cable, (cam, cable, clean_cable)
        assert socket == clean_socket, cam


def test_boxes_keep_clear_of_the_cable_and_the_sockets(pair):
    _, w = pair
    sc, world = w["cluttered"]
    X = world.rod.positions_m
    for box in world.dressing.boxes:
        gap = np.maximum(np.maximum(box.min_m - X, X - box.max_m), 0.0)
        assert np.linalg.norm(gap, axis=1).min() >= KEEP_OUT_M - 1e-9
        for s in (sc.source_m, sc.target_m):
            assert np.linalg.norm(np.maximum(np.maximum(box.min_m - s, s - box.max_m), 0)) > 0.1
    p = world.dressing.cable_p0
    if len(p):
        d = np.linalg.norm(p[:, None, :] - X[None, :, :], axis=2)
        assert d.min() >= KEEP_OUT_M


def test_same_seed_same_room_other_seed_other_room():
    a = worlds(3)["cluttered"][1].dressing
    b = worlds(3)["cluttered"][1].dressing
    c = worlds(4)["cluttered"][1].dressing
    assert a.key() != b.key()  # distinct objects, equal contents
    assert len(a.boxes) == len(b.boxes)
    for x, y in zip(a.boxes, b.boxes, strict=True):
        assert np.array_equal(x.min_m, y.min_m) and x.color == y.color
    assert a.gains == b.gains and a.wall_color == b.wall_color
    assert a.gains != c.gains


def test_the_second_cable_is_labelled_apart():
    sc, world = worlds(0)["cluttered"]
    dr = world.dressing
    assert len(dr.cable_p0) > 0
    mid = 0.5 * (dr.cable_p0[len(dr.cable_p0) // 2] + dr.cable_p1[len(dr.cable_p0) // 2])
    cam = sc.head
    uv, z = cam.project(mid[None])
    _, depth, label = render_with_labels(world.scene_geometry(), cam)
    u, v = np.rint(uv[0]).astype(int)
    window = label[v - 2 : v + 3, u - 2 : u + 3]
    assert (window == LABEL_CLUTTER_CABLE).any()
