"""Seeded scenarios of the plug task: where the sockets, the cable and the cameras are.

    scenario = Scenario.from_seed(7, cable="hdmi", initial="left")
    scenario = Scenario.from_config(config.sim)  # what `cableplug run --seed S --cable C` uses
    world = make_world(scenario, clock)

Same seed (and cable, initial, config), same world: every random choice comes from one
``numpy.random.default_rng(seed)`` drawn in a fixed order.

The scene (world = the arm's base, z up, metres):

- Wall: the plane y = ``wall_y_m`` (default -0.60), facing +y. Reachability of end-effector poses
  pointing down with x towards the wall was checked with IK for x in [-0.25, 0.25], z in
  [0.25, 0.45] (and down to z = 0.15 for grasps; ``tests/sim/test_scenario.py``).
- Sockets (``sim.sockets``): face centres 1 cm proud of the wall, z uniform in [0.28, 0.42],
  x in [-0.25, 0.25], source and target 0.15-0.35 m apart in x (uniform), which one is on the
  left uniform.
- Cable (``sim.cable`` profile ``power`` or ``hdmi``, 1 m plus the plug): the plug seated in the
  source socket, the cable running from it towards the robot (y increasing), its far end clamped
  at the anchor, where the cable leaves the edge of the table in front of the wall and hangs
  down (anchor tangent straight down): ``ANCHOR_DY_M`` in front of the wall, ``ANCHOR_DROP_M``
  below the source socket (so z in [-0.42, -0.28]; in proportion to the cable's length for a
  cable of another length than 1 m, ``[sim.cable]``), and ``dx`` to the side of the source socket.
  The paper's three initial states (Experiment 1) are the cable bending LEFT (dx in
  ``INITIAL_DX_M["left"]``, +x: the left as seen from the robot and its cameras, which face the
  wall), MIDDLE, or RIGHT (-x) of the socket; ``random`` draws dx from the whole range. These
  numbers were chosen by scanning the rod's static shapes: with less drop the 1 m cable is
  compressed and buckles (humps, S-shapes); with these, for both profiles, the first 45 cm from
  the plug tip form one bend with y increasing, the grasp region (18-30 cm from the tip) hangs
  1-8 cm below the socket and up to ~4 cm to the side (``tests/sim/test_scenario.py`` checks
  both over seeds).
- Arm: at the SRDF home pose (end effector at about (0.21, -0.26, 0.51) m), gripper open; with
  the wrist camera on the hand (``[sim.wrist] mount = "end_effector"``) at the observation pose
  of that camera (``sim.camera.HAND_OBSERVE_RAD``).
- Cameras: the defaults of ``sim.camera`` unless the config moves them; noise seeds drawn from
  the scenario's generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from service.kinematics.jaco import HOME_RAD
from sim.camera import (
    D435_DISPARITY_STEP_PER_M,
    D435_NOISE,
    HAND_OBSERVE_RAD,
    HEAD_EYE_M,
    HEAD_TARGET_M,
    KINECT_DISPARITY_STEP_PER_M,
    KINECT_NOISE,
    NO_NOISE,
    WRIST_EYE_M,
    WRIST_TARGET_M,
    CameraFaults,
    CameraModel,
    head_camera,
    look_at,
    wrist_camera,
)
from sim.config import SimCableConfig, SimCameraConfig, SimConfig
from sim.sockets import Socket

SOCKET_Z_RANGE_M = (0.28, 0.42)
SOCKET_X_RANGE_M = (-0.25, 0.25)
SOCKET_SPACING_RANGE_M = (0.15, 0.35)
SOCKET_PROTRUSION_M = 0.01
#: Anchor in front of the wall [m], its drop below the source socket [m], and its side offset
#: from the source socket per initial state [m] (+x = left as seen from the robot).
ANCHOR_DY_M = (0.33, 0.40)
ANCHOR_DROP_M = 0.70
INITIAL_DX_M = {
    "left": (0.15, 0.25),
    "middle": (-0.03, 0.03),
    "right": (-0.25, -0.15),
    "random": (-0.25, 0.25),
}
#: Feasibility: the scene is redrawn (same generator, so still deterministic) until the cable
#: beyond a mid-range grasp reaches the grasp pose of the plugged-in target with this slack [m]:
#: otherwise no controller could plug it in (the held cable would be pulled taut by the anchor).
MIN_SLACK_M = 0.08
MAX_DRAWS = 200
MID_GRASP_ARC_M = {"power": 0.24, "hdmi": 0.18}
CABLE_LENGTH_M = 1.0


def plug_in_slack_m(
    cable: str, target_m: np.ndarray, anchor_m: np.ndarray, length_m: float = CABLE_LENGTH_M
) -> float:
    """Cable left over [m] with the plug in the target socket and the grasp at mid-range: the
    cable beyond the grasp minus the straight distance from that grasp point to the anchor."""
    arc = MID_GRASP_ARC_M[cable]
    grasp = target_m + np.array([0.0, arc, 0.0])
    return float(length_m - arc - np.linalg.norm(grasp - anchor_m))


#: The anchor's tangent: straight down, the cable hanging off the table edge.
ANCHOR_TANGENT = np.array([0.0, 0.0, -1.0])
INITIALS = tuple(INITIAL_DX_M)
CABLES = ("power", "hdmi")


if TYPE_CHECKING:
    from service.clock import Clock
    from sim.world import World


class ScenarioError(ValueError):
    """A scenario that cannot be built; the message says what was expected."""


@dataclass(frozen=True, eq=False)
class Scenario:
    """One world's initial state and knobs. Arrays in ``world`` [m]."""

    seed: int
    cable: str
    initial: str
    wall_y_m: float
    source_m: np.ndarray
    target_m: np.ndarray
    anchor_m: np.ndarray
    anchor_dx_m: float
    wrist: CameraModel
    head: CameraModel
    q0_rad: np.ndarray = field(default_factory=lambda: HOME_RAD.copy())
    config: SimConfig = field(default_factory=SimConfig)
    wrist_T_ee_camera: np.ndarray | None = None

    @classmethod
    def from_seed(
        cls,
        seed: int,
        cable: str | SimCableConfig | None = "power",
        initial: str = "random",
        config: SimConfig | None = None,
    ) -> Scenario:
        """The scenario of ``seed`` (module docstring); ``config`` adds its knobs and overrides.
        ``cable``: a preset name or a `SimCableConfig` (None: ``config``'s cable)."""
        if isinstance(cable, str) and cable not in CABLES:
            raise ScenarioError(f"expected cable in {CABLES}, got {cable!r}")
        if initial not in INITIALS:
            raise ScenarioError(f"expected initial in {INITIALS}, got {initial!r}")
        if not isinstance(seed, int) or seed < 0:
            raise ScenarioError(f"expected a seed int >= 0, got {seed!r}")
        cfg = config or SimConfig()
        if cable is not None:
            cfg = cfg.with_cable(cable)
        cfg = cfg.model_copy(update={"seed": seed, "initial": initial})
        cable_cfg = cfg.cable_config
        cable = cable_cfg.preset
        length_m = cable_cfg.profile().length_m
        drop_m = ANCHOR_DROP_M * length_m / CABLE_LENGTH_M
        rng = np.random.default_rng(seed)
        wall_y = cfg.wall_y_m
        face_y = wall_y + SOCKET_PROTRUSION_M
        for _attempt in range(MAX_DRAWS):
            src_xz, tgt_xz = _socket_positions(rng)
            src_xz = cfg.source_socket_xz_m or src_xz
            tgt_xz = cfg.target_socket_xz_m or tgt_xz
            source = np.array([src_xz[0], face_y, src_xz[1]])
            target = np.array([tgt_xz[0], face_y, tgt_xz[1]])
            dx = float(rng.uniform(*INITIAL_DX_M[initial]))
            anchor = np.array(
                [source[0] + dx, wall_y + rng.uniform(*ANCHOR_DY_M), source[2] - drop_m]
            )
            if plug_in_slack_m(cable, target, anchor, length_m) >= MIN_SLACK_M:
                break
        else:
            raise ScenarioError(
                f"seed {seed}: no feasible scene in {MAX_DRAWS} draws (the cable "
                "cannot reach the target socket from its anchor)"
            )
        seeds = rng.integers(0, 2**31 - 1, size=2)
        d435, kinect = D435_NOISE, KINECT_NOISE
        if cfg.scene == "cluttered":
            d435 = d435.realistic(D435_DISPARITY_STEP_PER_M)
            kinect = kinect.realistic(KINECT_DISPARITY_STEP_PER_M)
        wrist = _camera(cfg.wrist, wrist_camera, WRIST_EYE_M, WRIST_TARGET_M, d435, seeds[0])
        head = _camera(cfg.head, head_camera, HEAD_EYE_M, HEAD_TARGET_M, kinect, seeds[1])
        q0, T_ee_camera = HOME_RAD.copy(), None
        if cfg.wrist.mount == "end_effector":
            q0, T_ee_camera, wrist = _hand_mounted(cfg.wrist, wrist)
        return cls(
            seed=seed,
            cable=cable,
            initial=initial,
            wall_y_m=wall_y,
            source_m=source,
            target_m=target,
            anchor_m=anchor,
            anchor_dx_m=dx,
            wrist=wrist,
            head=head,
            q0_rad=q0,
            config=cfg,
            wrist_T_ee_camera=T_ee_camera,
        )

    @classmethod
    def from_config(cls, config: SimConfig) -> Scenario:
        """The scenario ``[sim]`` describes (seed, cable, initial and overrides)."""
        return cls.from_seed(config.seed, None, config.initial, config)

    @property
    def cable_profile(self):
        """The simulated cable's ``sim.cable.CableProfile`` (``[sim.cable]``)."""
        return self.config.cable_config.profile()

    @property
    def scene(self) -> str:
        """``clean`` or ``cluttered`` (``[sim] scene``)."""
        return self.config.scene

    def dressing(self, centerline_m: np.ndarray):
        """The cluttered room of this seed around the cable's initial ``centerline_m``
        (``sim.clutter``; its own random stream: the task's geometry is the clean scene's)."""
        from sim.clutter import draw_dressing

        eyes = np.array([self.wrist.T_world_camera[:3, 3], self.head.T_world_camera[:3, 3]])
        return draw_dressing(
            self.seed, self.wall_y_m, np.array([self.source_m, self.target_m]), centerline_m, eyes
        )

    @property
    def anchor_tangent(self) -> np.ndarray:
        """Unit tangent of the rod at the anchor (direction of increasing node index)."""
        return ANCHOR_TANGENT.copy()

    def sockets(self) -> tuple[Socket, Socket]:
        """(source, target) with the config's magnet and capture knobs."""
        c = self.config
        kw = dict(
            protrusion_m=SOCKET_PROTRUSION_M,
            magnet_force_n=c.magnet_force_n,
            capture_radius_m=c.capture_radius_m,
            capture_angle_rad=math.radians(c.capture_angle_deg),
            capture_distance_m=c.capture_distance_m,
        )
        return Socket("source", self.source_m, **kw), Socket("target", self.target_m, **kw)


