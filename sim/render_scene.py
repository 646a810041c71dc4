"""What the renderer draws: the static wall with its sockets (and an optional floor), and the
moving capsules (cable segments, plug, arm links, fingers).

Geometry is in ``world`` (z up). The wall is the plane y = ``wall_y`` facing +y (towards the
robot). A socket is a light disc of radius ``face_radius_m`` whose front face is the plane
y = ``center_m[1]``; its body, a short cylinder along y, reaches ``protrusion_m`` back from the
face (so with ``center_m[1] = wall_y + protrusion_m`` it stands proud of the wall by
``protrusion_m``). At its centre a dark round hole of ``hole_radius_m`` is a bore of depth
``hole_depth_m`` behind the face, with a dark bottom. A capsule is the set of points within
``radius`` of the segment p0-p1.

The static part (wall, sockets, floor) is cached per camera by the renderer: build a new
`SceneGeometry` every frame freely, only `static_key()` decides when the cache is rebuilt.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.render_dressing import Dressing


class SceneGeometryError(ValueError):
    """Scene geometry the renderer cannot draw; the message says what was expected."""


@dataclass(frozen=True)
class SocketGeometry:
    """A round wall socket (see the module docstring). Lengths in metres."""

    center_m: np.ndarray
    face_radius_m: float = 0.035
    hole_radius_m: float = 0.008
    hole_depth_m: float = 0.02
    protrusion_m: float = 0.01

    def __post_init__(self) -> None:
        c = np.asarray(self.center_m, dtype=float).reshape(-1)
        _require(c.shape == (3,) and np.all(np.isfinite(c)), "center_m finite (3,)", c)
        object.__setattr__(self, "center_m", c)
        _require(
            0 < self.hole_radius_m < self.face_radius_m <= 0.5,
            "0 < hole_radius_m < face_radius_m <= 0.5",
            (self.hole_radius_m, self.face_radius_m),
        )
        _require(0 <= self.hole_depth_m <= 0.2, "hole_depth_m in [0, 0.2]", self.hole_depth_m)
        _require(0 <= self.protrusion_m <= 0.2, "protrusion_m in [0, 0.2]", self.protrusion_m)

    def key(self) -> tuple:
        return (
            tuple(self.center_m.tolist()),
            self.face_radius_m,
            self.hole_radius_m,
            self.hole_depth_m,
            self.protrusion_m,
        )


@dataclass(frozen=True, eq=False)
class SceneGeometry:
    """Everything the cameras can see at one instant.

    capsules_p0, capsules_p1: (M, 3) segment end points [m]; capsules_radius_m: (M,);
    capsules_color: (M, 3) uint8 RGB (cable and plug black-ish, gripper and last links dark).
    M may be 0. Colors of the static surfaces are RGB uint8 triples. ``dressing``: the clutter
    and light of a cluttered room (`sim.render_dressing`; None = the clean scene), with
    ``capsules_gloss`` (M,) in [0, 1] the capsules' specular sheen (None = matte).
    """

    wall_y: float
    sockets: list[SocketGeometry]
    capsules_p0: np.ndarray
    capsules_p1: np.ndarray
    capsules_radius_m: np.ndarray
    capsules_color: np.ndarray
    floor_z: float | None = None
    wall_color: tuple[int, int, int] = (215, 212, 205)
    socket_face_color: tuple[int, int, int] = (235, 235, 228)
    hole_color: tuple[int, int, int] = (25, 22, 20)
    floor_color: tuple[int, int, int] = (150, 140, 125)
    capsules_gloss: np.ndarray | None = None
    dressing: Dressing | None = None
    socket_keys: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p0 = np.asarray(self.capsules_p0, dtype=float).reshape(-1, 3)
        p1 = np.asarray(self.capsules_p1, dtype=float).reshape(-1, 3)
        r = np.asarray(self.capsules_radius_m, dtype=float).reshape(-1)
        col = np.asarray(self.capsules_color).reshape(-1, 3)
        m = len(p0)
        _require(
            p1.shape == (m, 3) and r.shape == (m,) and col.shape == (m, 3),
            f"{m} capsules: p1 ({m}, 3), radius ({m},), color ({m}, 3)",
            (p1.shape, r.shape, col.shape),
        )
        _require(
            bool(np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))),
            "finite capsule end points",
            "NaN/inf",
        )
        _require(bool(np.all((r > 0) & (r < 1.0))), "capsule radii in (0, 1) m", r)
        _require(bool(np.all((col >= 0) & (col <= 255))), "capsule colors 0..255", col)
        if self.capsules_gloss is not None:
            g = np.asarray(self.capsules_gloss, dtype=float).reshape(-1)
            _require(
                g.shape == (m,) and bool(np.all((g >= 0) & (g <= 1))),
                f"capsules_gloss ({m},) in [0, 1]",
                g,
            )
            object.__setattr__(self, "capsules_gloss", g)
        _require(np.isfinite(self.wall_y), "finite wall_y", self.wall_y)
        _require(
            self.floor_z is None or np.isfinite(self.floor_z),
            "finite floor_z or None",
            self.floor_z,
        )
        for name, v in (
            ("capsules_p0", p0),
            ("capsules_p1", p1),
            ("capsules_radius_m", r),
            ("capsules_color", col.astype(np.uint8)),
        ):
            object.__setattr__(self, name, v)
        object.__setattr__(self, "socket_keys", tuple(s.key() for s in self.sockets))

    def static_key(self) -> tuple:
        """What the cached static image depends on (everything but the capsules)."""
        return (
            float(self.wall_y),
            self.socket_keys,
            self.floor_z,
            self.wall_color,
            self.socket_face_color,
            self.hole_color,
            self.floor_color,
            None if self.dressing is None else self.dressing.key(),
        )


def _require(ok: bool | np.bool_, expected: str, got: object) -> None:
    if not ok:
        raise SceneGeometryError(f"expected {expected}, got {got!r}")
