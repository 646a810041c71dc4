"""The dressed (cluttered) renderer against analytic truth: a thin cable's edge coverage adds up
to its projected width, its depth is exact where it is hit, boxes and the second cable are where
their geometry says, lamp shading varies across a cable and highlights lift the plug, and the
task's capsules keep their indices as labels. Small images (160x120) where the geometry allows.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from drivers.protocol import Intrinsics
from sim.camera import NO_NOISE, look_at, wrist_camera
from sim.render import (
    LABEL_CLUTTER_CABLE,
    LABEL_FURNITURE,
    LABEL_WALL,
    Renderer,
    SceneGeometry,
)
from sim.render_dressing import BoxGeometry, Dressing

WALL_Y = -0.60
WALL_RGB = (200, 200, 200)


def flat_room(**kw) -> Dressing:
    """Uniform light everywhere (ambient 1): colours are the albedos, no tone, no grain."""
    args = dict(ambient=1.0, grain=0.0, wall_color=WALL_RGB, cable_gloss=0.0)
    args.update(kw)
    return Dressing(**args)


def camera(width=160, height=120, f=150.0, eye=(0.0, 0.4, 0.3), target=(0.0, WALL_Y, 0.3)):
    cam = wrist_camera(T_world_camera=look_at(eye, target), noise=NO_NOISE)
    k = Intrinsics(width=width, height=height, fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2)
    return replace(cam, intrinsics=k)


def scene(dressing, capsules=(), color=(20, 20, 20), gloss=0.0) -> SceneGeometry:
    caps = list(capsules)
    return SceneGeometry(
        wall_y=WALL_Y,
        sockets=[],
        capsules_p0=np.array([c[0] for c in caps]).reshape(-1, 3),
        capsules_p1=np.array([c[1] for c in caps]).reshape(-1, 3),
        capsules_radius_m=np.array([c[2] for c in caps], dtype=float),
        capsules_color=np.array([color] * len(caps), dtype=np.uint8).reshape(-1, 3),
        capsules_gloss=np.full(len(caps), gloss),
        dressing=dressing,
    )


@pytest.mark.parametrize("radius_px", [0.3, 0.8, 2.5])
def test_edge_coverage_adds_up_to_the_projected_width(radius_px):
    """A vertical cable parallel to the image plane at depth z covers 2 r f / z pixels of each
    row: the darkening summed across a row, divided by the contrast, is that width."""
    cam = camera()
    z = 0.5  # the cable 0.5 m in front of the camera, the wall 1.0 m
    r = radius_px * z / cam.intrinsics.fx
    x0 = 0.0123  # off the pixel grid
    cable = ((x0, 0.4 - z, 0.1), (x0, 0.4 - z, 0.5), r)
    color, depth, label = Renderer().render(scene(flat_room(), [cable]), cam, labels=True)
    rows = color[40:80, :, 0].astype(float)
    covered = ((WALL_RGB[0] - rows) / (WALL_RGB[0] - 20)).sum(axis=1)
    np.testing.assert_allclose(covered, 2 * r * cam.intrinsics.fx / z, rtol=0.04, atol=0.02)
    # hits carry the exact depth: the ray (xn t, t) in the camera's x-z plane meets the circle
    # of radius r about (xc, z) (camera x is world -x here)
    k = cam.intrinsics
    for u in np.flatnonzero(label[60] == 0):
        xn, xc = (u - k.cx) / k.fx, -x0
        a, b, c = xn * xn + 1, -2 * (xn * xc + z), xc * xc + z * z - r * r
        t = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
        assert depth[60, u] == pytest.approx(t, abs=1e-5)
    assert (label[60] == 0).sum() <= 2 * radius_px + 2


def test_boxes_and_the_second_cable_are_where_their_geometry_is():
    cam = camera(eye=(0.0, 0.4, 0.3))
    box = BoxGeometry([-0.3, WALL_Y, 0.2], [-0.1, WALL_Y + 0.2, 0.4], (30, 30, 30), LABEL_FURNITURE)
    wire = np.array([[0.1, WALL_Y + 0.01, 0.1], [0.1, WALL_Y + 0.01, 0.5]])
    dr = flat_room(boxes=(box,), cable_p0=wire[:1], cable_p1=wire[1:], cable_radius_m=0.004)
    color, depth, label = Renderer().render(scene(dr), cam, labels=True)
    u, z = cam.project(np.array([[-0.2, WALL_Y + 0.2, 0.3], [0.1, WALL_Y + 0.01, 0.3]]))
    (ub, vb), (uc, vc) = np.rint(u).astype(int)
    assert label[vb, ub] == LABEL_FURNITURE
    assert depth[vb, ub] == pytest.approx(z[0], abs=1e-4)  # the box's front face
    assert tuple(color[vb, ub]) == (30, 30, 30)
    assert (label[vc, uc - 1 : uc + 2] == LABEL_CLUTTER_CABLE).any()
    assert label[vc, uc + 8] == LABEL_WALL


def test_lamp_shading_varies_across_the_cable_and_gloss_lifts_a_highlight():
    cam = camera(width=320, height=240, f=300.0)
    cable = ((0.0, 0.0, 0.1), (0.0, 0.0, 0.5), 0.01)
    lit = dict(ambient=0.3, light_m=(0.5, 0.4, 1.0))
    matte = Renderer().render(scene(flat_room(**lit), [cable], color=(60, 60, 60)), cam, True)
    shiny = Renderer().render(
        scene(flat_room(**lit), [cable], color=(60, 60, 60), gloss=1.0), cam, True
    )
    on = cv2.erode((matte[2] == 0).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0  # inside
    gray = matte[0][..., 0][on].astype(float)
    assert gray.max() - gray.min() > 15  # soft shading, not one flat colour
    assert shiny[0][..., 0][on].max() > gray.max() + 40  # a specular highlight


def test_clean_scene_is_unchanged_by_the_dressing_machinery():
    """A scene without dressing renders as before: flat colours, no edge blending."""
    cam = camera()
    s = SceneGeometry(
        wall_y=WALL_Y,
        sockets=[],
        capsules_p0=np.array([[0.0123, -0.1, 0.1]]),
        capsules_p1=np.array([[0.0123, -0.1, 0.5]]),
        capsules_radius_m=np.array([0.002]),
        capsules_color=np.array([[20, 20, 20]], dtype=np.uint8),
    )
    color, _, label = Renderer().render(s, cam, labels=True)
    values = set(np.unique(color[60, :, 0]).tolist())
    wall = set(np.unique(color[60][label[60] == LABEL_WALL][:, 0]).tolist())
    assert values - wall <= set(np.unique(color[60][label[60] == 0][:, 0]).tolist())
