"""What the cameras see of the world: wall, sockets and capsules for cable, plug, arm and fingers.

Capsules (all in ``world``):

- cable: one per rod segment 1..n-2, the cable's radius and colour (the profile's, near-black
  ``CABLE_COLOR`` for the presets);
- plug: rod segment 0 (tip to plug end), the plug's radius and colour (the profile's
  ``plug_rgb``: black for the presets, a light cable's own colour); when the plug is
  thinner than the socket hole plus 2 mm, a short face plate (``PLATE_LENGTH_M``) of that radius at
  the tip, so that a seated plug covers the hole as a real plug's face does;
- arm: the link origins of ``ArmModel.link_origins_m`` joined in order (base, link_1 ... link_6)
  with ``LINK_RADII_M``, then the hand from link_6 to the palm (7 cm behind the jaws' centre along
  the approach axis), dark grey ``LINK_COLOR``;
- fingers: three capsules from the palm to just past the jaws' centre (``sim.gripper``), at the
  current closure, ``FINGER_COLOR``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from service.kinematics.jaco import LINK_RADII_M
from sim.arm import KinematicArm
from sim.cable import CableProfile
from sim.gripper import FINGER_RADIUS_M, FINGER_Z_M, Gripper
from sim.render_dressing import Dressing
from sim.render_scene import SceneGeometry
from sim.rod import Rod
from sim.sockets import Socket


class SceneSource(Protocol):
    """What the scene is built from (a :class:`sim.world.World`): the rod and its profile, the
    sockets on the wall, the arm, its end-effector pose and the gripper, the cluttered scene's
    dressing (None in a clean scene)."""

    rod: Rod
    profile: CableProfile
    sockets: dict[str, Socket]
    arm: KinematicArm
    gripper: Gripper
    T_world_ee: np.ndarray
    wall_y_m: float
    dressing: Dressing | None


CABLE_COLOR = (22, 22, 24)
LINK_COLOR = (48, 48, 54)
FINGER_COLOR = (38, 38, 42)
PLATE_LENGTH_M = 0.006
#: Specular sheen of the capsules in a cluttered (lamp-lit) scene: PVC jacket, moulded plug,
#: the arm's painted links.
CABLE_GLOSS, PLUG_GLOSS, LINK_GLOSS = 0.35, 0.6, 0.3


def build_scene(world: SceneSource) -> SceneGeometry:
    """A snapshot (fresh arrays) of the world's visible geometry (with the world's dressing,
    ``world.dressing``, in a cluttered scene)."""
    p0, p1, r, col, gloss = [], [], [], [], []

    def add(a: np.ndarray, b: np.ndarray, radius, color, sheen: float) -> None:
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        p0.append(a)
        p1.append(b)
        r.append(np.broadcast_to(np.asarray(radius, dtype=float), (len(a),)))
        col.append(np.broadcast_to(np.asarray(color, dtype=np.uint8), (len(a), 3)))
        gloss.append(np.full(len(a), sheen))

    X = world.rod.positions_m
    radii = world.rod.radii_m
    cable_color, plug_color = world.profile.color_rgb, world.profile.plug_rgb
    add(X[1:-1], X[2:], radii[1:], cable_color, CABLE_GLOSS)
    add(X[0], X[1], radii[0], plug_color, PLUG_GLOSS)
    hole_r = max(s.hole_radius_m for s in world.sockets.values())
    if radii[0] < hole_r + 0.002:
        axis = world.rod.tip_axis
        add(X[0], X[0] - PLATE_LENGTH_M * axis, hole_r + 0.002, plug_color, PLUG_GLOSS)
    T = world.T_world_ee
    R, p = T[:3, :3], T[:3, 3]
    links = world.arm.model.link_origins_m(world.arm.q_rad)
    palm = p + R[:, 2] * FINGER_Z_M[0]
    add(links[:6], links[1:7], LINK_RADII_M[:6], LINK_COLOR, LINK_GLOSS)
    add(links[6], palm, LINK_RADII_M[6], LINK_COLOR, LINK_GLOSS)
    f0, f1 = world.gripper.finger_capsules_ee()
    add(f0 @ R.T + p, f1 @ R.T + p, FINGER_RADIUS_M, FINGER_COLOR, LINK_GLOSS)
    dressing = world.dressing
    return SceneGeometry(
        wall_y=world.wall_y_m,
        sockets=[s.geometry() for s in world.sockets.values()],
        capsules_p0=np.concatenate(p0),
        capsules_p1=np.concatenate(p1),
        capsules_radius_m=np.concatenate(r),
        capsules_color=np.concatenate(col),
        capsules_gloss=None if dressing is None else np.concatenate(gloss),
        dressing=dressing,
    )
