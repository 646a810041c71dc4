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
