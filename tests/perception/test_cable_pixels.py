"""The cable's pixels of a box: dark, with depth, one piece even where the sensor lost returns."""

import numpy as np

from service.perception.cable_pixels import cable_pixels
from service.perception.config import CableConfig

CFG = CableConfig()


def _scene():
    """A 3-pixel-wide dark line on a light wall (depth 1.0 m on the line, 1.3 m behind), whole
    up to column 150 and beyond it with the depth returns lost on 16 columns of each 20: the
    sensor's silhouette dropouts on a thin cable, cutting it into fragments that each hold
    < 10 % of the whole piece's pixels."""
    gray = np.full((60, 300), 200, np.uint8)
    z = np.full((60, 300), 1.3, np.float32)
    gray[29:32, 10:290] = 15
    z[29:32, 10:290] = 1.0
    for c in range(150, 290, 20):
        z[29:32, c : c + 16] = 0.0
    return gray, z


def test_fragments_joined_by_depthless_dark_pixels_stay_cable():
    gray, z = _scene()
    px = cable_pixels(gray, z, CFG)
    valid = (gray <= CFG.dark_max_gray) & (z > 0)
    assert len(px.uu) == int(valid.sum())  # every dark pixel with depth, fragments included
    assert px.uu.max() > 280


def test_a_separate_small_dark_patch_is_still_dropped():
    gray, z = _scene()
    gray[5:8, 150:153] = 15  # 9 pixels, far from the line: not linked, < 10 % of the cable
    z[5:8, 150:153] = 1.0
    px = cable_pixels(gray, z, CFG)
    assert not ((px.vv < 10) & (px.uu >= 150) & (px.uu < 153)).any()


def _hole_beside_the_line(hole_z_m: float):
    """The line of :func:`_scene` and, apart from it, a round dark patch of ~110 pixels (> 10 %
    of the line's 840) on a light socket face 1.2 m away: a hole when its depth is behind the
    face, a dark object in front of it otherwise."""
    gray, z = _scene()
    vv, uu = np.mgrid[0:60, 0:300]
    face = (vv - 13) ** 2 + (uu - 60) ** 2 <= 12**2
    hole = (vv - 13) ** 2 + (uu - 60) ** 2 <= 6**2
    gray[face], z[face] = 230, 1.2
    gray[hole], z[hole] = 10, hole_z_m
    return gray, z, hole


def test_a_dark_hole_seen_behind_its_surroundings_is_not_cable():
    gray, z, hole = _hole_beside_the_line(1.21)  # the bore, 1 cm behind the face
    assert hole.sum() > CFG.min_component_fraction * 840
    px = cable_pixels(gray, z, CFG)
    assert not hole[px.vv, px.uu].any()
    line = (gray <= CFG.dark_max_gray) & (z > 0) & ~hole
    assert len(px.uu) == int(line.sum())  # the whole line stays


def test_a_dark_piece_in_front_of_its_surroundings_stays_cable():
    gray, z, hole = _hole_beside_the_line(1.19)  # 1 cm in front of the face
    px = cable_pixels(gray, z, CFG)
    assert hole[px.vv, px.uu].sum() == hole.sum()


def test_the_recess_test_can_be_turned_off():
    gray, z, hole = _hole_beside_the_line(1.21)
    px = cable_pixels(gray, z, CableConfig(recess_margin_m=None))
    assert hole[px.vv, px.uu].sum() == hole.sum()
