"""RealSenseCamera replaying a recording of synthetic frames written by pyrealsense2 itself."""

from __future__ import annotations

import asyncio
import json
import sqlite3
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from drivers.config import RealSenseConfig
from drivers.protocol import DriverError, RGBDCamera
from drivers.realsense import RealSenseCamera
from service.clock import MonotonicClock

pytest.importorskip("pyrealsense2", reason="pyrealsense2 (cableplug[realsense]) not installed")
import rs_recording  # noqa: E402 (tests/drivers/rs_recording.py, after the skip)

W, H, N = 640, 480, 6
PERIOD_MS = 1000.0 / 30.0
T_WORLD_CAMERA = np.array(
    [[1.0, 0.0, 0.0, 0.4], [0.0, 0.0, 1.0, -0.6], [0.0, -1.0, 0.0, 0.8], [0.0, 0.0, 0.0, 1.0]]
)


def synthetic(n: int = N) -> rs_recording.Synthetic:
    rng = np.random.default_rng(7)
    u = np.arange(W)[None, :].repeat(H, 0)
    scale = 0.0005  # not the D4xx default (0.001): the driver must read it from the device
    depth_m = [0.8 + 0.0003 * u + 0.01 * k for k in range(n)]  # a tilted plane, moving away
    return rs_recording.Synthetic(
        color=[rng.integers(0, 256, (H, W, 3), dtype=np.uint8) for _ in range(n)],
        depth_units=[np.round(d / scale).astype(np.uint16) for d in depth_m],
        stamps_ms=[5000.0 + k * PERIOD_MS for k in range(n)],
        depth_scale_m=scale,
        fx=612.5,
        fy=611.0,
        cx=321.25,
        cy=239.75,
        serial="935322071234",
    )


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, rs_recording.Synthetic]:
    path = tmp_path_factory.mktemp("rs") / "synthetic.db3"
    s = synthetic()
    rs_recording.write_recording(path, s)
    return path, s


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, rs_recording.Synthetic]:
    """Four times as long: a pace measured over 0.8 s, not over the 0.17 s that one late first
    frame on a loaded host makes up most of."""
    path = tmp_path_factory.mktemp("rs") / "long.db3"
    s = synthetic(4 * N)
    rs_recording.write_recording(path, s)
    return path, s


@pytest.fixture
def extrinsics(tmp_path: Path) -> Path:
    path = tmp_path / "head.json"
    path.write_text(json.dumps({"parent": "world", "T_parent_camera": T_WORLD_CAMERA.tolist()}))
    return path


def camera(bag: Path, extrinsics: Path, **cfg) -> RealSenseCamera:
    cfg = RealSenseConfig(bag=str(bag), extrinsics=str(extrinsics), **cfg)
    return RealSenseCamera("head", cfg, MonotonicClock())


async def read_all(cam: RealSenseCamera) -> list:
    """Every frame until the recording ends."""
    frames = []
    async with cam:
        with pytest.raises(DriverError, match="ended"):
            while True:
                frames.append(await cam.next_frame())
    return frames


def recorded_write_times_s(path: Path) -> np.ndarray:
    """When the recorder wrote each color image (what real-time playback paces by), read from
    the rosbag2 SQLite file itself."""
    with sqlite3.connect(path) as db:
        rows = db.execute(
            "SELECT m.timestamp FROM messages m JOIN topics t ON m.topic_id = t.id "
            "WHERE t.name LIKE '%Color_0/image/data%' ORDER BY m.timestamp"
        ).fetchall()
    return np.array([r[0] for r in rows], dtype=float) / 1e9


async def test_replay_gives_the_recorded_pixels_depth_intrinsics(recording, extrinsics) -> None:
    path, s = recording
    cam = camera(path, extrinsics, realtime=False)
    assert isinstance(cam, RGBDCamera)
    frames = await read_all(cam)
    # as fast as possible still loses a frame now and then on a loaded machine (librealsense's
    # pipeline queue; measured: 2 runs in 10 lost one of six; a CI run of the next test lost
    # two): the frames that come are checked pixel by pixel; that a slow reader gets nearly
    # all of them is the next test's
    seqs = [f.seq for f in frames]
    assert len(frames) >= N - 2 and seqs == sorted(set(seqs)) and set(seqs) <= set(range(N))
    for f in frames:
        color, depth_units = s.color[f.seq], s.depth_units[f.seq]
        assert f.color.dtype == np.uint8 and f.color.shape == (H, W, 3)
        np.testing.assert_array_equal(f.color, color)  # rgb8 is stored losslessly
        assert f.depth_m.dtype == np.float32 and f.depth_m.shape == (H, W)
        truth_m = depth_units.astype(np.float64) * s.depth_scale_m
        valid = f.depth_m > 0
        # rs.align maps each depth pixel's edges into color and rounds; with identical cameras
        # the edges fall on exact half pixels and it leaves isolated hole lines (~6 %, measured)
        assert valid.mean() > 0.9
        assert np.abs(f.depth_m[valid] - truth_m[valid]).max() <= s.depth_scale_m + 1e-6
        i = f.intrinsics
        assert (i.width, i.height) == (W, H)
        assert (i.fx, i.fy, i.cx, i.cy) == pytest.approx((s.fx, s.fy, s.cx, s.cy), abs=1e-4)
        np.testing.assert_array_equal(f.T_world_camera, T_WORLD_CAMERA)
        assert f.frame_id == "head_camera"
    assert cam.depth_scale_m == pytest.approx(s.depth_scale_m, rel=1e-6)


