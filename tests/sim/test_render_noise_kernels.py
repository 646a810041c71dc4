"""The fused noise kernels against independent implementations (OpenCV's morphology)."""

from __future__ import annotations

import cv2
import numpy as np

from sim.render_noise_kernels import far_side, near_far


def test_near_far_are_the_3x3_minimum_and_maximum_with_the_border_replicated():
    z = np.random.default_rng(3).uniform(0.0, 2.0, (37, 53)).astype(np.float32)
    z[5:9, 10:30] = 0.0  # holes (no return) are ordinary values here
    near, far = np.empty_like(z), np.empty_like(z)
    near_far(z, near, far)
    square = np.ones((3, 3), np.uint8)
    np.testing.assert_array_equal(near, cv2.erode(z, square, borderType=cv2.BORDER_REPLICATE))
    np.testing.assert_array_equal(far, cv2.dilate(z, square, borderType=cv2.BORDER_REPLICATE))


def test_far_side_is_the_cross_erosion_test_of_opencv():
    rng = np.random.default_rng(4)
    z = rng.uniform(0.4, 1.2, (41, 59)).astype(np.float32)
    z[3:12, 20:33] = 0.0  # no return: its neighbours are deeper than it
    z[:, 45:] += np.float32(0.3)  # a step edge
    z[0, :] = z[-1, :] = np.float32(0.8)  # the border rows and columns are replicated
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    for jump in (0.02, 0.1, 0.3):
        nearest = cv2.erode(z, cross, borderType=cv2.BORDER_REPLICATE)
        expected = cv2.compare(cv2.subtract(z, nearest), jump, cv2.CMP_GT)
        edge = np.empty(z.shape, np.uint8)
        far_side(z, jump, edge)
        assert 0 < np.count_nonzero(expected) < z.size
        np.testing.assert_array_equal(edge, expected)
