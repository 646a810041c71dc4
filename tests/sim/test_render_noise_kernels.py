"""The fused noise kernels against independent implementations (OpenCV's morphology)."""

from __future__ import annotations

import cv2
import numpy as np

from sim.render_noise_kernels import near_far


def test_near_far_are_the_3x3_minimum_and_maximum_with_the_border_replicated():
    z = np.random.default_rng(3).uniform(0.0, 2.0, (37, 53)).astype(np.float32)
    z[5:9, 10:30] = 0.0  # holes (no return) are ordinary values here
    near, far = np.empty_like(z), np.empty_like(z)
    near_far(z, near, far)
    square = np.ones((3, 3), np.uint8)
    np.testing.assert_array_equal(near, cv2.erode(z, square, borderType=cv2.BORDER_REPLICATE))
    np.testing.assert_array_equal(far, cv2.dilate(z, square, borderType=cv2.BORDER_REPLICATE))
