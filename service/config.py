"""The whole service's configuration: one pydantic model, loaded from a TOML file.

Defaults run the simulator. Unknown keys and bad values are rejected at start with the file, the
key and what was expected (:class:`ConfigError`). Each package owns its section's model.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from drivers.config import ArmConfig, CamerasConfig
from service.bus.config import BusConfig
from service.config_base import Section
from service.control.config import ControlConfig
from service.modeling.config import ModelingConfig
from service.perception.config import PerceptionConfig
from service.realtime import RealtimeConfig
from service.record.config import RecordConfig, ViewerConfig
from service.task.config import TaskConfig
from sim.config import SimConfig


class ConfigError(ValueError):
    """A configuration file that cannot be used: which file, which key, what was expected."""


class ClockConfig(Section):
    """`[clock]`: ``speed`` > 1 runs the simulator and the service faster than real time
    (simulator only; hardware needs 1)."""

    speed: float = Field(default=1.0, gt=0.0, le=100.0)


NODES = ("task", "control", "perception", "modeling")


class ProcessConfig(Section):
    """`[service]`: what this process runs. ``nodes``: some of task, control, perception,
    modeling (default all four; "modelling" is accepted); the drivers go with the node that
    owns them (the arm with control, the cameras with perception), the others run in other
    processes on the same bus."""

    nodes: list[Literal["task", "control", "perception", "modeling"]] = Field(
        default_factory=lambda: list(NODES), min_length=1
    )

    @field_validator("nodes", mode="before")
    @classmethod
    def _spelling(cls, v: object) -> object:
        if isinstance(v, list):
            return ["modeling" if n == "modelling" else n for n in v]
        return v

    @field_validator("nodes")
    @classmethod
    def _once(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError(f"a node is named twice: {v}")
        return v


class ServiceConfig(Section):
    """The root of the configuration file."""

    robot: str = Field(default="jaco", pattern=r"^[A-Za-z0-9_\-]+$")
    service: ProcessConfig = Field(default_factory=ProcessConfig)
    bus: BusConfig = Field(default_factory=BusConfig)
    clock: ClockConfig = Field(default_factory=ClockConfig)
    perception: PerceptionConfig = Field(default_factory=PerceptionConfig)
    modeling: ModelingConfig = Field(default_factory=ModelingConfig)
    control: ControlConfig = Field(default_factory=ControlConfig)
    task: TaskConfig = Field(default_factory=TaskConfig)
    arm: ArmConfig = Field(default_factory=ArmConfig)
    cameras: CamerasConfig = Field(default_factory=CamerasConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    realtime: RealtimeConfig = Field(default_factory=RealtimeConfig)
    record: RecordConfig = Field(default_factory=RecordConfig)
    viewer: ViewerConfig = Field(default_factory=ViewerConfig)

    @model_validator(mode="after")
    def _cable_described_once(self) -> ServiceConfig:
        """A customised ``[sim.cable]`` implies its modelling profile (under the preset's name,
        the profile the task requests), unless ``[modeling.profiles.<preset>]`` is given, and
        perception's ``[perception.cable] plug_length_m`` and ``axis_offset_m`` (the cable's
        radius) and ``min_points`` (scaled with the cable's width) unless they are given, and the
        detector's expected cable width and shortest held
        stretch (``[perception.detector] cable_diameter_m``, ``min_length_m``)."""
        apply_cable_profile(self)
        return self

    @model_validator(mode="after")
    def _hand_camera_observes_from_its_pose(self) -> ServiceConfig:
        """A simulated wrist camera on the hand (``[sim.wrist] mount = "end_effector"``) makes
        its observation pose the task's (the arm starts there), unless ``[task]
        observe_joints_rad`` is given."""
        apply_hand_camera(self)
        return self


def apply_hand_camera(cfg: ServiceConfig) -> ServiceConfig:
    """See `ServiceConfig._hand_camera_observes_from_its_pose` (in place; returns ``cfg``)."""
    from service.task.config import TaskConfig
    from sim.camera import HAND_OBSERVE_RAD

    on_hand = cfg.sim.wrist.mount == "end_effector" and cfg.cameras.wrist.driver == "sim"
    default = TaskConfig().observe_joints_rad
    if on_hand and cfg.task.observe_joints_rad == default:
        cfg.task.observe_joints_rad = HAND_OBSERVE_RAD
    elif not on_hand and cfg.task.observe_joints_rad == HAND_OBSERVE_RAD:
        cfg.task.observe_joints_rad = default
    return cfg


def apply_cable_profile(cfg: ServiceConfig) -> ServiceConfig:
    """Put the modelling profile ``cfg.sim``'s cable implies into ``cfg.modeling`` (in place;
    see `ServiceConfig._cable_described_once`); returns ``cfg``."""
    from service.modeling.config import _default_profiles, implied_profile
    from sim.cable import PROFILES

    power_radius_m = PROFILES["power"].radius_m

    cable = cfg.sim.cable_config
    if not cable.customised:
        return cfg
    preset = _default_profiles()[cable.preset]
    physical = cable.profile()
    implied = implied_profile(
        preset, PROFILES[cable.preset].plug_length_m, physical.plug_length_m, physical.radius_m
    )
    current = cfg.modeling.profiles.get(cable.preset)
    if current is None or current in (preset, implied):  # else the user's own profile
        if current != implied:
            cfg.modeling.profiles = {**cfg.modeling.profiles, cable.preset: implied}
    # perception's plug rule, surface-to-axis offset and the detector's expected cable width,
    # while they are the defaults
    from service.perception.config import CableConfig, DetectorConfig

    pc, default = cfg.perception.cable, CableConfig()
    if pc.plug_length_m in (default.plug_length_m, physical.plug_length_m):
        pc.plug_length_m = physical.plug_length_m
    if pc.axis_offset_m in (default.axis_offset_m, physical.radius_m):
        pc.axis_offset_m = physical.radius_m
    # the fewest depth returns a cloud needs: a cable gives returns in proportion to its width
    # in pixels, and the default's 50 are the 8 mm power cord's (the model's minimum at least)
    fewest = min(default.min_points, round(default.min_points * physical.radius_m / power_radius_m))
    fewest = max(fewest, cfg.modeling.min_points)
    if pc.min_points in (default.min_points, fewest):
        pc.min_points = fewest
    det, diameter_m = cfg.perception.detector, 2.0 * physical.radius_m
    if det.cable_diameter_m in (DetectorConfig().cable_diameter_m, diameter_m):
        det.cable_diameter_m = diameter_m
    # the shortest held stretch the detector accepts: the plug and as much cable again (the
    # default's 8 cm is the HDMI plug's twice), never longer than the default
    held_m = min(DetectorConfig().min_length_m, 2.0 * physical.plug_length_m)
    if det.min_length_m in (DetectorConfig().min_length_m, held_m):
        det.min_length_m = held_m
    return cfg


def load_config(path: str | Path | None) -> ServiceConfig:
    """Load and validate a TOML configuration file; None gives the defaults (the simulator)."""
    if path is None:
        return ServiceConfig()
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    try:
        cfg = ServiceConfig.model_validate(data)
    except ValidationError as e:
        lines = []
        for err in e.errors():
            key = ".".join(str(p) for p in err["loc"]) or "(root)"
            got = err.get("input")
            got_s = "" if isinstance(got, dict) else f" (got {got!r})"
            lines.append(f"{path}: {key}: {err['msg']}{got_s}")
        raise ConfigError("\n".join(lines)) from None
    zc = cfg.bus.zenoh_config
    if zc and not Path(zc).is_absolute():
        cfg.bus.zenoh_config = str(path.parent / zc)  # relative to the config file's folder
    return cfg
