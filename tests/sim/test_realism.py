"""The realism measure on a synthetic frame whose answer is known, on the real wall frames
(skipped without ``../shared/realdata``), and the simulated black cable's grey on a white
wall against the real frames' range."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.config import SimConfig
from sim.realism import frame_stats, real_frames_stats, sim_cable_on_wall, thin_dark_mask
from sim.scenario import Scenario, make_world

REAL = Path("../shared/realdata/artemiy_cables_wall/rgb")
#: The real frames' cable medians, measured with this module (the done-when's range).
REAL_RANGE = (33, 45)


def test_the_mask_takes_a_thin_line_and_leaves_a_dark_blob():
    img = np.full((200, 300, 3), 180, np.uint8)
    img[100:103, 20:280] = 40  # a cable 3 px wide
    img[20:80, 200:280] = 20  # a dark box
    mask = thin_dark_mask(img[..., 0].copy())
    assert mask[100:103, 30:270].all() and not mask[20:80, 200:280].any()
    st = frame_stats(img)
    assert st.cable_median_gray == 40
    dark = 3 * 260 + 60 * 80
    assert st.dark_not_cable_fraction == pytest.approx(60 * 80 / dark, abs=1e-3)


@pytest.mark.skipif(not REAL.is_dir(), reason="../shared/realdata (the real wall frames) absent")
def test_real_frames_cable_grey_and_the_simulated_black_cable_on_a_white_wall():
    real = [st.cable_median_gray for _, st in real_frames_stats(REAL)]
    assert len(real) == 5 and all(30 <= m <= 50 for m in real), real
    sim = []
    for seed in range(4):
        sc = Scenario.from_seed(seed, "power", "random", SimConfig(scene="cluttered"))
        world = make_world(sc)
        n_cable = len(world.rod.positions_m) - 2
        rgb, on_wall = sim_cable_on_wall(world.scene_geometry(), sc.wrist, range(n_cable))
        assert on_wall.sum() > 300
        sim.append(frame_stats(rgb, on_wall).true_cable_median_gray)
    assert REAL_RANGE[0] <= np.median(sim) <= REAL_RANGE[1], sim
    assert all(25 <= m <= 55 for m in sim), sim
