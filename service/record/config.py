"""`[record]` and `[viewer]`: recording the bus inside the service, and the live viewer."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from service.config_base import Section


def _check_keys(keys: list[str]) -> list[str]:
    from service.record.keys import check_key_expr

    for k in keys:
        check_key_expr(k)
    return keys


class RecordConfig(Section):
    """`[record]`: an MCAP file of the bus, written by the service while it runs.

    enabled: record (default off). path: the file; ``{time}`` becomes the start time (UTC,
    ``20261217T112600Z``); a relative path is taken from the working directory; folders are
    created. keys: key expressions under ``cableplug/{robot}/`` (``*`` one level, ``**`` any).
    max_size_mb: the file is closed when it reaches this size, what comes later is counted as
    dropped (the viewer goes on). queue_mb: messages waiting for the writer thread at most;
    beyond it new ones are dropped and counted (the 100 Hz loop never waits for the file).
    camera_frames: perception publishes every frame it takes as input on
    `camera/{name}/frame` (about 2 MB each at 640 x 480), so that a replay can feed perception.
    compression: of the file's chunks (``none`` costs least CPU; ``lz4`` ~4x smaller for ~3x the
    writer's CPU; ``zstd`` smaller and slower). image_rate_hz: the Foxglove image channels carry
    at most this many frames per second per camera (the raw frame channel keeps every frame).
    view_rate_hz: the same for the other Foxglove views (the 3D scene, the cloud, the joint and
    twist plots; `arm/state` and `control/twist` come at 100 Hz, cloud and model at 30): 15
    is smooth to the eye for motions as slow as this arm's, and the lossless channels keep
    every message for `replay` and analysis. depth_images: also the depth images as Foxglove
    views (``/camera/{name}/depth``, 32FC1; about half the cost of the image views); the raw
    frames always have the depth. writer_nice: the writer thread's nice value above
    the service's (the 100 Hz loop goes first when the CPUs are busy; 0 keeps it equal).
    """

    enabled: bool = False
    path: str = "recordings/cableplug-{time}.mcap"
    keys: list[str] = Field(default_factory=lambda: ["**"], min_length=1)
    max_size_mb: float = Field(default=4096.0, gt=0.0)
    queue_mb: float = Field(default=512.0, gt=0.0, le=65536.0)
    camera_frames: bool = False
    compression: Literal["none", "lz4", "zstd"] = "none"
    image_rate_hz: float = Field(default=5.0, gt=0.0, le=1000.0)
    view_rate_hz: float = Field(default=15.0, gt=0.0, le=1000.0)
    depth_images: bool = False
    writer_nice: int = Field(default=10, ge=0, le=19)

    _keys = field_validator("keys")(classmethod(lambda cls, v: _check_keys(v)))


class ViewerConfig(Section):
    """`[viewer]`: the same channels live on Foxglove's WebSocket protocol (foxglove-sdk's
    server), for the Foxglove app's "Open connection" (``ws://host:port``). Off by default;
    on loopback unless ``host`` says otherwise; ``port`` 0 takes a free port (logged). The
    keys are `[record]`'s."""

    enabled: bool = False
    host: str = "127.0.0.1"
    port: int = Field(default=8765, ge=0, le=65535)
    name: str = "cableplug"
