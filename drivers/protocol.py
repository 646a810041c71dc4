"""The interfaces between the service and the hardware: an arm and an RGB-D camera.

Implementations (chosen by configuration, never by code):

- ``sim.drivers``: views onto the simulated world (first-class fakes, like httpx's MockTransport).
- ``drivers.jaco.JacoArm``: the Kinova JACO v2 through Kinova's SDK.
- ``drivers.realsense.RealSenseCamera``: Intel RealSense through pyrealsense2 (live or .bag).

Every driver is an async context manager: ``async with arm: ...`` connects, and leaving the block
stops the arm (zero velocity) before anything else is released.

Exceptions::

    DriverError            any driver fault; the message names the device and what failed
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


class DriverError(RuntimeError):
    """A driver fault: the device, the call and what went wrong."""


@dataclass(frozen=True)
class JointState:
    """Measured arm state at ``stamp_ns`` (service clock).

    position_rad: joint angles, shape (6,), the arm model's convention (Kinova API angles in rad).
    velocity_radps: joint velocities, shape (6,).
    """

    stamp_ns: int
    position_rad: np.ndarray
    velocity_radps: np.ndarray


@dataclass(frozen=True)
class GripperState:
    """closed: the fingers are closed (or closing); holding: something is between the fingers
    (the drivers' best knowledge: the finger positions stopped short of fully closed)."""

    stamp_ns: int
    closed: bool
    holding: bool
    moving: bool


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics [px]: u = fx * X / Z + cx, v = fy * Y / Z + cy (camera frame: x right,
    y down, z forward, the OpenCV convention)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class RGBDFrame:
    """One aligned color + depth frame.

    color: uint8, shape (H, W, 3), RGB order.
    depth_m: float32, shape (H, W), metres along the optical axis; 0 or NaN where no return.
    T_world_camera: (4, 4) pose of the camera's optical frame in ``world``.
    stamp_ns: capture time on the service clock. seq: frame counter of the camera.
    depth_unit_m: the sensor's depth unit when ``depth_m`` is its integer counts times it (a
    RealSense's depth scale, the simulator's quantum), else 0; a hint, checked wherever it is
    used (:mod:`schemas.depth_units`): frames on the bus then carry half the depth bytes.
    """

    color: np.ndarray
    depth_m: np.ndarray
    intrinsics: Intrinsics
    T_world_camera: np.ndarray
    stamp_ns: int
    seq: int
    frame_id: str
    depth_unit_m: float = 0.0


@runtime_checkable
class Arm(Protocol):
    """A 6-joint arm commanded in joint velocity.

    A velocity command must be renewed every control period (10 ms): a command older than two
    periods is treated as zero, as the JACO's trajectory FIFO does.
    """

    async def __aenter__(self) -> Arm: ...

    async def __aexit__(self, exc_type: object, exc: object, tb: object) -> None: ...

    async def read_state(self) -> JointState:
        """The latest joint positions and velocities."""
        ...

    async def send_velocity(self, qdot_radps: np.ndarray) -> None:
        """Command joint velocities, shape (6,) [rad/s], valid for two control periods."""
        ...

    async def stop(self) -> None:
        """Zero velocity now."""
        ...

    async def set_gripper(self, closed: bool) -> None:
        """Start closing (True) or opening (False) the fingers; returns at once."""
        ...

    async def gripper_state(self) -> GripperState:
        """The fingers' state."""
        ...


@runtime_checkable
class RGBDCamera(Protocol):
    """An RGB-D camera delivering aligned frames at its own rate."""

    name: str

    async def __aenter__(self) -> RGBDCamera: ...

    async def __aexit__(self, exc_type: object, exc: object, tb: object) -> None: ...

    async def next_frame(self) -> RGBDFrame:
        """Wait for and return the next frame (raises DriverError when the device fails)."""
        ...