def _socket_positions(rng: np.random.Generator) -> tuple[tuple[float, float], tuple[float, float]]:
    spacing = rng.uniform(*SOCKET_SPACING_RANGE_M)
    x_lo = rng.uniform(SOCKET_X_RANGE_M[0], SOCKET_X_RANGE_M[1] - spacing)
    z = rng.uniform(*SOCKET_Z_RANGE_M, size=2)
    source_left = bool(rng.integers(0, 2))
    xs = (x_lo + spacing, x_lo) if source_left else (x_lo, x_lo + spacing)
    return (float(xs[0]), float(z[0])), (float(xs[1]), float(z[1]))


def _camera(cfg: SimCameraConfig, make, eye, target, noise, seed) -> CameraModel:
    T = look_at(cfg.eye_m or eye, cfg.target_m or target)
    faults = CameraFaults(
        drop_probability=cfg.drop_probability,
        extra_noise_m=cfg.extra_noise_m,
        occluder_px=cfg.occluder_px,
        latency_s=cfg.latency_s,
    )
    base = noise if cfg.noise else NO_NOISE
    cam = make(T_world_camera=T, noise=_reseed(base, int(seed)), faults=faults)
    if cfg.rate_hz != cam.rate_hz:
        cam = replace(cam, rate_hz=cfg.rate_hz)  # validated again by CameraModel.__post_init__
    return cam


