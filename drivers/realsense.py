"""``RealSenseCamera``: an Intel RealSense through pyrealsense2, live or replaying a recording.

Live: the device with the configured serial (so the wrist and the head camera can both be
RealSense), color (rgb8) and depth (z16) at ``width``×``height`` and ``fps``, depth aligned to
color (``rs.align``), so one pixel (u, v) has both a color and a depth. Intrinsics are the color
stream's, read from the device; depth is scaled to metres by the device's depth scale.

Replay (``bag`` set): the same pipeline plays a recording at its recorded pace
(``realtime = true``) or as fast as the consumer asks (``realtime = false``): a ROS 1 ``.bag``
(the RealSense Viewer's and librealsense 2.54's format) or a ROS 2 ``.db3`` (what librealsense
2.59 records); pyrealsense2 2.59 plays both, 2.54 only ``.bag`` (drivers/recording_format.py
names a file neither reads before librealsense tries). The recording's resolution and rate are
used as recorded (``width``, ``height``, ``fps`` are for a live device). The end of the
recording is a :class:`DriverError`. librealsense's syncer often swallows a recording's first
frameset (measured with 2.59: always on a 2.54 ``.bag``, about half the time on a ``.db3``).

``T_world_camera`` comes from the extrinsics file (drivers/extrinsics.py). A camera whose parent
is ``end_effector`` (on the wrist) needs ``T_world_parent(stamp_ns)``, the arm's end-effector pose
at the frame's time, from whoever owns the arm.

Frame stamps are mapped onto the service clock by drivers/stamp_mapper.py. Color and depth are
paired by their device timestamps (within half a frame period); a frameset that pairs a new
frame with an old one is skipped. pyrealsense2 is imported when the camera starts, so that the
service runs without it when no camera uses this driver.
"""

from __future__ import annotations

import asyncio
import importlib.metadata
import logging
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from drivers.config import RealSenseConfig
from drivers.extrinsics import ExtrinsicsError, load_extrinsics
from drivers.protocol import DriverError, Intrinsics, RGBDFrame
from drivers.recording_format import recording_format
from drivers.stamp_mapper import StampMapper
from schemas.depth_units import units_to_depth
from service.clock import Clock

log = logging.getLogger(__name__)

POLL_MS = 100


def sdk_version() -> str:
    """The installed pyrealsense2's version (2.54 has no ``__version__``; the metadata has)."""
    try:
        return importlib.metadata.version("pyrealsense2")
    except importlib.metadata.PackageNotFoundError:
        return "(unknown version)"


def import_pyrealsense2() -> Any:
    """pyrealsense2, or a DriverError that says how to install it."""
    try:
        import pyrealsense2 as rs
    except ImportError as e:
        raise DriverError(
            f"RealSense: pyrealsense2 is not installed ({e}); install the extra: "
            "pip install 'cableplug[realsense]'"
        ) from None
    return rs


