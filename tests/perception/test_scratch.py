"""Scratch buffers: per thread, reused, contiguous, written in place by OpenCV, and nothing the
cable stage returns aliases them."""

from __future__ import annotations

import threading

import cv2
import numpy as np
from synthetic_scenes import wrist_frame

from service.perception.cable_cloud import extract_cable_cloud
from service.perception.config import CableConfig, DetectorConfig
from service.perception.detectors import ClassicalCableDetector
from service.perception.scratch import scratch


def test_same_name_same_memory_and_contiguous_aligned():
    a = scratch("t_a", (7, 13), np.float32)
    b = scratch("t_a", (5, 11), np.float32)  # smaller: the same buffer
    assert a.flags.c_contiguous and b.flags.c_contiguous
    assert a.shape == (7, 13) and b.shape == (5, 11) and b.dtype == np.float32
    assert np.shares_memory(a, b)
    assert a.ctypes.data % 64 == 0
    assert not np.shares_memory(a, scratch("t_b", (7, 13), np.float32))


def test_grows_when_asked_for_more():
    scratch("t_grow", (2, 2), np.uint8)
    big = scratch("t_grow", (300, 400), np.int32)
    big[:] = 7  # the whole view is writable memory of its own
    assert big.shape == (300, 400) and int(big.sum()) == 7 * 300 * 400


def test_threads_get_their_own_buffers():
    mine = scratch("t_thread", (4, 4), np.uint8)
    theirs = []
    t = threading.Thread(target=lambda: theirs.append(scratch("t_thread", (4, 4), np.uint8)))
    t.start()
    t.join()
    assert not np.shares_memory(mine, theirs[0])


def test_opencv_writes_into_the_given_scratch_array():
    img = np.zeros((20, 30), np.uint8)
    img[5:9, 4:20] = 255
    dst = scratch("t_dt", img.shape, np.float32)
    out = cv2.distanceTransform(img, cv2.DIST_L2, 3, dst=dst)
    assert out is dst or np.shares_memory(out, dst)
    assert dst[7, 10] > 0 and dst[0, 0] == 0


def test_a_returned_cloud_survives_the_next_frame():
    """The second frame reuses every scratch buffer; the first frame's results must not move."""
    cfg, det = CableConfig(), ClassicalCableDetector(DetectorConfig())
    frame_a, _ = wrist_frame(depth_sigma_m=0.001, seed=1)
    frame_b, _ = wrist_frame(depth_sigma_m=0.003, seed=5)
    first = extract_cable_cloud(frame_a, det, cfg)
    assert first.found, first.reason
    kept = (first.points_m.copy(), first.center_m.copy(), first.plug)
    kept_tip = None if first.plug is None else first.plug.tip_m.copy()
    extract_cable_cloud(frame_b, det, cfg)
    np.testing.assert_array_equal(first.points_m, kept[0])
    np.testing.assert_array_equal(first.center_m, kept[1])
    if kept_tip is not None:
        np.testing.assert_array_equal(first.plug.tip_m, kept_tip)
