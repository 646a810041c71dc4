"""A camera that reads its frames from the bus: ``[cameras.<name>] driver = "bus"``.

With ``[record] camera_frames = true`` perception publishes every frame it takes as input on
`camera/{name}/frame` (a :class:`schemas.messages.CameraFrame`); ``cableplug replay`` puts a
recording of them back on the bus, and this driver hands them to perception as if they came
from the device, so perception and modelling run again on a recorded run. Frames are delivered
in order, oldest first; a bounded queue (``queue_frames``) drops the oldest when perception falls
behind (counted in ``frames_dropped``). No frame within ``frame_timeout_s`` is a DriverError.
With ``request = true`` (a camera served live by ``cableplug sim serve``) each ``next_frame``
asks for a frame on `camera/{name}/request` and takes the first frame that arrives after it
(frames queued before are dropped): perception gets a frame of now, at its own pace.

:func:`frame_message` and :func:`frame_from_message` convert between the driver protocol's
:class:`drivers.protocol.RGBDFrame` and the bus message, bit for bit.
"""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np

from drivers.config import BusCameraConfig
from drivers.protocol import DriverError, Intrinsics, RGBDFrame
from schemas.base import Header
from schemas.depth_units import depth_to_units
from schemas.messages import CameraFrame, CameraIntrinsics
from schemas.served import FrameRequest


def frame_key(name: str) -> str:
    """The bus key of camera ``name``'s frames."""
    return f"camera/{name}/frame"


def request_key(name: str) -> str:
    """The bus key on which a reader of served camera ``name`` asks for its next frame."""
    return f"camera/{name}/request"


def frame_message(name: str, frame: RGBDFrame) -> CameraFrame:
    """The bus message of a driver frame: the depth as the sensor's integer units when the
    frame says it is such and every pixel checks (half the bytes), else as float32 metres;
    the other arrays carried as they are, no copy."""
    k = frame.intrinsics
    units = depth_to_units(frame.depth_m, frame.depth_unit_m) if frame.depth_unit_m else None
    return CameraFrame(
        header=Header(stamp_ns=int(frame.stamp_ns), frame_id=frame.frame_id),
        camera=name,
        camera_seq=max(0, int(frame.seq)),
        intrinsics=CameraIntrinsics(
            width=k.width, height=k.height, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy
        ),
        T_world_camera=np.asarray(frame.T_world_camera, dtype=np.float64),
        color=frame.color,
        depth_m=frame.depth_m if units is None else None,
        depth_units=units,
        depth_unit_m=frame.depth_unit_m if units is not None else 0.0,
    )


def frame_from_message(msg: CameraFrame) -> RGBDFrame:
    """The driver frame of a bus message (the same depth bits as the frame it was made of)."""
    k = msg.intrinsics
    return RGBDFrame(
        color=msg.color,
        depth_m=msg.depth_metres(),
        intrinsics=Intrinsics(width=k.width, height=k.height, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy),
        T_world_camera=msg.T_world_camera,
        stamp_ns=msg.header.stamp_ns,
        seq=msg.camera_seq,
        frame_id=msg.header.frame_id,
        depth_unit_m=msg.depth_unit_m,
    )


class BusCamera:
    """``drivers.protocol.RGBDCamera`` over `camera/{name}/frame` (or ``cfg.key``)."""

    def __init__(self, name: str, cfg: BusCameraConfig, bus, clock) -> None:
        if bus is None:
            raise DriverError(f"camera {name}: driver 'bus' needs the bus; none was given")
        self.name = name
        self.key = cfg.key or frame_key(name)
        self.cfg = cfg
        self._bus, self._clock = bus, clock
        self._sub: Any = None  # the bus's Subscription[CameraFrame] while open
        self._requests: Any = None  # its Publisher[FrameRequest] (request = true)
        self._returned_ns = 0  # when the last requested frame was handed over

    @property
    def frames_dropped(self) -> int:
        return self._sub.drops if self._sub is not None else 0

    async def __aenter__(self) -> BusCamera:
        self._sub = self._bus.subscribe(self.key, CameraFrame, maxsize=self.cfg.queue_frames)
        if self.cfg.request:
            self._requests = self._bus.publisher(request_key(self.name), FrameRequest)
        return self

    async def __aexit__(self, *exc: object) -> None:
        sub, self._sub = self._sub, None
        if sub is not None:
            sub.close()
        requests, self._requests = self._requests, None
        if requests is not None:
            requests.close()

    async def next_frame(self) -> RGBDFrame:
        if self._sub is None:
            raise DriverError(f"bus camera {self.name}: not open (use `async with`)")
        timeout_s = self.cfg.frame_timeout_s / self._clock.speed
        try:
            if self._requests is not None:
                msg = await asyncio.wait_for(self._requested(), timeout_s)
            else:
                msg = await asyncio.wait_for(self._sub.recv(), timeout_s)
        except TimeoutError:
            raise DriverError(
                f"bus camera {self.name}: no frame on {self.key} within "
                f"{self.cfg.frame_timeout_s:g} s"
            ) from None
        except Exception as e:  # BusClosed
            raise DriverError(f"bus camera {self.name}: {e}") from None
        return frame_from_message(msg)

    async def _requested(self) -> CameraFrame:
        """The first frame after a request (re-sent every ``request_retry_s``) of an instant
        after the previous frame was handed over (a late answer to a re-sent request is not)."""
        sub, requests = self._sub, self._requests
        while sub.get_nowait() is not None:  # frames of earlier requests: not of now
            pass
        retry_s = self.cfg.request_retry_s / self._clock.speed
        while True:
            requests.put(
                FrameRequest(header=Header(stamp_ns=self._clock.now_ns()), camera=self.name)
            )
            try:
                async with asyncio.timeout(retry_s):
                    while (msg := await sub.recv()).header.stamp_ns < self._returned_ns:
                        pass
            except TimeoutError:
                continue
            self._returned_ns = self._clock.now_ns()
            return msg
