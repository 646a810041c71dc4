"""Configuration of the simulator: the `[sim]` section (scenario, cable, sockets, cameras, rates).

Every number here is a default of ``sim.scenario.Scenario`` (which documents the scene) and is
validated at load. ``seed`` + ``cable`` + ``initial`` pick the world (same values, same world);
the other keys override what the seed would choose or tune the physics:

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
- Cameras ``[sim.wrist]`` / ``[sim.head]``: pose (``eye_m`` looking at ``target_m``; unset = the
  defaults of ``sim.camera``), noise on/off, and the fault knobs of ``sim.camera.CameraFaults``.
"""

from typing import Literal

from pydantic import Field, model_validator

from service.config_base import Section

Vec3 = tuple[float, float, float]


class SimCameraConfig(Section):
    """`[sim.wrist]` / `[sim.head]`: one simulated camera."""

    eye_m: Vec3 | None = None
    target_m: Vec3 | None = None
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


class SimConfig(Section):
    """`[sim]`."""

    seed: int = Field(default=0, ge=0)
    scene: Literal["clean", "cluttered"] = "clean"
    cable: Literal["power", "hdmi"] = "power"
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