def _hand_mounted(cfg: SimCameraConfig, camera: CameraModel):
    """(q0, T_ee_camera, camera at q0) of a wrist camera on the hand: the arm starts at the
    observation pose of a hand camera, the camera's pose there is its first."""
    from service.kinematics.jaco import ArmModel

    q0 = np.array(HAND_OBSERVE_RAD)
    T_ee_camera = look_at(cfg.hand_eye_m, cfg.hand_target_m, cfg.hand_up)
    T_world_ee = ArmModel().forward_kinematics(q0)
    return q0, T_ee_camera, replace(camera, T_world_camera=T_world_ee @ T_ee_camera)


def _reseed(noise, seed: int):
    return replace(noise, seed=seed)


def initial_polyline(
    tip_m: np.ndarray, plug_length_m: float, anchor_m: np.ndarray, length_m: float
) -> np.ndarray:
    """A first guess of the cable for the static solve: tip, plug end (along +y), a point
    below the middle of plug end and anchor, anchor, with the cable's length (the depth of the
    middle point found by bisection)."""
    plug_end = tip_m + np.array([0.0, plug_length_m, 0.0])
    lo, hi = 0.0, 2.0 * length_m
    for _ in range(60):
        h = 0.5 * (lo + hi)
        mid = 0.5 * (plug_end + anchor_m) - np.array([0.0, 0.0, h])
        if np.linalg.norm(mid - plug_end) + np.linalg.norm(anchor_m - mid) < length_m:
            lo = h
        else:
            hi = h
    return np.array([tip_m, plug_end, mid, anchor_m])


