"""Configuration of the simulator: the `[sim]` section (scenario, cable, sockets, cameras, rates).

Every number here is a default of ``sim.scenario.Scenario`` (which documents the scene) and is
validated at load. ``seed`` + ``scene`` + ``cable`` + ``initial`` pick the world (same values,
same world); the other keys override what the seed would choose or tune the physics:

- ``scene``: ``clean`` (the paper's: a uniform wall, the sockets, the cable, the arm) or
  ``cluttered`` (``sim.clutter``: furniture, floor, wall boxes and plates, a second cable, a
  textured lamp-lit wall, per-seed exposure and white balance, realistic edges and depth).
- Scene (world frame = the arm's base, z up): the wall is the plane y = ``wall_y_m``; sockets
  are drawn at z in [0.28, 0.42] m, x in [-0.25, 0.25] m, 0.15-0.35 m apart in x, unless
  ``source_socket_xz_m`` / ``target_socket_xz_m`` fix them.
- Magnets and capture (``sim.sockets``): ``magnet_force_n``, ``capture_radius_m``,
  ``capture_angle_deg``, ``capture_distance_m``.
- Arm and gripper (``sim.arm``, ``sim.gripper``): ``stall_force_n`` (the force on the gripper
  above which the arm stops advancing into it), ``gripper_travel_s``.
- Rates: the world steps at ``world_rate_hz`` of simulated time (>= 200 Hz); the rod is updated
  every ``rod_every`` world steps.
- Cable ``[sim.cable]`` (``SimCableConfig``): a preset and any of its values; ``cable =
  "power"`` is the short form.
- Cameras ``[sim.wrist]`` / ``[sim.head]``: pose (``eye_m`` looking at ``target_m``; unset = the
  defaults of ``sim.camera``), noise on/off, and the fault knobs of ``sim.camera.CameraFaults``.
"""

from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from service.config_base import Section

Vec3 = tuple[float, float, float]


class SimCameraConfig(Section):
    """`[sim.wrist]` / `[sim.head]`: one simulated camera.

    mount: ``world`` (fixed: ``eye_m`` looking at ``target_m`` in world) or ``end_effector``
    (on the hand, eye-in-hand: ``hand_eye_m`` looking at ``hand_target_m``, both in the
    ``end_effector`` frame, image up towards ``hand_up``; the camera moves with the hand and
    each frame carries its pose at the frame's stamp; the arm starts at, and the task observes
    from, ``sim.camera.HAND_OBSERVE_RAD``). The defaults (``sim.camera.HAND_EYE_M`` ...) put
    a D435 on the last link, 22 cm back from the jaws along the approach and 9 cm to the side,
    looking at what lies 20 cm ahead of the jaws along x: the held cable and its plug."""

    mount: Literal["world", "end_effector"] = "world"
    eye_m: Vec3 | None = None
    target_m: Vec3 | None = None
    hand_eye_m: Vec3 = (0.0, -0.09, -0.22)
    hand_target_m: Vec3 = (0.2, 0.0, 0.03)
    hand_up: Vec3 = (0.0, 0.0, -1.0)
    noise: bool = True
    drop_probability: float = Field(default=0.0, ge=0.0, le=1.0)
    extra_noise_m: float = Field(default=0.0, ge=0.0, le=0.1)
    occluder_px: tuple[int, int, int, int] | None = None
    latency_s: float = Field(default=0.0, ge=0.0, le=2.0)
    rate_hz: float = Field(default=30.0, gt=0.0, le=120.0)

    @model_validator(mode="after")
    def _pose_pair(self) -> "SimCameraConfig":
        if (self.eye_m is None) != (self.target_m is None):
            raise ValueError(
                f"give both eye_m and target_m or neither, got eye_m={self.eye_m}, "
                f"target_m={self.target_m}"
            )
        return self


