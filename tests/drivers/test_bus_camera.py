"""The bus camera: frames published on `camera/{name}/frame` come out of ``next_frame`` bit
for bit, in order; no frame in time is a DriverError."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from drivers.bus_camera import BusCamera, frame_from_message, frame_message
from drivers.config import BusCameraConfig
from drivers.protocol import DriverError, Intrinsics, RGBDFrame
from schemas.codec import decode, encode
from schemas.messages import CameraFrame


def a_frame(seq: int) -> RGBDFrame:  # float depth, a NaN: not whole units
    rng = np.random.default_rng(seq)
    depth = rng.random((6, 8), dtype=np.float32)
    depth[0, 0] = np.nan  # no return
    T = np.eye(4)
    T[:3, 3] = rng.random(3)
    return RGBDFrame(
        color=rng.integers(0, 256, (6, 8, 3), dtype=np.uint8),
        depth_m=depth,
        intrinsics=Intrinsics(width=8, height=6, fx=5.5, fy=5.25, cx=3.5, cy=2.5),
        T_world_camera=T,
        stamp_ns=1000 + seq,
        seq=seq,
        frame_id="wrist_camera",
    )


def same(a: RGBDFrame, b: RGBDFrame) -> bool:
    return (
        np.array_equal(a.color, b.color)
        and np.array_equal(a.depth_m, b.depth_m, equal_nan=True)
        and np.array_equal(a.T_world_camera, b.T_world_camera)
        and (a.intrinsics, a.stamp_ns, a.seq, a.frame_id)
        == (b.intrinsics, b.stamp_ns, b.seq, b.frame_id)
    )


def test_a_frame_survives_the_wire_bit_for_bit() -> None:
    f = a_frame(3)
    assert same(frame_from_message(decode(encode(frame_message("wrist", f)), CameraFrame)), f)


def test_a_frame_whose_image_disagrees_with_its_intrinsics_is_refused() -> None:
    f = a_frame(1)
    with pytest.raises(ValueError, match="intrinsics"):
        frame_message("wrist", RGBDFrame(**{**f.__dict__, "depth_m": f.depth_m[:5]}))


async def test_frames_from_the_bus_in_order_then_a_timeout(bus) -> None:
    cfg = BusCameraConfig(frame_timeout_s=0.3)
    pub = bus.publisher("camera/wrist/frame", CameraFrame)
    async with BusCamera("wrist", cfg, bus, bus.clock) as cam:
        frames = [a_frame(i) for i in range(3)]
        for f in frames:
            assert pub.put(frame_message("wrist", f))
        for f in frames:
            assert same(await cam.next_frame(), f)
        with pytest.raises(DriverError, match="no frame on camera/wrist/frame"):
            await cam.next_frame()


def test_the_bus_driver_needs_the_bus() -> None:
    with pytest.raises(DriverError, match="needs the bus"):
        BusCamera("head", BusCameraConfig(), None, None)


def test_a_frame_in_whole_sensor_units_travels_as_units_and_comes_back_the_same() -> None:
    from schemas.depth_units import units_to_depth
    from service.clock import MonotonicClock
    from sim.drivers import still_frame
    from sim.scenario import Scenario, make_world

    scenario = Scenario.from_seed(0, "power", "middle")
    sim = still_frame(scenario.wrist, make_world(scenario, MonotonicClock()))
    assert sim.depth_unit_m == 0.001  # the simulated D435's 1 mm unit
    counts = np.arange(48, dtype=np.uint16).reshape(6, 8) * 97
    realsense = replace(a_frame(2), depth_m=units_to_depth(counts, 0.00025), depth_unit_m=0.00025)
    for f in (sim, realsense):
        msg = frame_message("wrist", f)
        assert msg.depth_m is None and msg.depth_units is not None
        data = encode(msg)
        as_float = encode(msg.model_copy(update={"depth_m": f.depth_m, "depth_units": None}))
        assert len(as_float) - len(data) == 2 * f.depth_m.size  # 2 bytes a pixel saved
        assert same(frame_from_message(decode(data, CameraFrame)), f)
    # a frame that says it is in units but is not (a NaN) travels as float, bit for bit
    f = replace(a_frame(4), depth_unit_m=0.001)
    msg = frame_message("wrist", f)
    assert msg.depth_units is None and msg.depth_unit_m == 0.0
    assert same(frame_from_message(decode(encode(msg), CameraFrame)), f)
