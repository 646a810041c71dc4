"""Depth as the sensor's integer units: exact both ways, refused whenever it would not be."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from schemas.base import Header
from schemas.depth_units import depth_to_units, units_to_depth
from schemas.messages import CameraFrame, CameraIntrinsics

SCALES_M = (0.001, 0.0001, 0.00025, 1e-5, 0.01)  # RealSense D4xx, D405, L515-like, extremes


@pytest.mark.parametrize("unit_m", SCALES_M)
def test_counts_to_metres_and_back_is_exact_for_every_count(unit_m: float) -> None:
    counts = np.arange(65536, dtype=np.uint16)
    depth = units_to_depth(counts, unit_m)
    # the metres are float32 of the exact product, computed here independently (float64 numpy)
    assert np.array_equal(depth, (counts.astype(np.float64) * unit_m).astype(np.float32))
    back = depth_to_units(depth, unit_m)
    assert back is not None and back.dtype == np.uint16 and np.array_equal(back, counts)


def test_a_depth_that_is_not_whole_units_travels_as_float() -> None:
    depth = units_to_depth(np.arange(12, dtype=np.uint16).reshape(3, 4), 0.001)
    for bad in (np.nan, 0.0015, -0.001, 65.536, np.inf):
        d = depth.copy()
        d[2, 3] = bad
        assert depth_to_units(d, 0.001) is None, bad
    assert depth_to_units(depth.astype(np.float64), 0.001) is None  # not float32
    assert depth_to_units(depth, 0.0) is None
    assert depth_to_units(depth, 0.0005) is not None  # 1 mm is whole 0.5 mm units too
    assert depth_to_units(depth, 0.002) is None


def frame(**depth) -> CameraFrame:
    k = CameraIntrinsics(width=4, height=3, fx=5.0, fy=5.0, cx=2.0, cy=1.5)
    return CameraFrame(
        header=Header(stamp_ns=1),
        camera="wrist",
        intrinsics=k,
        T_world_camera=np.eye(4),
        color=np.zeros((3, 4, 3), np.uint8),
        **depth,
    )


def test_a_frame_carries_exactly_one_depth_of_its_size() -> None:
    units = np.full((3, 4), 700, np.uint16)
    f = frame(depth_units=units, depth_unit_m=0.001)
    assert np.array_equal(f.depth_metres(), np.full((3, 4), np.float32(0.7)))
    m = np.zeros((3, 4), np.float32)
    assert frame(depth_m=m).depth_metres() is m
    for bad, why in (
        ({}, "exactly one"),
        ({"depth_m": m, "depth_units": units, "depth_unit_m": 0.001}, "exactly one"),
        ({"depth_units": units}, "depth_unit_m > 0"),
        ({"depth_units": units[:2], "depth_unit_m": 0.001}, "intrinsics"),
        ({"depth_units": units.astype(np.int32), "depth_unit_m": 0.001}, "uint16"),
    ):
        with pytest.raises(ValidationError, match=why):
            frame(**bad)
