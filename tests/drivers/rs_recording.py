"""Writes a RealSense recording of synthetic frames with pyrealsense2's software device.

A software device with a depth and a color sensor (same intrinsics, identity extrinsics between
them), wrapped by ``rs.recorder``. The recorder picks the format: pyrealsense2 2.59 only writes
ROS 2 ``.db3`` files ("Output file must have .db3 extension" for a ``.bag`` path); 2.54 writes
ROS 1 ``.bag`` (LZ4 chunks), which is how tests/drivers/make_rs_bag.py made the committed
``.bag`` fixture. Runs under both versions.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyrealsense2 as rs


@dataclass(frozen=True)
class Synthetic:
    """What was recorded: per-frame color (H, W, 3) rgb8, depth (H, W) z16, device stamps [ms]."""

    color: list[np.ndarray]
    depth_units: list[np.ndarray]
    stamps_ms: list[float]
    depth_scale_m: float
    fx: float
    fy: float
    cx: float
    cy: float
    serial: str


def _intrinsics(s: Synthetic, w: int, h: int) -> rs.intrinsics:
    i = rs.intrinsics()
    i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = w, h, s.fx, s.fy, s.cx, s.cy
    i.model, i.coeffs = rs.distortion.none, [0.0] * 5
    return i


def _stream(kind, fmt, bpp: int, uid: int, intr: rs.intrinsics) -> rs.video_stream:
    v = rs.video_stream()
    v.type, v.index, v.uid, v.fmt, v.bpp = kind, 0, uid, fmt, bpp
    v.width, v.height, v.fps, v.intrinsics = intr.width, intr.height, 30, intr
    return v


def _video_frame(pixels: np.ndarray, bpp: int, stamp_ms: float, number: int, profile):
    f = rs.software_video_frame()
    f.pixels, f.bpp, f.stride = pixels, bpp, bpp * pixels.shape[1]
    f.timestamp, f.domain, f.frame_number = stamp_ms, rs.timestamp_domain.hardware_clock, number
    f.profile = profile.as_video_stream_profile()
    return f


def write_recording(path: Path, s: Synthetic) -> None:
    """Record every frame of ``s`` to ``path`` (.db3 with 2.59, .bag with 2.54), in real time.

    The recorder stamps its messages with the time they were written, and real-time playback
    paces by those, so frames are fed at the pace of their own timestamps.
    """
    h, w = s.depth_units[0].shape
    device = rs.software_device()
    device.register_info(rs.camera_info.serial_number, s.serial)
    device.register_info(rs.camera_info.name, "cableplug synthetic")
    depth_sensor, color_sensor = device.add_sensor("Depth"), device.add_sensor("Color")
    intr = _intrinsics(s, w, h)
    dp = depth_sensor.add_video_stream(_stream(rs.stream.depth, rs.format.z16, 2, 0, intr))
    cp = color_sensor.add_video_stream(_stream(rs.stream.color, rs.format.rgb8, 3, 1, intr))
    depth_sensor.add_read_only_option(rs.option.depth_units, s.depth_scale_m)
    identity = rs.extrinsics()
    identity.rotation, identity.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
    dp.register_extrinsics_to(cp, identity)
    recorder = rs.recorder(str(path), device)
    depth_sensor.open(dp)
    color_sensor.open(cp)
    depth_sensor.start(lambda f: None)
    color_sensor.start(lambda f: None)
    t0 = time.monotonic()
    for k, (color, depth, t_ms) in enumerate(zip(s.color, s.depth_units, s.stamps_ms, strict=True)):
        time.sleep(max(0.0, t0 + (t_ms - s.stamps_ms[0]) / 1000.0 - time.monotonic()))
        df = _video_frame(depth, 2, t_ms, k, dp)
        if hasattr(df, "depth_units"):  # 2.54 has no per-frame depth units: the option says it
            df.depth_units = s.depth_scale_m
        depth_sensor.on_video_frame(df)
        color_sensor.on_video_frame(_video_frame(color, 3, t_ms, k, cp))
    for sensor in (depth_sensor, color_sensor):
        sensor.stop()
        sensor.close()
    del recorder, device  # the file is complete once the recorder is destroyed
    gc.collect()
