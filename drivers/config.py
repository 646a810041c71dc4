"""Configuration of the drivers: `[arm]` and `[cameras.wrist]` / `[cameras.head]`.

``driver`` selects the implementation: the simulator's (``sim``), hardware (``jaco``,
``realsense``) or a device served by another process on the bus (``bus``: a camera's frames
from a replayed recording or ``cableplug sim serve``, the arm of ``cableplug sim serve``), per
device, so that a mixed set-up (recorded cameras, simulated arm) works.
Each hardware driver has its own sub-section (`[arm.jaco]`, `[cameras.<name>.realsense]`), read
only when that driver is selected; files it names are checked when the configuration loads.
"""

from typing import Literal

from pydantic import Field, model_validator

from service.config_base import Section


class JacoConfig(Section):
    """`[arm.jaco]`: the JACO v2 through Kinova's SDK (``driver = "jaco"``).

    sdk_lib: path of Kinova's command layer ``USBCommandLayerUbuntu.so``; unset:
    ``$KINOVA_SDK_LIB``, else ``/usr/lib/USBCommandLayerUbuntu.so``. serial: the arm's serial number
    (unset: the first arm found). joint_speed_scale: fraction of the JACO's joint velocity limits
    (36 °/s joints 1–3, 48 °/s joints 4–6) that commands are clipped to; use 0.2 for a first run.
    init_fingers: run InitFingers at start-up (the fingers open fully; takes a few seconds).
    finger_speed_ups: finger velocity while opening or closing [API units/s; 0…6800 is the
    range]. finger_closed_units: finger reading of empty fully closed fingers; a closed hand
    that stops more than holding_margin_units short of it is holding something.
    velocity_feedback_scale: factor on GetAngularVelocity (kinova-ros observed the firmware
    reports half the actual joint speed and doubles it; 2.0 does the same). rt_priority:
    SCHED_FIFO priority of the 100 Hz sender thread (0: normal scheduling; needs CAP_SYS_NICE
    or systemd's LimitRTPRIO=).
    """

    sdk_lib: str | None = None
    serial: str | None = None
    joint_speed_scale: float = Field(default=1.0, gt=0.0, le=1.0)
    init_fingers: bool = True
    finger_speed_ups: float = Field(default=3000.0, gt=0.0, le=6800.0)
    finger_closed_units: float = Field(default=6400.0, gt=0.0, le=6800.0)
    holding_margin_units: float = Field(default=400.0, gt=0.0, le=6800.0)
    velocity_feedback_scale: float = Field(default=2.0, gt=0.0, le=4.0)
    rt_priority: int = Field(default=0, ge=0, le=99)


class BusArmConfig(Section):
    """`[arm.bus]`: an arm served by another process on the bus (``driver = "bus"``, e.g.
    ``cableplug sim serve``). state_key / command_key: its state and command keys; server: the
    name of the server's liveliness token ``health/<server>``; state_timeout_s: an arm state
    older than this (service time) is a DriverError; connect_timeout_s: longest wait at start
    for the server and its first state."""

    state_key: str = Field(default="sim/arm/state", min_length=1)
    command_key: str = Field(default="sim/arm/command", min_length=1)
    server: str = Field(default="sim", pattern=r"^[A-Za-z0-9_\-]+$")
    state_timeout_s: float = Field(default=0.25, gt=0.0, le=10.0)
    connect_timeout_s: float = Field(default=10.0, gt=0.0, le=600.0)


class ArmConfig(Section):
    """`[arm]`: ``driver`` "sim" (the simulated world in this process), "jaco" (the JACO v2
    through Kinova's SDK) or "bus" (served by another process: `[arm.bus]`)."""

    driver: Literal["sim", "jaco", "bus"] = "sim"
    jaco: JacoConfig = Field(default_factory=JacoConfig)
    bus: BusArmConfig = Field(default_factory=BusArmConfig)


class RealSenseConfig(Section):
    """`[cameras.<name>.realsense]`: an Intel RealSense (``driver = "realsense"``), live or replay.

    serial: the device's serial number (live: required when more than one RealSense is plugged
    in; replay: when set, the recording's device must have it). bag: a recording to replay
    instead of a live device: a ROS 1 ``.bag`` (RealSense Viewer, librealsense 2.54) or a ROS 2
    ``.db3`` (librealsense 2.59), played at its own resolution and rate. realtime: replay at the
    recording's pace (true) or as fast as the consumer reads (false). extrinsics: a TOML or JSON
    file with ``T_parent_camera`` (see drivers/extrinsics.py). width, height [px], fps [Hz]: the
    color and depth streams of a live device. frame_timeout_s: longest wait for a frame before a
    DriverError.
    """

    serial: str | None = Field(default=None, min_length=1)
    bag: str | None = None
    realtime: bool = True
    extrinsics: str | None = None
    width: int = Field(default=640, gt=0)
    height: int = Field(default=480, gt=0)
    fps: int = Field(default=30, gt=0, le=90)
    frame_timeout_s: float = Field(default=2.0, gt=0.0, le=60.0)

    def check_files(self) -> None:
        """Raise ValueError naming the file when the bag or the extrinsics file is unusable."""
        from drivers.extrinsics import load_extrinsics
        from drivers.recording_format import recording_format

        if self.extrinsics is None:
            raise ValueError("extrinsics: a RealSense camera needs an extrinsics file")
        load_extrinsics(self.extrinsics)
        if self.bag is not None:
            try:
                recording_format(self.bag)
            except ValueError as e:
                raise ValueError(f"bag: {e}") from None


class BusCameraConfig(Section):
    """`[cameras.<name>.bus]`: frames read from the bus (``driver = "bus"``), e.g. those of a
    recording put back by ``cableplug replay``. key: the bus key (default
    ``camera/<name>/frame``, where perception publishes with ``[record] camera_frames``);
    queue_frames: frames kept when perception falls behind (the oldest is dropped);
    frame_timeout_s: longest wait for a frame before a DriverError. request: ask for each frame
    on `camera/<name>/request` (a camera served live by ``cableplug sim serve``: the server
    renders one frame per request, from the world's newest instant, so no frame waits in a
    queue; the request is re-sent every ``request_retry_s`` until a frame comes); false: take
    the frames as they come (a replayed recording)."""

    key: str | None = Field(default=None, min_length=1)
    queue_frames: int = Field(default=30, ge=1, le=1000)
    frame_timeout_s: float = Field(default=5.0, gt=0.0, le=3600.0)
    request: bool = False
    request_retry_s: float = Field(default=1.0, gt=0.0, le=60.0)


class CameraConfig(Section):
    """`[cameras.<name>]`."""

    driver: Literal["sim", "realsense", "bus"] = "sim"
    realsense: RealSenseConfig = Field(default_factory=RealSenseConfig)
    bus: BusCameraConfig = Field(default_factory=BusCameraConfig)

    @model_validator(mode="after")
    def _hardware_files(self) -> "CameraConfig":
        if self.driver == "realsense":
            self.realsense.check_files()
        return self


class CamerasConfig(Section):
    """`[cameras]`: the wrist camera (cable) and the head camera (wall, sockets)."""

    wrist: CameraConfig = Field(default_factory=CameraConfig)
    head: CameraConfig = Field(default_factory=CameraConfig)
