"""The response kernels of skeleton.py against independent references: numpy's histogram,
median, MAD and an exhaustive Otsu search; OpenCV's labelling for the hysteresis mask."""

import cv2
import numpy as np

from service.perception import skeleton as sk


def test_histogram_and_levels_match_numpy():
    rng = np.random.default_rng(1)
    for trial in range(10):
        img = np.clip(rng.gamma(2.0, 8.0 + 4 * trial, (37, 53)), 0, 255).astype(np.uint8)
        hist = sk.histogram(img)
        assert np.array_equal(hist, np.bincount(img.ravel(), minlength=256))
        med, mad, otsu = sk.levels(hist)
        x = np.sort(img.ravel())
        assert med == x[(len(x) - 1) // 2]  # the lower median: the first level reaching half
        dev = np.abs(img.astype(int) - int(med)).ravel()
        assert mad == min(t for t in range(256) if (dev <= t).sum() >= 0.5 * len(x))
        # Otsu: t splits x < t from x >= t, maximising w0 w1 (mu0 - mu1)^2
        best = max(
            range(1, 256),
            key=lambda t: (
                (x < t).mean() * (x >= t).mean() * (x[x < t].mean() - x[x >= t].mean()) ** 2
                if 0 < (x < t).sum() < len(x)
                else -1.0
            ),
        )
        got = int(otsu)
        assert (x < got).sum() == (x < best).sum()  # the same split (empty levels between)


def test_hysteresis_fill_matches_labelling():
    rng = np.random.default_rng(2)
    for trial in range(10):
        resp = cv2.GaussianBlur(rng.integers(0, 255, (60, 80)).astype(np.uint8), (5, 5), 1.5)
        lo, hi, min_area, min_diag = 130.0, 150.0, 6.0, 5.0
        got = sk.hysteresis_fill(resp, lo, hi, min_area, min_diag)
        n, labels, stats, _ = cv2.connectedComponentsWithStats((resp > lo).astype(np.uint8), 8)
        keep = np.zeros(n, bool)
        keep[np.unique(labels[resp >= hi])] = True
        bw, bh = stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]
        keep &= stats[:, cv2.CC_STAT_AREA] >= min_area
        keep &= bw * bw + bh * bh >= min_diag**2
        keep[0] = False
        assert np.array_equal(got, keep[labels].astype(np.uint8)), trial
        assert got.any() or not keep.any()


def test_standoff_diffs_against_a_cable_on_a_wall():
    """A horizontal cable 10 mm in front of a wall 1 m away: each point sees the wall 10 mm
    behind it; a finger 5 cm nearer above it is left out (the wall below speaks); a path of 4
    points is too short; no return on both sides: no figure."""
    from service.perception.skeleton import standoff_diffs

    depth = np.full((60, 200), 1.0, np.float32)
    depth[28:33, :] = 0.99  # the cable, rows 28..32
    uv = np.column_stack([np.arange(10.0, 190.0), np.full(180, 30.0)])
    d = standoff_diffs(uv, np.array([0, 180], np.int64), depth, 6.0, 0.016)
    # longer than 128 points: every 180 // 64 = 2nd point
    assert len(d) == 90 and np.allclose(d, 0.01, atol=1e-6)
    depth[20:26, 50:100] = 0.94  # a finger above part of it
    d = standoff_diffs(uv, np.array([0, 180], np.int64), depth, 6.0, 0.016)
    assert len(d) == 90 and np.allclose(d, 0.01, atol=1e-6)
    assert len(standoff_diffs(uv[:4], np.array([0, 4], np.int64), depth, 6.0, 0.016)) == 0
    depth[:28, :] = np.nan
    depth[33:, :] = np.nan
    assert len(standoff_diffs(uv, np.array([0, 180], np.int64), depth, 6.0, 0.016)) == 0


def test_grid_overlap_counts_points_near_the_prior():
    """Cells of 10 px: a point in the prior's cell or the next counts, two cells away not."""
    from service.perception.skeleton import grid_overlap

    prior = np.array([[55.0, 55.0]])  # cell (5, 5)
    pts = np.array([[55.0, 55.0], [64.0, 46.0], [75.0, 55.0], [-3.0, 500.0]])
    # (5, 5) and (6, 4) are within one cell; (7, 5) is not; the last is clamped to (0, 9)
    assert grid_overlap(pts, prior, 10.0, 10, 10) == 0.5
    assert grid_overlap(pts, np.array([[0.0, 99.0]]), 10.0, 10, 10) == 0.25


