"""While the gripper holds the cable: which points of the cable's cloud are the held stretch.

The held stretch is one body attached to the jaws: the grasp pose puts the end effector's x
axis along the cable towards the tip, so the cable leaves the jaws along x and goes on to the
plug without a gap in space. What the image stages take for the cable is not always that: where
the held cable crosses a dark object in the image (a cabinet or a box behind it, a second
cable), the detector's corridor and the depth-edge cut keep the object's pixels beside the
cable's, and their points lie tens of centimetres behind it. Those points end the cloud
elsewhere (the plug's end is then looked for among them) and the held plug is lost. Rule:

1. seeds: the points ahead of the jaws along x (0 <= s <= ``SEED_AHEAD_M``, the longest grasp
   distance plus the plug) inside a cone around the x axis, ``SEED_RADIUS_M`` + ``SEED_SLOPE`` s
   from it (the cable passes through the jaws along x and bends away from it slowly: a stiff
   cable's held stretch stays within a few centimetres). Not only the first centimetres: a
   held cable in front of a dark object of its own shade has no contrast there, and its
   visible part begins farther on;
2. the held stretch: the points in front of the jaws (s >= 0: the cable behind the hand runs
   to its anchor) connected to ``SEED_MIN_POINTS`` seeds or more in space (a few stray points
   in the cone do not make a body the held stretch), on a grid of ``VOXEL_M`` cubes
   (two points are connected when their cubes touch, faces, edges or corners, or through a chain
   of such cubes: points less than ``VOXEL_M`` apart always are, points more than
   2 sqrt(3) ``VOXEL_M`` apart never). A depth return lost here and there does not cut the
   cable; a dark object behind it is not attached to it.

The plug's end of the held stretch is the one farthest from the jaws (``cable_plug``).
"""

from __future__ import annotations

import numpy as np

from service.perception.voxel_kernels import voxel_labels

SEED_AHEAD_M = 0.45
SEED_RADIUS_M = 0.02
SEED_SLOPE = 0.3
SEED_MIN_POINTS = 10
VOXEL_M = 0.01


def seeds(p_m: np.ndarray, T_world_jaws: np.ndarray) -> np.ndarray:
    """bool (N,): the points of ``p_m`` (3, N) world along the jaws' x axis (rule 1)."""
    o, x = T_world_jaws[:3, 3], T_world_jaws[:3, 0]
    q = p_m - o[:, None]
    s = x @ q
    lateral2 = np.einsum("ij,ij->j", q, q) - s * s
    return (s >= 0.0) & (s <= SEED_AHEAD_M) & (lateral2 <= (SEED_RADIUS_M + SEED_SLOPE * s) ** 2)


def voxel_components(p_m: np.ndarray, voxel_m: float = VOXEL_M) -> np.ndarray:
    """int (N,): the label of each point of ``p_m`` (3, N): points whose cubes of side
    ``voxel_m`` touch, directly or through other occupied cubes, share a label (rule 2).

    Only the occupied cubes are looked at (a few hundred: no grid of the whole box;
    ``voxel_kernels``)."""
    return voxel_labels(np.ascontiguousarray(p_m, dtype=np.float64), float(voxel_m))


def held_stretch(p_m: np.ndarray, T_world_jaws: np.ndarray) -> np.ndarray:
    """The indices (sorted) of the points of ``p_m`` (3, N) world that are the held stretch
    (module docstring); empty when no point leaves the jaws."""
    if p_m.shape[1] == 0:
        return np.zeros(0, np.int64)
    T = np.asarray(T_world_jaws, dtype=np.float64)
    ahead = np.flatnonzero(T[:3, 0] @ (p_m - T[:3, 3:4]) >= 0.0)
    q = p_m.take(ahead, axis=1)
    seed = seeds(q, T)
    if np.count_nonzero(seed) < SEED_MIN_POINTS:
        return np.zeros(0, np.int64)
    label = voxel_components(q)
    attached = np.bincount(label[seed], minlength=label.max() + 1) >= SEED_MIN_POINTS
    return ahead[attached[label]]
