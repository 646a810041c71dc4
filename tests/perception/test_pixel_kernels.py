"""The one-pass box kernel against the OpenCV sequence it replaces (range test, masked
erosion for the depth-edge cut, 8-connected labelling), on random boxes with NaN holes and
depth steps."""

import cv2
import numpy as np

from service.perception.pixel_kernels import cable_pieces, corridor_pixels


def _uv(dark):
    nz = cv2.findNonZero(dark)
    return np.zeros((0, 2), np.int32) if nz is None else nz.reshape(-1, 2)


def _opencv(dark, z, lo, hi, jump):
    ranged = cv2.inRange(z, lo, hi)
    cut = cv2.bitwise_and(dark, ranged)
    zz = np.full(z.shape, np.inf, np.float32)
    cv2.copyTo(z, cut, zz)
    step = cv2.erode(zz, np.ones((3, 3), np.uint8))
    behind = cv2.bitwise_and(cv2.compare(cv2.subtract(zz, step), jump, cv2.CMP_GT), cut)
    cut = cv2.subtract(cut, behind)
    link = cv2.bitwise_or(cv2.subtract(dark, ranged), cut)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(link, connectivity=8)
    return cut, n, labels, stats


def test_cable_pieces_matches_the_opencv_rule():
    rng = np.random.default_rng(3)
    for trial in range(20):
        h, w = rng.integers(5, 60, 2)
        dark = np.where(rng.random((h, w)) < 0.45, 255, 0).astype(np.uint8)
        z = rng.choice([0.5, 0.52, 0.6, 1.0, 2.5, 0.05], size=(h, w)).astype(np.float32)
        z[rng.random((h, w)) < 0.1] = np.nan
        view = np.zeros((h, w + 3), np.float32)
        view[:, 1 : w + 1] = z  # a strided view, as the box of the frame's depth is
        labels = np.full((h, w), -7, np.int32)
        uu, vv, stats = cable_pieces(_uv(dark), view[:, 1 : w + 1], 0.1, 2.0, 0.015, labels)
        cut, n, ref_labels, ref_stats = _opencv(dark, z, 0.1, 2.0, 0.015)
        ref_v, ref_u = np.nonzero(cut)
        assert np.array_equal(uu, ref_u) and np.array_equal(vv, ref_v), trial
        assert len(stats) == n, trial
        # the same partition: each of our pieces is exactly one of OpenCV's, with its stats
        assert np.array_equal(labels == 0, ref_labels == 0)
        for k in range(1, n):
            (idx,) = np.nonzero(labels.ravel() == k)
            other = np.unique(ref_labels.ravel()[idx])
            assert len(other) == 1 and (ref_labels == other[0]).sum() == len(idx)
            assert np.array_equal(stats[k], ref_stats[other[0]])


def test_cable_pieces_empty_and_all_dark():
    z = np.full((4, 5), 0.5, np.float32)
    labels = np.zeros((4, 5), np.int32)
    uu, vv, stats = cable_pieces(_uv(np.zeros((4, 5), np.uint8)), z, 0.1, 2.0, 0.015, labels)
    assert len(uu) == 0 and len(stats) == 1 and not labels.any()
    uu, vv, stats = cable_pieces(_uv(np.full((4, 5), 255, np.uint8)), z, 0.1, 2.0, 0.015, labels)
    assert len(uu) == 20 and len(stats) == 2 and stats[1].tolist() == [0, 0, 5, 4, 20]


def _corridor_truth(chan, seg, r, level, dark, cells, sy, sx, v0, u0):
    """Brute force: every pixel's distance to every segment, the level, the grown cells."""
    h, w = chan.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    inside = np.zeros((h, w), bool)
    for ua, va, ub, vb in seg:
        d = np.array([ub - ua, vb - va])
        ll = d @ d
        t = np.clip(((u - ua) * d[0] + (v - va) * d[1]) / ll, 0, 1) if ll > 0 else 0.0
        inside |= (u - ua - t * d[0]) ** 2 + (v - va - t * d[1]) ** 2 <= r * r
    side = chan <= level if dark else chan >= level
    if cells.size:
        grown = cv2.dilate(cells, np.ones((3, 3), np.uint8))
        a = ((v0 + v) * sy).astype(int)
        b = ((u0 + u) * sx).astype(int)
        side &= grown[a, b] > 0
    return np.where(inside & side, 255, 0).astype(np.uint8)


def test_corridor_pixels_matches_brute_force():
    rng = np.random.default_rng(5)
    for trial in range(15):
        h, w = rng.integers(20, 70, 2)
        color = rng.integers(0, 256, (h + 4, w + 6, 3)).astype(np.uint8)
        v0, u0 = 4, 6  # the box's origin in the image; chan is a strided view
        chan = color[4:, 6:, trial % 3]
        seg = np.concatenate([rng.uniform(-5, w + 5, (6, 1)), rng.uniform(-5, h + 5, (6, 1))], 1)
        seg = np.hstack([seg[:-1], seg[1:]])
        seg[0, 2:] = seg[0, :2]  # a segment of length 0: a disc
        r = float(rng.uniform(1.0, 9.0))
        cells = (rng.random(((h + 4) // 2 + 1, (w + 6) // 2 + 1)) < 0.2).astype(np.uint8)
        if trial % 4 == 0:
            cells = np.zeros((0, 0), np.uint8)
        dark = bool(trial % 2)
        out = np.full((h, w), 7, np.uint8)
        corridor_pixels(chan, seg, r, 127.5, dark, cells, 0.5, 0.5, v0, u0, out)
        ref = _corridor_truth(chan, seg, r, 127.5, dark, cells, 0.5, 0.5, v0, u0)
        assert np.array_equal(out, ref), trial


def test_path_segments_every_step_and_the_last():
    """A path of 7 points by 3: vertices 0, 3, 6; by 4: 0, 4, 6; a path of one point: a disc;
    shifted by the box's origin and rounded."""
    from service.perception.pixel_kernels import path_segments

    uv = np.column_stack([np.arange(7.0) + 10.2, np.full(7, 5.6)])
    uv = np.vstack([uv, [[30.0, 40.0]]])
    breaks = np.array([0, 7, 8], np.int64)
    seg = path_segments(uv, breaks, 3, 10.0, 5.0)
    assert seg.tolist() == [[0, 1, 3, 1], [3, 1, 6, 1], [20, 35, 20, 35]]
    seg = path_segments(uv, breaks, 4, 10.0, 5.0)
    assert seg.tolist() == [[0, 1, 4, 1], [4, 1, 6, 1], [20, 35, 20, 35]]


def test_depth_at_pixels_is_numpys_gather_on_a_strided_box():
    from service.perception.pixel_kernels import depth_at_pixels

    rng = np.random.default_rng(6)
    z = rng.uniform(0.2, 2.0, (40, 50)).astype(np.float32)
    box = z[5:30, 7:44]  # a view with the frame's row stride, as the cable stage passes it
    uu = rng.integers(0, box.shape[1], 300).astype(np.int32)
    vv = rng.integers(0, box.shape[0], 300).astype(np.int32)
    got = depth_at_pixels(box, uu, vv)
    assert got.dtype == np.float64
    assert np.array_equal(got, box[vv, uu].astype(np.float64))
