"""The held stretch: the cloud's points attached to the jaws in space (analytic clouds)."""

from __future__ import annotations

import numpy as np

from service.perception.cable_plug import cable_end, end_key
from service.perception.held_stretch import VOXEL_M, held_stretch, voxel_components

RNG = np.random.default_rng(0)


def _jaws(x_axis=(0.0, -1.0, 0.0), at=(0.0, -0.3, 0.35)) -> np.ndarray:
    """The jaws' pose: x along ``x_axis`` (towards the plug), z down-ish."""
    T = np.eye(4)
    x = np.asarray(x_axis, float) / np.linalg.norm(x_axis)
    y = np.cross([0.0, 0.0, -1.0], x)
    y /= np.linalg.norm(y)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, np.cross(x, y), at
    return T


def _tube(a, b, n=300, r=0.004) -> np.ndarray:
    """(n, 3) points on a tube from a to b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a + np.linspace(0, 1, n)[:, None] * (b - a) + RNG.normal(0, r / 2, (n, 3))


def _held(p: np.ndarray, T: np.ndarray) -> np.ndarray:
    return held_stretch(np.ascontiguousarray(p.T), T)


def test_a_dark_object_behind_the_held_cable_is_not_the_held_stretch():
    T = _jaws()
    cable = _tube(T[:3, 3] + 0.03 * T[:3, 0], T[:3, 3] + 0.26 * T[:3, 0])
    # a cabinet's corner 40 cm behind, next to the cable in a camera's view, at the wall
    box = np.column_stack(
        [RNG.uniform(-0.1, 0.0, 400), RNG.uniform(-0.60, -0.55, 400), RNG.uniform(0.0, 0.1, 400)]
    )
    keep = _held(np.vstack([cable, box]), T)
    assert np.array_equal(keep, np.arange(len(cable)))
    # by world y the cloud's end is among the box's sparse points (none dense: no end at all,
    # the recorded failure); the held stretch's end farthest from the jaws is the cable's
    p = np.vstack([cable, box])
    by_y = cable_end(p)
    assert by_y is None or np.linalg.norm(by_y - cable[-1]) > 0.05
    end = cable_end(p[keep], end_key(p[keep], T[:3, 3]))
    assert np.linalg.norm(end - cable[-1]) < 0.01


def test_the_cable_behind_the_jaws_is_not_the_held_stretch():
    T = _jaws()
    ahead = _tube(T[:3, 3] + 0.02 * T[:3, 0], T[:3, 3] + 0.2 * T[:3, 0])
    behind = _tube(T[:3, 3] - 0.02 * T[:3, 0], T[:3, 3] - 0.3 * T[:3, 0] + [0, 0, -0.2])
    keep = _held(np.vstack([ahead, behind]), T)
    assert set(keep) == set(range(len(ahead)))


def test_a_body_off_the_jaws_axis_is_kept_only_when_attached():
    T = _jaws(x_axis=(1.0, -1.0, 0.0))
    o, x, y = T[:3, 3], T[:3, 0], T[:3, 1]
    near = _tube(o + 0.03 * x, o + 0.06 * x, 100, 0.0)
    end = o + 0.06 * x
    # a stretch bending away sideways from the end of the near one: 8 mm on (attached) or 45 mm
    # on (more than two cubes' diagonal: not), outside the cone of seeds from there
    for gap_m, attached in ((0.8 * VOXEL_M, True), (0.045, False)):
        side = _tube(end + gap_m * y, end + 0.2 * y, 200, 0.0)
        keep = _held(np.vstack([near, side]), T)
        assert set(range(len(near))) <= set(keep)
        assert (len(keep) == len(near) + len(side)) == attached, gap_m
        assert attached or len(keep) == len(near)


def test_without_points_leaving_the_jaws_there_is_no_held_stretch():
    T = _jaws()
    off_axis = _tube(T[:3, 3] + [0.1, -0.05, 0.0], T[:3, 3] + [0.1, -0.25, 0.0])
    assert len(_held(off_axis, T)) == 0
    assert len(held_stretch(np.zeros((3, 0)), T)) == 0


def test_voxel_components_match_a_brute_force_single_linkage_bound():
    p = RNG.uniform(0, 0.1, (3, 300))
    label = voxel_components(p)
    d = np.linalg.norm(p[:, :, None] - p[:, None, :], axis=0)
    # closer than a cube's side: always together; farther than two cubes' diagonal: direct
    # neighbours never (a chain may still join them)
    close = d < VOXEL_M
    assert np.all(label[:, None] == label[None, :], where=close)
