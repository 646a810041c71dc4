"""Drivers by configuration: ``driver = "sim" | "jaco" | "realsense" | "bus"`` per device
(``bus``: served by another process, e.g. ``cableplug sim serve``).

::

    arm = make_arm(cfg.arm, clock, world, bus)                 # SimArm, JacoArm or BusArm
    head = make_camera("head", cfg.cameras.head, clock, world)  # SimCamera or RealSenseCamera

Every device chooses on its own, so a mixed set-up works (a recorded head camera, a simulated
arm and wrist camera). Hardware drivers and the simulator are imported only when chosen; this is
the one place that calls their constructors. ``world`` is needed only by simulated devices.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from drivers.config import ArmConfig, CameraConfig
from drivers.protocol import Arm, DriverError, RGBDCamera
from service.clock import Clock


def make_arm(cfg: ArmConfig, clock: Clock, world: Any = None, bus: Any = None) -> Arm:
    """The arm of `[arm]`: the simulator's (needs ``world``), the JACO through its SDK, or one
    served by another process on the bus (needs ``bus``: ``cableplug sim serve``)."""
    if cfg.driver == "jaco":
        from drivers.jaco import JacoArm

        return JacoArm(cfg.jaco, clock)
    if cfg.driver == "bus":
        from drivers.bus_arm import BusArm

        return BusArm(cfg.bus, bus, clock)
    if world is None:
        raise DriverError("arm: driver 'sim' needs the simulated world; none was given")
    from sim.drivers import SimArm

    return SimArm(world)


def make_camera(
    name: str,
    cfg: CameraConfig,
    clock: Clock,
    world: Any = None,
    T_world_parent: Callable[[int], np.ndarray | None] | None = None,
    bus: Any = None,
) -> RGBDCamera:
    """Camera ``name`` (wrist or head) of `[cameras.<name>]`.

    ``T_world_parent(stamp_ns)``: the end-effector pose at a time, for a RealSense whose
    extrinsics are relative to ``end_effector`` (a wrist camera on the real arm, and a simulated
    camera on the hand: ``[sim.wrist] mount = "end_effector"``). ``bus``: for ``driver = "bus"``
    (frames read from `camera/<name>/frame`).
    """
    if cfg.driver == "bus":
        from drivers.bus_camera import BusCamera

        return BusCamera(name, cfg.bus, bus, clock)
    if cfg.driver == "realsense":
        from drivers.realsense import RealSenseCamera

        return RealSenseCamera(name, cfg.realsense, clock, T_world_parent=T_world_parent)
    if world is None:
        raise DriverError(f"camera {name}: driver 'sim' needs the simulated world; none was given")
    from sim.drivers import SimCamera

    mount = getattr(world, "camera_mounts", {}).get(name)  # T_ee_camera of a camera on the hand
    return SimCamera(world, _sim_camera_model(world, name), clock, mount, T_world_parent)


def _sim_camera_model(world: Any, name: str) -> Any:
    """The simulated world's model of camera ``name`` (``world.cameras[name]``)."""
    cameras = getattr(world, "cameras", None)
    if not isinstance(cameras, dict) or name not in cameras:
        known = sorted(cameras) if isinstance(cameras, dict) else []
        raise DriverError(
            f"camera {name}: the simulated world has no camera {name!r} "
            f"(expected one of world.cameras: {known})"
        )
    return cameras[name]
