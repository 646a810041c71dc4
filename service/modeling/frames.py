"""The ``cable_tip`` and ``cable`` frames and the end effector's grasp pose (paper III-D).

All frames are (4, 4) transforms in world. Roll rule (ARCHITECTURE.md): a frame built from one
axis takes y horizontal, y = normalize(z_world × x), z = x × y (``frame_from_x_axis``); the paper
sets the round plug's roll to 0, this is our definition of that 0.
"""

from __future__ import annotations

import math

import numpy as np

from schemas.geometry import frame_from_x_axis


def tip_frame(p1_m: np.ndarray, out_direction: np.ndarray, plug_length_m: float) -> np.ndarray:
    """T_world_tip: the ``cable_tip`` frame.

    The plug is rigid and perception removed its points, so the last cable point p1 is where the
    plug begins: the origin is p1 moved ``plug_length_m`` along the tangent, to the plug's tip.
    x is the tangent at p1 pointing out of the cable (from p2 towards p1, towards the wall: the
    way the plug moves when it is inserted).
    """
    d = np.asarray(out_direction, dtype=float).reshape(3).tolist()  # plain floats: 3-vectors
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    x = [d[0] / n, d[1] / n, d[2] / n]
    p = np.asarray(p1_m, dtype=float).reshape(3).tolist()
    return frame_from_x_axis(x, [p[k] + plug_length_m * x[k] for k in range(3)])


def cable_frame(p_m: np.ndarray, tip_direction: np.ndarray) -> np.ndarray:
    """T_world_grasp: the ``cable`` frame at a sample, x along the tangent towards the tip."""
    return frame_from_x_axis(tip_direction, p_m)


def ee_grasp_frame(p_m: np.ndarray, tip_direction: np.ndarray) -> np.ndarray:
    """T_world_ee_grasp: the end effector's pose to grasp the cable at ``p_m``.

    Origin at the grasp point (the jaws' center), x = the cable's tangent towards the tip,
    z = the approach: world down made perpendicular to x (the hand comes from above), y = z × x.
    The fingers close along the end effector's y, so across the cable. When the tangent is
    vertical (no "down" across it), the hand approaches from the robot's side instead: z along
    world -y (towards the wall), made perpendicular to x. (Plain floats: numpy's per-call
    overhead dominates on 3-vectors.)
    """
    x0, x1, x2 = np.asarray(tip_direction, dtype=float).reshape(3).tolist()
    n = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 / n, x1 / n, x2 / n
    z0, z1, z2 = x2 * x0, x2 * x1, -1.0 + x2 * x2  # down - (down·x) x
    if math.sqrt(z0 * z0 + z1 * z1 + z2 * z2) < 1e-6:
        z0, z1, z2 = x1 * x0, -1.0 + x1 * x1, x1 * x2  # from the robot towards the wall
    n = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    z0, z1, z2 = z0 / n, z1 / n, z2 / n
    p = np.asarray(p_m, dtype=float).reshape(3).tolist()
    return np.array(
        [
            [x0, z1 * x2 - z2 * x1, z0, p[0]],
            [x1, z2 * x0 - z0 * x2, z1, p[1]],
            [x2, z0 * x1 - z1 * x0, z2, p[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )  # y = z × x
