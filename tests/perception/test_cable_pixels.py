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
