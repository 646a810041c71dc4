"""Cell coordinates shared by the rasterising stages, against direct integer binning."""

import numpy as np

from service.modeling.cells import Cells, integer_ratio


def test_cells_and_coarser_cells_are_the_direct_floors():
    rng = np.random.default_rng(0)
    xyz = rng.uniform([-0.2, -0.6, 0.0], [0.3, -0.1, 0.4], (2000, 3)).T.copy()
    lo, hi = xyz.min(axis=1), xyz.max(axis=1)
    c = Cells.of(xyz, 0.01, lo, hi)
    direct = np.floor((xyz - lo[:, None]) / 0.01).astype(int)
    assert (c.q.astype(int) == direct).all()
    assert c.dims == tuple(int(v) for v in direct.max(axis=1) + 1)
    q2, dims2 = c.coarser(2)
    direct2 = np.floor((xyz - lo[:, None]) / 0.02).astype(int)
    assert (np.abs(q2.astype(int) - direct2) <= 0).mean() > 0.999  # float rounding at edges only
    assert all(d >= m + 1 for d, m in zip(dims2, q2.max(axis=1), strict=True))


def test_integer_ratio():
    assert integer_ratio(0.02, 0.01) == 2
    assert integer_ratio(0.01, 0.01) == 1
    assert integer_ratio(0.015, 0.01) == 0
