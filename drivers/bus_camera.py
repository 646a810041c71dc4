"""A camera that reads its frames from the bus: ``[cameras.<name>] driver = "bus"``.

With ``[record] camera_frames = true`` perception publishes every frame it takes as input on
`camera/{name}/frame` (a :class:`schemas.messages.CameraFrame`); ``cableplug replay`` puts a
recording of them back on the bus, and this driver hands them to perception as if they came
from the device, so perception and modelling run again on a recorded run. Frames are delivered
in order, oldest first; a bounded queue (``queue_frames``) drops the oldest when perception falls
behind (counted in ``frames_dropped``). No frame within ``frame_timeout_s`` is a DriverError.
With ``request = true`` (a camera served live by ``cableplug sim serve``) each ``next_frame``
asks for a frame on `camera/{name}/request` and takes the first frame of an instant after it;
the next frame is asked for as soon as one arrives (taken if it is still at most
``ahead_max_age_s`` old when perception asks): perception gets a frame of now, at its own pace,
and need not wait for each frame's rendering and transfer.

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
from schemas.messages import CameraFrame, CameraIntrinsics
from schemas.served import FrameRequest


def frame_key(name: str) -> str:
    """The bus key of camera ``name``'s frames."""
    return f"camera/{name}/frame"


def request_key(name: str) -> str:
    """The bus key on which a reader of served camera ``name`` asks for its next frame."""
    return f"camera/{name}/request"


def frame_message(name: str, frame: RGBDFrame) -> CameraFrame:
    """The bus message of a driver frame (arrays carried as they are, no copy)."""
    k = frame.intrinsics
    return CameraFrame(
        header=Header(stamp_ns=int(frame.stamp_ns), frame_id=frame.frame_id),
        camera=name,
        camera_seq=max(0, int(frame.seq)),
        intrinsics=CameraIntrinsics(
            width=k.width, height=k.height, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy
        ),
        T_world_camera=np.asarray(frame.T_world_camera, dtype=np.float64),
        color=frame.color,
        depth_m=frame.depth_m,
    )


def frame_from_message(msg: CameraFrame) -> RGBDFrame:
    """The driver frame of a bus message."""
    k = msg.intrinsics
    return RGBDFrame(
        color=msg.color,
        depth_m=msg.depth_m,
        intrinsics=Intrinsics(width=k.width, height=k.height, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy),
        T_world_camera=msg.T_world_camera,
        stamp_ns=msg.header.stamp_ns,
        seq=msg.camera_seq,
        frame_id=msg.header.frame_id,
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
        self._last_stamp_ns = -1  # the stamp of the last frame handed over
        self._returned_ns = 0  # when it was handed over
        self._in_flight = False  # a request was sent (answered or not)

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
        """A frame newer than the last one handed over: the one asked for ahead when the last
        arrived, if it is at most ``ahead_max_age_s`` old now; else the first frame of an
        instant after the last hand-over, asked for now (again at once when an answer is of an
        earlier instant, and every ``request_retry_s`` without one). Either way the next frame
        is asked for as soon as this one arrives: the server renders, encodes and sends it
        while perception works on this one."""
        sub = self._sub
        retry_s = self.cfg.request_retry_s / self._clock.speed
        ahead = self._newest()
        if ahead is not None and ahead.header.stamp_ns > self._last_stamp_ns:
            if self._clock.now_ns() - ahead.header.stamp_ns <= self.cfg.ahead_max_age_s * 1e9:
                return self._taken(ahead)
        if ahead is not None or not self._in_flight:
            self._ask()  # the answer came too old, or nothing was asked yet
        after_ns = max(self._returned_ns, self._last_stamp_ns + 1)
        while True:
            try:
                async with asyncio.timeout(retry_s):
                    msg = await sub.recv()
            except TimeoutError:
                self._ask()
                continue
            if msg.header.stamp_ns >= after_ns:
                return self._taken(msg)
            self._ask()  # an answer of an earlier instant: ask for one of now

    def _taken(self, msg: CameraFrame) -> CameraFrame:
        """Hand ``msg`` over and ask for the next frame at once."""
        self._last_stamp_ns = msg.header.stamp_ns
        self._returned_ns = self._clock.now_ns()
        self._ask()
        return msg

    def _newest(self) -> CameraFrame | None:
        """The newest frame waiting (the older ones dropped), or None."""
        newest = None
        while (msg := self._sub.get_nowait()) is not None:
            newest = msg
        return newest

    def _ask(self) -> None:
        self._in_flight = True
        stamp = Header(stamp_ns=self._clock.now_ns())
        self._requests.put(FrameRequest(header=stamp, camera=self.name))
