"""Configuration of the drivers: `[arm]` and `[cameras.wrist]` / `[cameras.head]`.

``driver`` selects the implementation: the simulator's (``sim``) or hardware (``jaco``,
``realsense``), per device, so that a mixed set-up (recorded cameras, simulated arm) works.
"""

from typing import Literal

from pydantic import Field

from service.config_base import Section


class ArmConfig(Section):
    """`[arm]`."""

    driver: Literal["sim", "jaco"] = "sim"


class CameraConfig(Section):
    """`[cameras.<name>]`."""

    driver: Literal["sim", "realsense"] = "sim"


class CamerasConfig(Section):
    """`[cameras]`: the wrist camera (cable) and the head camera (wall, sockets)."""

    wrist: CameraConfig = Field(default_factory=CameraConfig)
    head: CameraConfig = Field(default_factory=CameraConfig)
