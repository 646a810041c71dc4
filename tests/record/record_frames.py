"""A small camera frame (8 x 6, random colour and depth, seeded by ``i``) for the recording
tests: big enough to carry every field, small enough to put thousands."""

from __future__ import annotations

import numpy as np

from schemas.base import Header
from schemas.messages import CameraFrame, CameraIntrinsics


def small_frame(i: int) -> CameraFrame:
    rng = np.random.default_rng(i)
    return CameraFrame(
        header=Header(stamp_ns=i),
        camera="wrist",
        camera_seq=i,
        intrinsics=CameraIntrinsics(width=8, height=6, fx=5.0, fy=5.0, cx=3.5, cy=2.5),
        T_world_camera=np.eye(4),
        color=rng.integers(0, 256, (6, 8, 3), dtype=np.uint8),
        depth_m=rng.random((6, 8), dtype=np.float32),
    )