class SimCableConfig(Section):
    """`[sim.cable]`: the simulated cable, a preset (``power`` or ``hdmi``, ``sim.cable``) with
    any of its values replaced. ``[sim] cable = "hdmi"`` is the short form of
    ``[sim.cable] preset = "hdmi"``. The modelling profile follows from it
    (``service.modeling.config.implied_profile``: plug length, cable radius, grasp window), so a
    cable is described once.

    length_m: the flexible cable, plug excluded; diameter_m: its outer diameter; ei_nm2: bending
    stiffness E I; mass_per_m_kg: linear density; color_rgb: its colour (0..255);
    plug_length_m / plug_diameter_m: the rigid plug body (its mass scales with its volume from
    the preset's); plug_color_rgb: the plug's colour (0..255), unset: derived from the cable's
    (``sim.cable.default_plug_color``: a light cable has a plug of its colour, a dark one the
    presets' black plug).
    """

    preset: Literal["power", "hdmi"] = "power"
    length_m: float | None = Field(default=None, ge=0.3, le=3.0)
    diameter_m: float | None = Field(default=None, ge=0.001, le=0.03)
    ei_nm2: float | None = Field(default=None, ge=1e-5, le=5.0)
    mass_per_m_kg: float | None = Field(default=None, gt=0.0, le=1.0)
    color_rgb: tuple[int, int, int] | None = None
    plug_length_m: float | None = Field(default=None, ge=0.01, le=0.12)
    plug_diameter_m: float | None = Field(default=None, ge=0.004, le=0.03)
    plug_color_rgb: tuple[int, int, int] | None = None

    @field_validator("color_rgb", "plug_color_rgb")
    @classmethod
    def _color(cls, v, info):
        if v is not None and not all(0 <= c <= 255 for c in v):
            raise ValueError(f"expected {info.field_name} three integers in 0..255, got {v}")
        return v

    @model_validator(mode="after")
    def _plug_holds_the_cable(self) -> "SimCableConfig":
        from sim.cable import PROFILES

        base = PROFILES[self.preset]
        d = self.diameter_m if self.diameter_m is not None else 2 * base.radius_m
        plug_d = (
            self.plug_diameter_m if self.plug_diameter_m is not None else 2 * base.plug_radius_m
        )
        if plug_d < d:
            raise ValueError(
                f"expected plug_diameter_m >= diameter_m (the plug is moulded around the "
                f"cable), got {plug_d} < {d}"
            )
        if plug_d > 0.024:
            raise ValueError(
                f"expected plug_diameter_m <= 0.024 (the socket's face is 70 mm across and the "
                f"fingers close around the plug's neighbourhood), got {plug_d}"
            )
        return self

    @property
    def customised(self) -> bool:
        """Whether any value differs from the preset's (not only ``preset`` given)."""
        return any(getattr(self, k) is not None for k in _CABLE_KEYS)

    def profile(self):
        """The ``sim.cable.CableProfile`` this describes (the preset's when nothing is set)."""
        from sim.cable import PROFILES

        base = PROFILES[self.preset]
        if not self.customised:
            return base
        changes: dict[str, Any] = {"name": f"{self.preset}-custom"}
        for key in (
            "length_m",
            "ei_nm2",
            "mass_per_m_kg",
            "plug_length_m",
            "color_rgb",
            "plug_color_rgb",
        ):
            if getattr(self, key) is not None:
                changes[key] = getattr(self, key)
        if self.diameter_m is not None:
            changes["radius_m"] = self.diameter_m / 2
        if self.plug_diameter_m is not None:
            changes["plug_radius_m"] = self.plug_diameter_m / 2
        volume = (
            changes.get("plug_length_m", base.plug_length_m)
            * changes.get("plug_radius_m", base.plug_radius_m) ** 2
        )
        changes["plug_mass_kg"] = (
            base.plug_mass_kg * volume / (base.plug_length_m * base.plug_radius_m**2)
        )
        # EA scales with the cross-section (strain under the task's pulls stays ~1e-4)
        radius = changes.get("radius_m", base.radius_m)
        changes["axial_stiffness_n"] = base.axial_stiffness_n * (radius / base.radius_m) ** 2
        return base.with_changes(**changes)


_CABLE_KEYS = (
    "length_m",
    "diameter_m",
    "ei_nm2",
    "mass_per_m_kg",
    "color_rgb",
    "plug_length_m",
    "plug_diameter_m",
    "plug_color_rgb",
)


class SimConfig(Section):
    """`[sim]`."""

    seed: int = Field(default=0, ge=0)
    scene: Literal["clean", "cluttered"] = "clean"
    cable: SimCableConfig = Field(default_factory=SimCableConfig)
    initial: Literal["left", "middle", "right", "random"] = "middle"
    wall_y_m: float = Field(default=-0.60, ge=-0.80, le=-0.45)
    source_socket_xz_m: tuple[float, float] | None = None
    target_socket_xz_m: tuple[float, float] | None = None
    tip_mass_kg: float = Field(default=0.0, ge=0.0, le=0.5)
    magnet_force_n: float = Field(default=8.0, gt=0.0, le=100.0)
    capture_radius_m: float = Field(default=0.012, gt=0.0, le=0.03)
    capture_angle_deg: float = Field(default=8.0, gt=0.0, le=45.0)
    capture_distance_m: float = Field(default=0.01, gt=0.0, le=0.05)
    stall_force_n: float = Field(default=15.0, gt=0.0, le=200.0)
    gripper_travel_s: float = Field(default=0.4, ge=0.01, le=10.0)
    world_rate_hz: float = Field(default=200.0, ge=200.0, le=2000.0)
    rod_every: int = Field(default=1, ge=1, le=10)
    wrist: SimCameraConfig = Field(default_factory=SimCameraConfig)
    head: SimCameraConfig = Field(default_factory=SimCameraConfig)

    @field_validator("cable", mode="before")
    @classmethod
    def _short_form(cls, v):
        """``cable = "hdmi"`` is ``[sim.cable] preset = "hdmi"``."""
        if isinstance(v, str):
            return {"preset": v}
        return v

    @property
    def cable_config(self) -> "SimCableConfig":
        """``cable`` as a `SimCableConfig` (also when a preset name was put in by
        ``model_copy(update=...)``, which does not validate)."""
        c = self.cable
        return SimCableConfig(preset=c) if isinstance(c, str) else c

    @property
    def cable_name(self) -> str:
        """The cable's preset (the name of its modelling profile and of the task's request)."""
        return self.cable_config.preset

    def with_cable(self, cable: "str | SimCableConfig") -> "SimConfig":
        """A copy with another cable (a preset name or a `SimCableConfig`), validated."""
        return self.model_validate({**self.model_dump(), "cable": _as_dict(cable)})


def _as_dict(cable: "str | SimCableConfig") -> "dict | str":
    return cable.model_dump() if isinstance(cable, SimCableConfig) else cable
