"""The wall sockets and their magnets: where a plug seats, when it comes out, when it is captured.

A socket is a round face on the wall (the plane y = ``wall_y``, facing +y) whose front face, the
plane y = ``wall_y + protrusion_m``, stands proud of the wall; its axis is the wall normal +y
(out of the wall, towards the robot). The plug's tip seats at the face centre, the plug's axis
along the socket's axis (the rod's tangent at the tip node, pointing away from the tip, is then
+y: the plug body sticks out of the wall towards the robot).

Magnets (the paper's neodymium discs glued to plug and socket, DRC rules):

- Hold: a seated plug is clamped at the socket pose; it comes out only when the rod pulls it out
  along the axis by more than ``magnet_force_n`` (default 8 N: two DIYMAG HLMAG03 discs, rated
  ~1 kgf each in contact, derated for the plastic between them). The pull is the component along
  +axis of the force the rod exerts on the socket, i.e. minus the clamp's reaction on the rod.
- Capture: a free plug whose tip comes within ``capture_radius_m`` (12 mm) of the socket's axis,
  at most ``capture_distance_m`` (1 cm) in front of the face (down to 3 mm behind it, the wall's
  compliance), with its insertion direction (the tip frame's x, minus the rod's tip tangent)
  within ``capture_angle_rad`` (8°) of the axis pointing into the wall, is pulled in and seated.
  12 mm: neodymium disc magnets pull a plug in from about a centimetre off the axis, which is
  what lets the paper stop its alignment at 0.01 m (a tolerance tighter than the stop threshold
  would make the paper's own method fail by construction). Outside that, the tip meets the face
  or the wall and the arm stalls (see ``sim.world``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from schemas.geometry import frame_from_x_axis
from sim.render_scene import SocketGeometry

#: The socket axis: the wall normal, out of the wall (+y).
AXIS = np.array([0.0, 1.0, 0.0])
#: How far behind the face the tip may be (rod and wall compliance) and still be captured [m].
CAPTURE_BEHIND_M = 0.003


@dataclass(frozen=True)
class Socket:
    """One socket. ``face_center_m``: centre of the front face in ``world`` [m] (the plug tip's
    seat and the origin of its ``target_socket`` frame). Geometry as the renderer draws it:
    ``face_radius_m`` 3.5 cm (a 7905K35-like receptacle face), ``hole_radius_m`` 8 mm,
    ``hole_depth_m`` 2 cm, ``protrusion_m`` 1 cm proud of the wall."""

    name: str
    face_center_m: np.ndarray
    face_radius_m: float = 0.035
    hole_radius_m: float = 0.008
    hole_depth_m: float = 0.02
    protrusion_m: float = 0.01
    magnet_force_n: float = 8.0
    capture_radius_m: float = 0.012
    capture_angle_rad: float = math.radians(8.0)
    capture_distance_m: float = 0.01
    _T: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        c = np.asarray(self.face_center_m, dtype=float).reshape(-1)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"socket {self.name}: expected a finite (3,) face centre, got {c!r}")
        if not (
            self.magnet_force_n > 0
            and self.capture_radius_m > 0
            and self.capture_distance_m > 0
            and 0 < self.capture_angle_rad < math.pi / 2
        ):
            raise ValueError(
                f"socket {self.name}: expected positive magnet force and capture "
                f"tolerances (angle < 90°), got {self!r}"
            )
        object.__setattr__(self, "face_center_m", c)
        object.__setattr__(self, "_T", frame_from_x_axis(AXIS, c))

    @property
    def wall_y(self) -> float:
        """The wall plane this socket sits on [m]."""
        return float(self.face_center_m[1] - self.protrusion_m)

    def T_world_socket(self) -> np.ndarray:
        """(4, 4) the ``target_socket`` frame: origin at the face centre, x = +y (out of the wall),
        y horizontal, z up (ARCHITECTURE.md, roll rule of ``frame_from_x_axis``)."""
        return self._T.copy()

    def geometry(self) -> SocketGeometry:
        """What the renderer draws."""
        return SocketGeometry(
            center_m=self.face_center_m.copy(),
            face_radius_m=self.face_radius_m,
            hole_radius_m=self.hole_radius_m,
            hole_depth_m=self.hole_depth_m,
            protrusion_m=self.protrusion_m,
        )

    def captures(self, tip_m: np.ndarray, insert_dir: np.ndarray) -> bool:
        """True when a free plug with its tip at ``tip_m`` and insertion direction ``insert_dir``
        (unit, from the cable towards the tip) is within the capture tolerance (module
        docstring)."""
        rel = np.asarray(tip_m, dtype=float) - self.face_center_m
        axial_m = float(rel @ AXIS)
        radial_m = float(np.linalg.norm(rel - axial_m * AXIS))
        cos_angle = float(-(np.asarray(insert_dir, dtype=float) @ AXIS))
        return (
            -CAPTURE_BEHIND_M <= axial_m <= self.capture_distance_m
            and radial_m <= self.capture_radius_m
            and cos_angle >= math.cos(self.capture_angle_rad)
        )

    def away(self, tip_m: np.ndarray) -> bool:
        """True when a tip is clearly out of the capture zone (twice the capture distance in
        front of the face, or twice the capture radius off the axis): a plug just pulled out is
        captured again only after it has been away (hysteresis)."""
        rel = np.asarray(tip_m, dtype=float) - self.face_center_m
        axial_m = float(rel @ AXIS)
        radial_m = float(np.linalg.norm(rel - axial_m * AXIS))
        return axial_m > 2 * self.capture_distance_m or radial_m > 2 * self.capture_radius_m

    def pull_n(self, clamp_force_on_rod_n: np.ndarray) -> float:
        """The pull [N] out of the socket along its axis, from the force the socket's clamp exerts
        on the rod (the rod pulls the socket with the opposite force)."""
        return float(-(np.asarray(clamp_force_on_rod_n, dtype=float) @ AXIS))

    def releases(self, clamp_force_on_rod_n: np.ndarray) -> bool:
        """True when the pull exceeds the magnets' hold."""
        return self.pull_n(clamp_force_on_rod_n) > self.magnet_force_n

    def stop_y(self, point_m: np.ndarray) -> float:
        """The y below which a free plug tip at ``point_m`` would be inside solid matter: the
        face plane within the face radius, else the wall plane."""
        rel = np.asarray(point_m, dtype=float) - self.face_center_m
        if rel[0] ** 2 + rel[2] ** 2 <= self.face_radius_m**2:
            return float(self.face_center_m[1])
        return self.wall_y