class RealSenseCamera:
    """One RealSense camera (``name``: wrist or head); the `[cameras.<name>.realsense]` section."""

    def __init__(
        self,
        name: str,
        cfg: RealSenseConfig,
        clock: Clock,
        T_world_parent: Callable[[int], np.ndarray | None] | None = None,
    ) -> None:
        self.name, self.cfg, self.clock = name, cfg, clock
        self.frame_id = f"{name}_camera"
        if cfg.extrinsics is None:
            raise DriverError(f"RealSense {name}: no extrinsics file configured")
        try:
            self.extrinsics = load_extrinsics(cfg.extrinsics)
        except ExtrinsicsError as e:
            raise DriverError(f"RealSense {name}: {e}") from None
        if self.extrinsics.parent == "end_effector" and T_world_parent is None:
            raise DriverError(
                f"RealSense {name}: {cfg.extrinsics} is relative to end_effector; the camera "
                "needs the arm's pose (T_world_parent)"
            )
        self._T_world_parent = T_world_parent
        self._stamps = StampMapper()
        self._rs: Any = None
        self._pipeline: Any = None
        # librealsense frees a pipeline's buffers in stop(): a frame wait still running on a
        # worker thread (asyncio.to_thread cannot cancel it) would then read freed memory.
        # Every call into the pipeline holds this lock.
        self._lock = threading.Lock()
        self._stopping = threading.Event()  # ends a wait in flight at its next poll
        self._format: str | None = None
        self._last_color_number: int | None = None
        self.skipped = 0
        self.depth_scale_m: float | None = None
        self.intrinsics: Intrinsics | None = None

    # -- connection -------------------------------------------------------------------------

    async def __aenter__(self) -> RealSenseCamera:
        await asyncio.to_thread(self._start)
        return self

    async def __aexit__(self, *exc: object) -> None:
        await asyncio.to_thread(self._stop)

    def _start(self) -> None:
        self._stopping.clear()
        rs = self._rs = import_pyrealsense2()
        config = rs.config()
        if self.cfg.bag is not None:
            self._configure_replay(rs, config, Path(self.cfg.bag))
        else:
            self._configure_live(rs, config)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(config)
        except RuntimeError as e:
            raise DriverError(f"RealSense {self.name}: {self._start_failure(e)}") from None
        self._pipeline = pipeline
        try:
            self._read_device(rs, profile)
        except BaseException:
            self._stop()
            raise
        self._align = rs.align(rs.stream.color)

    def _configure_replay(self, rs: Any, config: Any, bag: Path) -> None:
        try:
            self._format = recording_format(bag)
        except ValueError as e:
            raise DriverError(f"RealSense {self.name}: {e}") from None
        config.enable_device_from_file(str(bag), repeat_playback=False)
        config.enable_stream(rs.stream.depth)
        config.enable_stream(rs.stream.color)

    def _start_failure(self, e: RuntimeError) -> str:
        if self.cfg.bag is None:
            return f"cannot start the pipeline: {e}"
        hint = ""
        if self._format == "rosbag2-db3":
            hint = "; .db3 recordings need a pyrealsense2 that records .db3 (2.59 does, 2.54 not)"
        return (
            f"pyrealsense2 {sdk_version()} cannot play {self.cfg.bag} ({self._format}): {e}{hint}"
        )

    def _configure_live(self, rs: Any, config: Any) -> None:
        if self.cfg.serial is not None:
            config.enable_device(self.cfg.serial)
        w, h, fps = self.cfg.width, self.cfg.height, self.cfg.fps
        config.enable_stream(rs.stream.depth, w, h, rs.format.z16, fps)
        config.enable_stream(rs.stream.color, w, h, rs.format.rgb8, fps)

    def _read_device(self, rs: Any, profile: Any) -> None:
        device = profile.get_device()
        serial = device.get_info(rs.camera_info.serial_number)
        if self.cfg.bag is not None:
            device.as_playback().set_real_time(self.cfg.realtime)
            if self.cfg.serial is not None and serial != self.cfg.serial:
                raise DriverError(
                    f"RealSense {self.name}: {self.cfg.bag} was recorded by serial {serial}, "
                    f"expected {self.cfg.serial}"
                )
        self.depth_scale_m = float(device.first_depth_sensor().get_depth_scale())
        color = profile.get_stream(rs.stream.color).as_video_stream_profile()
        i = color.get_intrinsics()
        self.intrinsics = Intrinsics(i.width, i.height, i.fx, i.fy, i.ppx, i.ppy)
        self._period_ms = 1000.0 / color.fps()
        self._playback = device.as_playback() if self.cfg.bag is not None else None
        log.info(
            "RealSense %s: serial %s, %dx%d, depth scale %g m",
            self.name,
            serial,
            i.width,
            i.height,
            self.depth_scale_m,
        )

    def _stop(self) -> None:
        self._stopping.set()
        with self._lock:  # after the wait in flight, if any (at most POLL_MS)
            if self._pipeline is not None:
                try:
                    self._pipeline.stop()
                except RuntimeError as e:
                    log.warning("RealSense %s: stopping the pipeline: %s", self.name, e)
                self._pipeline = None

    # -- frames -----------------------------------------------------------------------------

    async def next_frame(self) -> RGBDFrame:
        if self._pipeline is None:
            raise DriverError(f"RealSense {self.name}: not started; use `async with`")
        return await asyncio.to_thread(self._next_frame)

    def _next_frame(self) -> RGBDFrame:
        with self._lock:
            if self._pipeline is None:  # stopped while this call waited for the lock
                raise DriverError(f"RealSense {self.name}: stopped")
            # librealsense's frames are released when the call below returns: under the lock
            return self._next_frame_locked()

    def _next_frame_locked(self) -> RGBDFrame:
        while True:
            frames = self._wait()
            arrival_ns = self.clock.now_ns()
            aligned = self._align.process(frames)
            color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
            if self._paired(color, depth):
                return self._frame(color, depth, arrival_ns)
            self.skipped += 1

    def _wait(self) -> Any:
        """The next frameset; DriverError at the end of a recording or after the timeout."""
        waited_ms, timeout_ms = 0, int(self.cfg.frame_timeout_s * 1000)
        while waited_ms < timeout_ms:
            ok, frames = self._pipeline.try_wait_for_frames(POLL_MS)
            if ok:
                return frames
            waited_ms += POLL_MS
            if self._stopping.is_set():
                raise DriverError(f"RealSense {self.name}: stopped")
            if self._playback is not None and (
                self._playback.current_status() == self._rs.playback_status.stopped
            ):
                raise DriverError(f"RealSense {self.name}: recording {self.cfg.bag} ended")
        raise DriverError(
            f"RealSense {self.name}: no frame within {self.cfg.frame_timeout_s} s "
            f"(expected {self.cfg.fps} Hz)"
        )

    def _paired(self, color: Any, depth: Any) -> bool:
        if not color or not depth:
            return False
        if abs(color.get_timestamp() - depth.get_timestamp()) > 0.5 * self._period_ms:
            return False
        number = color.get_frame_number()
        if number == self._last_color_number:
            return False
        self._last_color_number = number
        return True

    def _frame(self, color: Any, depth: Any, arrival_ns: int) -> RGBDFrame:
        if self.intrinsics is None:
            raise DriverError(f"RealSense {self.name}: a frame before the stream's intrinsics")
        stamp_ns = self._stamps.map(int(color.get_timestamp() * 1e6), arrival_ns)
        scale = self.depth_scale_m or 0.0  # read with the intrinsics, at start
        return RGBDFrame(
            color=self._rgb(color),
            # float32(count * scale) per pixel, so that the bus can carry the counts exactly
            depth_m=units_to_depth(np.asanyarray(depth.get_data()), scale),
            intrinsics=self.intrinsics,
            T_world_camera=self._T_world_camera(stamp_ns),
            stamp_ns=stamp_ns,
            seq=int(color.get_frame_number()),
            frame_id=self.frame_id,
            depth_unit_m=scale,
        )

    def _rgb(self, color: Any) -> np.ndarray:
        rs, fmt = self._rs, color.profile.format()
        data = np.asanyarray(color.get_data())
        if fmt == rs.format.rgb8:
            return data.copy()
        if fmt == rs.format.bgr8:
            return data[..., ::-1].copy()
        if fmt == rs.format.rgba8:
            return data[..., :3].copy()
        if fmt == rs.format.bgra8:
            return data[..., 2::-1].copy()
        raise DriverError(f"RealSense {self.name}: expected an rgb8/bgr8 color stream, got {fmt}")

    def _T_world_camera(self, stamp_ns: int) -> np.ndarray:
        T_parent_camera = self.extrinsics.T_parent_camera
        if self._T_world_parent is None:
            return T_parent_camera.copy()
        T_world_parent = self._T_world_parent(stamp_ns)
        if T_world_parent is None:
            raise DriverError(f"RealSense {self.name}: no end-effector pose at {stamp_ns} ns")
        return np.asarray(T_world_parent, dtype=float) @ T_parent_camera