def test_channel_level_picks_the_strongest_channel_and_halfway():
    """A dark line of value 40 on a background of 200 in channel 1 (black-hat 160), weaker in
    channel 0 (response 50): channel 1, level (40 + 200) / 2 = 120; a light one: value - resp."""
    from service.perception.skeleton import channel_level

    small = np.full((10, 20, 3), 200, np.uint8)
    small[5, :, 1] = 40
    r0, r1, r2 = (np.zeros((10, 20), np.uint8) for _ in range(3))
    r0[5, :], r1[5, :] = 50, 160
    uv = np.column_stack([np.arange(4.0, 30.0), np.full(26, 10.5)])  # s = 2: cells (5, 2..15)
    ch, level = channel_level(small, r0, r1, r2, uv, 2.0, 0, 0, True)
    assert ch == 1 and level == 120.0
    # the same image's cells from (3, 2) on: the same cells, the same answer
    part = (small[2:, 3:], r0[2:, 3:], r1[2:, 3:], r2[2:, 3:])
    assert channel_level(*part, uv, 2.0, 3, 2, True) == (1, 120.0)
    ch, level = channel_level(small, r0, r1, r2, uv, 2.0, 0, 0, False)
    assert ch == 1 and level == 0.5 * (40 + (40 - 160))


def test_depth_along_share_and_near_quarter():
    """8 points on a row of depths 1..8 m with two holes (0 and NaN): 6 of 8 with a return,
    the nearest-rank quarter of (1, 2, 3, 4, 7, 8) is rank round(1.25) = 1: 2 m; points off
    the image are clamped onto its edge; no return at all: share 0, NaN."""
    from service.perception.skeleton import depth_along

    depth = np.zeros((3, 8), np.float32)
    depth[1] = [1, 2, 3, 4, 0, np.nan, 7, 8]
    uv = np.column_stack([np.arange(8.0), np.full(8, 1.2)])
    assert depth_along(uv, depth, 0.25) == (0.75, 2.0)
    assert depth_along(np.array([[-4.0, 1.0], [20.0, 0.6]]), depth, 0.0) == (1.0, 1.0)
    share, z = depth_along(uv, np.zeros((3, 8), np.float32), 0.25)
    assert share == 0.0 and np.isnan(z)


def test_group_points_gathers_branches_in_order():
    """Two groups: {branch 2, branch 0} and {branch 1}: points in the groups' branch order,
    the 95th percentile of the distances and the median response (at pts - 1) per group."""
    from service.perception.skeleton import group_points

    pts = np.array([[1, 1], [1, 2], [2, 2], [2, 3], [3, 3], [3, 4], [4, 4]], np.int32)
    off = np.array([0, 2, 3, 7])  # branches: points 0-1, 2, 3-6
    order = np.array([2, 0, 1])  # group 0: branches 2 then 0; group 1: branch 1
    starts = np.array([0, 2, 3])
    dist = np.arange(7, dtype=np.float64)
    resp = np.arange(25, dtype=np.uint8).reshape(5, 5)
    idx, goff, p95, med = group_points(pts, off, order, starts, np.array([0, 1]), dist, resp)
    assert idx.tolist() == [3, 4, 5, 6, 0, 1, 2] and goff.tolist() == [0, 6, 7]
    assert p95.tolist() == [6.0, 2.0]  # rank round(0.95 * 5) = 5 of (0, 1, 3, 4, 5, 6)
    r = resp[pts[:, 0] - 1, pts[:, 1] - 1]
    assert med.tolist() == [float(np.sort(r[[3, 4, 5, 6, 0, 1]])[2]), float(r[2])]


def test_edge_share_matches_numpy():
    """The share of points along the image's edge against numpy's comparisons."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        uv = rng.uniform(-2.0, 50.0, (int(rng.integers(1, 60)), 2))
        lo, hi_u, hi_v = rng.uniform(0, 4), rng.uniform(40, 48), rng.uniform(40, 48)
        u, v = uv[:, 0], uv[:, 1]
        want = ((u < lo) | (v < lo) | (u > hi_u) | (v > hi_v)).mean()
        assert sk.edge_share(uv, lo, hi_u, hi_v) == want
    assert sk.edge_share(np.zeros((0, 2)), 1.0, 5.0, 5.0) == 0.0


def test_channel_max_is_numpys_max_over_the_channels():
    rng = np.random.default_rng(8)
    img = rng.integers(0, 256, (23, 31, 3)).astype(np.uint8)
    img[3, 4] = (7, 7, 7)  # ties
    out = np.empty((23, 31), np.uint8)
    sk.channel_max(img, out)
    assert np.array_equal(out, img.max(axis=2))
