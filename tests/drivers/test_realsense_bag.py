"""RealSenseCamera replaying a ROS 1 ``.bag`` (the RealSense Viewer's format), pyrealsense2 2.59.

The fixture tests/drivers/data/synthetic_106x60.bag was recorded by pyrealsense2 2.54's own
recorder from the software device (tests/drivers/make_rs_bag.py says how to regenerate it); the
truth here is what that script fed the recorder, ``make_rs_bag.synthetic()``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from drivers.config import RealSenseConfig
from drivers.protocol import DriverError
from drivers.realsense import RealSenseCamera
from service.clock import MonotonicClock

pytest.importorskip("pyrealsense2", reason="pyrealsense2 (cableplug[realsense]) not installed")
import make_rs_bag  # noqa: E402 (tests/drivers/make_rs_bag.py, after the skip)

BAG = make_rs_bag.FIXTURE
S = make_rs_bag.synthetic()
W, H, N = make_rs_bag.W, make_rs_bag.H, make_rs_bag.N


@pytest.fixture
def extrinsics(tmp_path: Path) -> Path:
    path = tmp_path / "head.json"
    path.write_text(json.dumps({"parent": "world", "T_parent_camera": np.eye(4).tolist()}))
    return path


def camera(extrinsics: Path, bag: Path = BAG, **cfg) -> RealSenseCamera:
    cfg = RealSenseConfig(bag=str(bag), extrinsics=str(extrinsics), **cfg)
    return RealSenseCamera("head", cfg, MonotonicClock())


async def read_all(cam: RealSenseCamera) -> tuple[list, list[int]]:
    """Every frame until the recording ends, and when each arrived [ns]."""
    frames, arrivals_ns = [], []
    async with cam:
        with pytest.raises(DriverError, match="ended"):
            while True:
                frames.append(await cam.next_frame())
                arrivals_ns.append(time.monotonic_ns())
    return frames, arrivals_ns


def nearest_in_neighbourhood(depth_m: np.ndarray, truth_m: np.ndarray) -> np.ndarray:
    """Per pixel, |depth - truth| at the closest of the pixel's 3x3 neighbourhood of truths."""
    padded = np.pad(truth_m, 1, mode="edge")
    errors = [
        np.abs(depth_m - padded[1 + dv : 1 + dv + H, 1 + du : 1 + du + W])
        for dv in (-1, 0, 1)
        for du in (-1, 0, 1)
    ]
    return np.min(errors, axis=0)


def test_the_fixture_is_a_small_ros1_bag() -> None:
    data = BAG.read_bytes()
    assert data.startswith(b"#ROSBAG V2.0\n")
    assert len(data) < 200_000


async def test_bag_replay_gives_the_recorded_pixels_depth_intrinsics(extrinsics) -> None:
    # width/height left at the live default (640x480): a replay takes the recording's own
    cam = camera(extrinsics, realtime=False)
    frames, _ = await read_all(cam)
    # librealsense's syncer swallows the first frameset of this .bag (every run measured with
    # 2.59.1); the rest came in every run here, but the .db3 test saw librealsense's queue lose
    # one more now and then on a loaded machine
    seqs = [f.seq for f in frames]
    assert len(frames) >= N - 2 and seqs == sorted(set(seqs)) and set(seqs) <= set(range(N))
    assert cam.depth_scale_m == pytest.approx(S.depth_scale_m, rel=1e-6)
    for f in frames:
        np.testing.assert_array_equal(f.color, S.color[f.seq])  # rgb8, lossless (LZ4 chunks)
        assert f.depth_m.dtype == np.float32 and f.depth_m.shape == (H, W)
        truth_m = S.depth_units[f.seq].astype(np.float64) * S.depth_scale_m
        valid = f.depth_m > 0
        assert valid.mean() > 0.9  # rs.align's hole lines between identical cameras (~4 %)
        # rs.align rounds pixel edges that fall on exact half pixels: ~1 % of the pixels take a
        # neighbour's depth (measured); the plane's 2 mm/px slope makes that visible
        exact = np.abs(f.depth_m - truth_m) < 1e-6
        assert exact[valid].mean() > 0.97
        assert np.all(nearest_in_neighbourhood(f.depth_m, truth_m)[valid] < 1e-6)
        i = f.intrinsics
        assert (i.width, i.height) == (W, H)
        assert (i.fx, i.fy, i.cx, i.cy) == pytest.approx((S.fx, S.fy, S.cx, S.cy), abs=1e-4)


async def test_bag_realtime_replay_keeps_the_recorded_stamps_and_pace(extrinsics) -> None:
    cam = camera(extrinsics, realtime=True, serial=S.serial)
    frames, arrivals_ns = await read_all(cam)
    # the first frameset swallowed (see above), and a consumer slower than the recording loses
    # frames in real time (latest wins), as with a live camera
    assert len(frames) >= N - 3 and frames[-1].seq == N - 1
    stamps_ns = np.array([f.stamp_ns for f in frames])
    assert np.all(stamps_ns <= np.array(arrivals_ns))
    # stamp = recorded device time + an offset that only steps down (to a faster arrival)
    recorded_ns = (np.array(S.stamps_ms)[[f.seq for f in frames]] - S.stamps_ms[0]) * 1e6
    offsets_ns = stamps_ns - recorded_ns
    assert np.all(np.diff(offsets_ns) < 1e3) and offsets_ns[0] - offsets_ns[-1] < 50e6
    # the generator recorded in real time, so the file paces playback by the stamps' intervals
    span_s = (recorded_ns[-1] - recorded_ns[0]) / 1e9
    assert (arrivals_ns[-1] - arrivals_ns[0]) / 1e9 > 0.7 * span_s


async def test_a_bag_of_another_serial_is_refused(extrinsics) -> None:
    cam = camera(extrinsics, serial="000000000000")
    with pytest.raises(DriverError, match=f"recorded by serial {S.serial}, expected 000000000000"):
        async with cam:
            pass


async def test_a_cut_short_bag_gets_a_clear_error(extrinsics, tmp_path) -> None:
    cut = tmp_path / "cut.bag"
    data = BAG.read_bytes()
    cut.write_bytes(data[: len(data) // 2])  # the recorder was killed: no index at the end
    # pyrealsense2 itself says "Failed to create ros reader: Error reading from file: wanted 4
    # bytes, read 0 bytes"
    with pytest.raises(DriverError, match=r"cut.bag is incomplete: its index is at byte \d+"):
        async with camera(extrinsics, bag=cut):
            pass