async def test_realtime_replay_keeps_the_recorded_pace_and_stamps(
    long_recording, extrinsics
) -> None:
    path, s = long_recording
    n = len(s.stamps_ms)
    cam = camera(path, extrinsics, realtime=True)
    arrivals, frames = [], []
    async with cam:
        with pytest.raises(DriverError, match="ended"):
            while True:
                frames.append(await cam.next_frame())
                arrivals.append(time.monotonic_ns())
    # Real time means a consumer slower than the recording loses frames (latest wins), as with
    # a live camera; on a loaded machine one in six is sometimes lost.
    assert len(frames) >= n // 2 and frames[-1].seq == n - 1
    stamps = np.array([f.stamp_ns for f in frames])
    assert np.all(stamps <= np.array(arrivals))  # never stamped after its arrival
    # stamp = recorded time + offset, the offset only ever stepping down to a faster arrival
    # (by the transport jitter: a few ms, up to ~60 ms seen at load 8 on 2 cores), else the
    # recording's own intervals exactly
    recorded_ns = (np.array(s.stamps_ms)[[f.seq for f in frames]] - s.stamps_ms[0]) * 1e6
    offsets_ns = stamps - recorded_ns
    assert np.all(np.diff(offsets_ns) < 1e3)
    assert offsets_ns[0] - offsets_ns[-1] < 150e6  # jitter, not a drift of the pace
    elapsed_s = (arrivals[-1] - arrivals[0]) / 1e9
    written_s = recorded_write_times_s(path)[[f.seq for f in frames]]
    assert elapsed_s > 0.7 * (written_s[-1] - written_s[0])  # paced, not as fast as possible


async def test_non_realtime_replay_waits_for_a_slow_consumer(tmp_path, extrinsics) -> None:
    n = 18  # long enough that librealsense's occasional lost frameset (1-2 seen) cannot blur
    path = tmp_path / "long.db3"  # "all but a few" with "every third"
    rs_recording.write_recording(path, synthetic(n))
    cam = camera(path, extrinsics, realtime=False)
    frames = []
    async with cam:
        with pytest.raises(DriverError, match="ended"):
            while True:
                frames.append(await cam.next_frame())
                await asyncio.sleep(0.1)  # 3x slower than the recording
    # in real time this consumer would see about every third frame (6 of 18); here nearly all
    assert len(frames) >= n - 4
    assert np.all(np.diff([f.stamp_ns for f in frames]) > 0)


async def test_serial_of_the_recording_must_match(recording, extrinsics) -> None:
    path, _ = recording
    cam = camera(path, extrinsics, serial="000000000000")
    with pytest.raises(DriverError, match="recorded by serial 935322071234, expected 000000000000"):
        async with cam:
            pass


async def test_wrist_camera_composes_with_the_end_effector_pose(recording, tmp_path) -> None:
    path, _ = recording
    ext = tmp_path / "wrist.toml"
    ext.write_text(
        'parent = "end_effector"\nT_parent_camera = ['
        + ", ".join(str(r) for r in np.eye(4).tolist())
        + "]\n"
    )
    T_world_ee = np.eye(4)
    T_world_ee[:3, 3] = [0.1, 0.2, 0.3]
    cfg = RealSenseConfig(bag=str(path), extrinsics=str(ext), realtime=False)
    with pytest.raises(DriverError, match="needs the arm's pose"):
        RealSenseCamera("wrist", cfg, MonotonicClock())
    cam = RealSenseCamera("wrist", cfg, MonotonicClock(), T_world_parent=lambda t_ns: T_world_ee)
    async with cam:
        f = await cam.next_frame()
    np.testing.assert_array_equal(f.T_world_camera, T_world_ee)


class _WatchedPipeline:
    """The camera's pipeline, with a log of when each call into it began and ended."""

    def __init__(self, pipeline) -> None:
        self._pipeline, self.log, self._lock = pipeline, [], threading.Lock()

    def _note(self, what: str) -> None:
        with self._lock:
            self.log.append(what)

    def try_wait_for_frames(self, ms: int):
        self._note("wait")
        time.sleep(0.05)  # a wait that is still in flight when the task is cancelled
        try:
            return self._pipeline.try_wait_for_frames(ms)
        finally:
            self._note("waited")

    def stop(self) -> None:
        self._note("stop")
        self._pipeline.stop()
        self._note("stopped")


async def test_closing_during_a_frame_wait_stops_the_pipeline_after_the_wait(
    recording, extrinsics
) -> None:
    # asyncio cannot cancel a thread: the wait goes on after its task is cancelled, and stopping
    # the pipeline under it would free the buffers it reads
    path, _ = recording
    cam = camera(path, extrinsics, realtime=True)
    async with cam:
        cam._pipeline = watched = _WatchedPipeline(cam._pipeline)
        with pytest.raises(asyncio.TimeoutError):
            await asyncio.wait_for(cam.next_frame(), timeout=0.01)
    log = watched.log
    assert "stop" in log and log[-1] == "stopped", log
    first_stop = log.index("stop")
    assert log[:first_stop].count("wait") == log[:first_stop].count("waited"), log
    assert "wait" not in log[first_stop:], log
    with pytest.raises(DriverError, match="not started"):
        await cam.next_frame()
