"""The still capsules' background: frames drawn over it equal frames rendered from scratch
(depth and labels exactly; colour exactly in the clean scene, up to overlapping anti-aliased
silhouettes in a dressed one), and a capsule that moves again is redrawn."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from sim.camera import NO_NOISE, head_camera, wrist_camera
from sim.render import Renderer
from sim.render_example import example_scene


def _frames(dressed: bool):
    """Cable swaying with the arm still, then the arm moved (its last links and fingers)."""
    scenes = [example_scene(sway_m=0.02 * i, dressed=dressed) for i in range(4)]
    moved = scenes[-1]
    shift = np.zeros_like(moved.capsules_p0)
    shift[-5:] = [0.03, 0.0, 0.02]
    arm_moved = replace(moved, capsules_p0=moved.capsules_p0 + shift,
                        capsules_p1=moved.capsules_p1 + shift)  # fmt: skip
    return scenes + [arm_moved] * 3


def _fresh(scene, camera):
    return Renderer().render(scene, camera, labels=True)


def test_clean_frames_over_the_still_background_equal_fresh_renders():
    renderer = Renderer()
    for camera in (wrist_camera(noise=NO_NOISE), head_camera(noise=NO_NOISE)):
        for scene in _frames(dressed=False):
            got = renderer.render(scene, camera, labels=True)
            for a, b in zip(got, _fresh(scene, camera), strict=True):
                np.testing.assert_array_equal(a, b)
    assert renderer.still_builds >= 2  # the background was used (and rebuilt after the move)


def test_dressed_frames_over_the_still_background_match_fresh_renders():
    renderer = Renderer()
    camera = wrist_camera(noise=NO_NOISE)
    for scene in _frames(dressed=True):
        color, depth, label = renderer.render(scene, camera, labels=True)
        f_color, f_depth, f_label = _fresh(scene, camera)
        np.testing.assert_array_equal(depth, f_depth)
        np.testing.assert_array_equal(label, f_label)
        differ = np.any(color != f_color, axis=-1)
        assert differ.sum() <= 0.002 * differ.size  # only where silhouettes overlap
    assert renderer.still_builds >= 2