def make_world(scenario: Scenario, clock: Clock | None = None) -> World:
    """The world of a scenario, the cable at its static equilibrium with the plug seated in the
    source socket. Raises ScenarioError when that solve does not converge."""
    from sim.arm import KinematicArm
    from sim.gripper import Gripper
    from sim.rod import Rod
    from sim.world import World

    cfg = scenario.config
    prof = scenario.cable_profile
    rod = Rod(prof)
    source, target = scenario.sockets()
    rod.set_shape(
        initial_polyline(source.face_center_m, prof.plug_length_m, scenario.anchor_m, prof.length_m)
    )
    world = World(
        profile=prof,
        rod=rod,
        arm=KinematicArm(q_rad=scenario.q0_rad),
        gripper=Gripper(travel_s=cfg.gripper_travel_s),
        source=source,
        target=target,
        wall_y_m=scenario.wall_y_m,
        anchor_m=scenario.anchor_m,
        anchor_tangent=scenario.anchor_tangent,
        clock=clock,
        rate_hz=cfg.world_rate_hz,
        rod_every=cfg.rod_every,
        stall_force_n=cfg.stall_force_n,
    )
    world.cameras = {"wrist": scenario.wrist, "head": scenario.head}
    if scenario.wrist_T_ee_camera is not None:
        world.camera_mounts["wrist"] = scenario.wrist_T_ee_camera
    world.seat("source")
    if cfg.tip_mass_kg > 0:
        world.set_tip_mass(cfg.tip_mass_kg)
    status = rod.solve_static()
    world._read_forces()
    if not status.converged:
        raise ScenarioError(
            f"seed {scenario.seed}: the cable's initial static solve did not "
            f"converge (residual {status.residual_n:.2e} N after "
            f"{status.iterations} iterations)"
        )
    if cfg.scene == "cluttered":
        world.dressing = scenario.dressing(rod.positions_m)
    return world
