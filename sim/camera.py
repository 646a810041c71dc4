"""Simulated RGB-D camera models: pinhole intrinsics, pose, range, depth noise and fault knobs.

A `CameraModel` is plain data: what `sim.render.render` needs to draw an ideal frame, what
`sim.render_noise.apply_depth_noise` needs to make it look like a real sensor, and the
`CameraFaults` the simulator's camera driver injects (dropped frames, extra depth noise, an
occluding patch, added latency).

Default cameras (world frame: z up, the wall is the plane y = -0.60 facing +y, sockets at about
z 0.30-0.45 and x -0.25...0.25, the arm's base at the origin):

- `wrist_camera()`: RealSense D435-like, 640x480, fx = fy = 615 px, 30 Hz, fixed in the world at
  (-0.60, 0.10, 0.80) m looking at (0.0, -0.35, 0.25) m, where the other arm of a humanoid would
  hold it: the cable's working region (x -0.25...0.25, y -0.60...-0.20, z 0.12...0.45: between
  the sockets and 0.4 m in front of the wall) fits in the image with a 15 px margin, at 0.6-1.3 m,
  seen obliquely from above and the side so that both the sideways (x) and the vertical (z)
  bending of the cable show. (With a 55 deg field of view nothing nearer holds the whole region.)
- `head_camera()`: Kinect-like, 640x480, fx = fy = 525 px, 30 Hz, above and behind the robot and
  left of the arm's base at (-0.25, 0.35, 1.05) m looking at the wall at (0.0, -0.60, 0.38) m:
  wall and both sockets in view, at ~1.3 m.

Both poses are arguments (`look_at(eye_m, target_m)` builds a pose from two points), so the
simulator's configuration can move them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from drivers.protocol import Intrinsics


class CameraModelError(ValueError):
    """A camera model, noise model or fault set that cannot be used; the message says why."""


def _require(ok: bool | np.bool_, expected: str, got: object) -> None:
    if not ok:
        raise CameraModelError(f"expected {expected}, got {got!r}")


@dataclass(frozen=True)
class DepthNoise:
    """Depth noise of a structured-light / active-stereo sensor.

    sigma(z) = sigma0_m + k_per_m * z**2   [m], z the ideal depth [m]: the axial noise of a
    triangulating sensor grows with the square of the distance (disparity noise is constant in
    pixels, and z = f*b/disparity). Defaults are D435-like: with f = 385 px (depth imager at
    640x480), baseline b = 50 mm and 0.08 px subpixel RMS, k = 0.08 / (385 * 0.05) ~ 0.004 /m,
    i.e. ~1 mm at 0.5 m and ~4 mm at 1 m.

    Edges: a pixel deeper than one of its 4-neighbours by more than ``edge_jump_m`` is the far
    side of an edge (the background beside a silhouette, where a stereo or structured-light
    sensor's two views disagree); those pixels, dilated by ``edge_width_px``, lose their return
    with probability ``edge_dropout_probability`` (a D435 loses returns at silhouettes). Any
    other valid pixel is lost with ``random_dropout_probability``. Depths are rounded to
    ``quantum_m`` (the sensors' 1 mm unit; 0 = no rounding).

    seed: seed of the camera's noise generator (`rng()`); same seed, same noise.

    What a real sensor adds beyond that (all off by default, on in cluttered scenes:
    ``realistic``): ``disparity_step_per_m`` q: the sensor measures disparity in steps, so depth
    comes in steps that grow as q z^2 (z' = 1 / (q round(1 / (q z)))); ``flying_pixel_probability``:
    a pixel on a depth edge (either side: its 3x3 neighbourhood spans more than ``edge_jump_m``)
    takes a depth between the two surfaces (the sensor's window straddles both; a jump of
    more than 5 % of the depth too, so that a steep wall is no edge); dark surfaces
    (colour grey < ``dark_gray``: black plastic absorbs the projector's infrared) and shiny ones
    (grey >= ``shiny_gray``: a specular highlight saturates the infrared image) lose their return
    with ``dark_dropout_probability`` / ``shiny_dropout_probability``.
    """

    def realistic(self, disparity_step_per_m: float) -> DepthNoise:
        """This noise with the real sensor's extra effects on (the values of cluttered scenes):
        the given disparity step, flying pixels at 40 % of edge pixels, 30 % of dark pixels and
        80 % of highlights lost."""
        return replace(
            self,
            disparity_step_per_m=disparity_step_per_m,
            flying_pixel_probability=0.4,
            dark_dropout_probability=0.3,
            shiny_dropout_probability=0.8,
        )

    sigma0_m: float = 0.0005
    k_per_m: float = 0.004
    edge_jump_m: float = 0.01
    edge_width_px: int = 1
    edge_dropout_probability: float = 0.6
    random_dropout_probability: float = 0.002
    quantum_m: float = 0.001
    seed: int = 0
    disparity_step_per_m: float = 0.0
    flying_pixel_probability: float = 0.0
    dark_dropout_probability: float = 0.0
    dark_gray: int = 40
    shiny_dropout_probability: float = 0.0
    shiny_gray: int = 245

    def __post_init__(self) -> None:
        _require(self.sigma0_m >= 0 and self.k_per_m >= 0, "sigma0_m, k_per_m >= 0", self)
        _require(self.edge_jump_m > 0, "edge_jump_m > 0", self.edge_jump_m)
        _require(0 <= self.edge_width_px <= 10, "edge_width_px in 0..10", self.edge_width_px)
        for p in (self.edge_dropout_probability, self.random_dropout_probability):
            _require(0.0 <= p <= 1.0, "dropout probabilities in [0, 1]", p)
        _require(0.0 <= self.quantum_m <= 0.01, "quantum_m in [0, 0.01]", self.quantum_m)
        _require(
            0.0 <= self.disparity_step_per_m <= 0.05,
            "disparity_step_per_m in [0, 0.05]",
            self.disparity_step_per_m,
        )
        for p in (
            self.flying_pixel_probability,
            self.dark_dropout_probability,
            self.shiny_dropout_probability,
        ):
            _require(0.0 <= p <= 1.0, "flying/dark/shiny probabilities in [0, 1]", p)
        _require(
            0 <= self.dark_gray <= self.shiny_gray <= 255,
            "0 <= dark_gray <= shiny_gray <= 255",
            self,
        )

    def sigma_m(self, z_m: np.ndarray | float) -> np.ndarray | float:
        """Axial noise standard deviation [m] at ideal depth ``z_m`` [m]."""
        return self.sigma0_m + self.k_per_m * np.square(z_m)

    def rng(self) -> np.random.Generator:
        """A fresh generator seeded with ``seed``."""
        return np.random.default_rng(self.seed)


#: Kinect (v1)-like noise: sigma ~ 1.2 mm + 1.9e-3 /m * z^2 (Nguyen, Izadi & Lovell, 3DIMPVT
#: 2012, axial noise fit), a wider shadow at edges (the projector-camera baseline is 75 mm).
KINECT_NOISE = DepthNoise(
    sigma0_m=0.0012, k_per_m=0.0019, edge_width_px=2, edge_dropout_probability=0.7
)
#: RealSense D435-like noise (the `DepthNoise` defaults).
D435_NOISE = DepthNoise()
#: Disparity steps: D435 1/32 px at f = 385 px, b = 50 mm; Kinect v1 1/8 px at f = 580 px,
#: b = 75 mm (q = step / (f b)): 1.6 mm and 2.9 mm depth steps at 1 m.
D435_DISPARITY_STEP_PER_M = (1 / 32) / (385 * 0.050)
KINECT_DISPARITY_STEP_PER_M = (1 / 8) / (580 * 0.075)
#: No noise at all (ideal depth, no dropouts, no rounding): for tests of geometry.
NO_NOISE = DepthNoise(
    sigma0_m=0.0,
    k_per_m=0.0,
    edge_dropout_probability=0.0,
    random_dropout_probability=0.0,
    quantum_m=0.0,
)


@dataclass(frozen=True)
class CameraFaults:
    """Faults the simulator's camera driver injects, as data (all off by default).

    drop_probability: each frame is lost with this probability (the driver reports it and waits
      for the next one). extra_noise_m: additional white depth noise, standard deviation [m], on
      every valid pixel. occluder_px: (u0, v0, u1, v1) pixel rectangle, u1/v1 exclusive, covered
      by something right in front of the lens: ``occluder_color`` and no depth return.
      latency_s: frames are delivered this long after capture (the stamp stays the capture time).
    """

    drop_probability: float = 0.0
    extra_noise_m: float = 0.0
    occluder_px: tuple[int, int, int, int] | None = None
    occluder_color: tuple[int, int, int] = (120, 120, 120)
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        _require(0.0 <= self.drop_probability <= 1.0, "drop_probability in [0, 1]", self)
        _require(0.0 <= self.extra_noise_m <= 1.0, "extra_noise_m in [0, 1] m", self)
        _require(0.0 <= self.latency_s <= 10.0, "latency_s in [0, 10] s", self.latency_s)
        if self.occluder_px is not None:
            u0, v0, u1, v1 = self.occluder_px
            _require(
                0 <= u0 < u1 and 0 <= v0 < v1,
                "occluder_px (u0, v0, u1, v1), u0<u1, v0<v1",
                self.occluder_px,
            )
        _require(
            all(0 <= c <= 255 for c in self.occluder_color),
            "occluder_color RGB 0..255",
            self.occluder_color,
        )

    @property
    def latency_ns(self) -> int:
        """``latency_s`` in nanoseconds."""
        return int(round(self.latency_s * 1e9))


@dataclass(frozen=True, eq=False)
class CameraModel:
    """A simulated RGB-D camera.

    name: "wrist" or "head" (any string; it becomes the frame id). intrinsics: pinhole model of
    the aligned color and depth images [px]. T_world_camera: (4, 4) pose of the optical frame in
    ``world`` (x right, y down, z forward: OpenCV). min_depth_m / max_depth_m: range of valid
    returns [m]; outside it the sensor reports 0. rate_hz: frame rate.
    """

    name: str
    intrinsics: Intrinsics
    T_world_camera: np.ndarray
    min_depth_m: float
    max_depth_m: float
    noise: DepthNoise = field(default_factory=DepthNoise)
    faults: CameraFaults = field(default_factory=CameraFaults)
    rate_hz: float = 30.0

    def __post_init__(self) -> None:
        k = self.intrinsics
        _require(0 < k.width <= 4096 and 0 < k.height <= 4096, "image size 1..4096 px", k)
        _require(k.fx > 0 and k.fy > 0, "fx, fy > 0", k)
        T = np.array(self.T_world_camera, dtype=float)  # a private, read-only copy: renderers
        T.flags.writeable = False  # cache per camera, so a pose change is a new CameraModel
        _require(
            T.shape == (4, 4) and np.all(np.isfinite(T)), "T_world_camera finite (4, 4)", T.shape
        )
        R = T[:3, :3]
        _require(
            np.allclose(R.T @ R, np.eye(3), atol=1e-6)
            and np.linalg.det(R) > 0
            and np.allclose(T[3], [0, 0, 0, 1]),
            "T_world_camera a rigid transform",
            T,
        )
        object.__setattr__(self, "T_world_camera", T)
        _require(
            0 < self.min_depth_m < self.max_depth_m,
            "0 < min_depth_m < max_depth_m",
            (self.min_depth_m, self.max_depth_m),
        )
        _require(0 < self.rate_hz <= 1000, "rate_hz in (0, 1000]", self.rate_hz)

    @property
    def frame_id(self) -> str:
        """The optical frame's name, e.g. ``wrist_camera``."""
        return f"{self.name}_camera"

    def project(self, p_world_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) [px] and depths (N,) [m] of world points (N, 3)."""
        p = np.atleast_2d(np.asarray(p_world_m, dtype=float))
        T_camera_world = np.linalg.inv(self.T_world_camera)
        pc = p @ T_camera_world[:3, :3].T + T_camera_world[:3, 3]
        k = self.intrinsics
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([k.fx * pc[:, 0] / z + k.cx, k.fy * pc[:, 1] / z + k.cy], axis=1)
        return uv, z

    def deproject(self, u: np.ndarray, v: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """World points (N, 3) of pixels (u, v) [px] at depths along the optical axis [m]."""
        k = self.intrinsics
        z = np.asarray(depth_m, dtype=float)
        pc = np.stack([(np.asarray(u) - k.cx) / k.fx * z, (np.asarray(v) - k.cy) / k.fy * z, z], -1)
        return pc @ self.T_world_camera[:3, :3].T + self.T_world_camera[:3, 3]


def look_at(eye_m, target_m, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) T_world_camera of an optical frame at ``eye_m`` whose z axis points at ``target_m``,
    with image "up" (-y) as close to ``up`` as possible (x right = z_forward x up)."""
    eye, target = np.asarray(eye_m, dtype=float), np.asarray(target_m, dtype=float)
    z = target - eye
    _require(np.linalg.norm(z) > 1e-6, "eye_m != target_m", (eye_m, target_m))
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))
    _require(np.linalg.norm(x) > 1e-6, "viewing direction not parallel to up", (z, up))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


#: Eye-in-hand (``[sim.wrist] mount = "end_effector"``): the D435 on the hand, in the
#: ``end_effector`` frame (origin at the jaws' centre, approach +z, fingers closing along y):
#: 22 cm back along the approach and 9 cm to the side (on the last link), looking at a point
#: 20 cm ahead of the jaws along x, image up = -z. Held, the cable's stretch from the jaws to
#: its plug (the grasp pose points x at the plug) is in view beyond the D435's 0.2 m minimum
#: range, with a finger in a corner; the hand's own capsules are beside the camera.
HAND_EYE_M = (0.0, -0.09, -0.22)
HAND_TARGET_M = (0.2, 0.0, 0.03)
HAND_UP = (0.0, 0.0, -1.0)
#: The arm's observation pose for that camera [rad]: the camera 0.9 m above the arm's base,
#: 5 cm in front of it, looking down at (0, -0.45, 0.30): the sockets' region and the cable's
#: first 50 cm in view for every scenario (checked over seeds in ``tests/sim/test_drivers.py``),
#: the arm clear of the head camera's view of the sockets. Found with ``sim.reach.solve_ik``.
HAND_OBSERVE_RAD = (4.3100, 2.5620, 1.9730, 5.0680, 2.1550, 2.3610)

WRIST_EYE_M = (-0.60, 0.10, 0.80)
WRIST_TARGET_M = (0.0, -0.35, 0.25)
HEAD_EYE_M = (-0.25, 0.35, 1.05)
HEAD_TARGET_M = (0.0, -0.60, 0.38)


def wrist_camera(
    T_world_camera: np.ndarray | None = None,
    noise: DepthNoise = D435_NOISE,
    faults: CameraFaults | None = None,
) -> CameraModel:
    """The D435-like camera that models the cable: 640x480, fx = fy = 615 px (the D435's color
    imager at 640x480; depth is aligned to it), principal point at the image centre, 30 Hz,
    range 0.2-3.0 m (D435 minimum distance at this resolution ~0.2 m). Default pose:
    `look_at(WRIST_EYE_M, WRIST_TARGET_M)`."""
    T = look_at(WRIST_EYE_M, WRIST_TARGET_M) if T_world_camera is None else T_world_camera
    return CameraModel(
        name="wrist",
        intrinsics=Intrinsics(width=640, height=480, fx=615.0, fy=615.0, cx=319.5, cy=239.5),
        T_world_camera=T,
        min_depth_m=0.2,
        max_depth_m=3.0,
        noise=noise,
        faults=faults or CameraFaults(),
        rate_hz=30.0,
    )


def head_camera(
    T_world_camera: np.ndarray | None = None,
    noise: DepthNoise = KINECT_NOISE,
    faults: CameraFaults | None = None,
) -> CameraModel:
    """The Kinect-like camera that finds the target socket: 640x480, fx = fy = 525 px (the
    Kinect v1's usual calibration), 30 Hz, range 0.5-4.0 m (Kinect v1 near limit ~0.5 m in near
    mode, ~4 m far). Default pose: `look_at(HEAD_EYE_M, HEAD_TARGET_M)`."""
    T = look_at(HEAD_EYE_M, HEAD_TARGET_M) if T_world_camera is None else T_world_camera
    return CameraModel(
        name="head",
        intrinsics=Intrinsics(width=640, height=480, fx=525.0, fy=525.0, cx=319.5, cy=239.5),
        T_world_camera=T,
        min_depth_m=0.5,
        max_depth_m=4.0,
        noise=noise,
        faults=faults or CameraFaults(),
        rate_hz=30.0,
    )
