"""Rotation helpers shared by the schemas and the service (quaternions are x, y, z, w)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def matrix_from_quat_xyzw(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_xyzw_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a (3, 3) rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = np.array(
            [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
        )
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array(
            [s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
        )
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array(
            [(R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
        )
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array(
            [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s]
        )
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def frame_from_x_axis(x_axis: npt.ArrayLike, origin: npt.ArrayLike) -> np.ndarray:
    """(4, 4) frame with x along ``x_axis`` and roll fixed by the project's rule: y horizontal
    (y = normalize(z_world × x)), z = x × y (so z points up-ish). When x is vertical (|x·z_world|
    close to 1) y is taken as world y projected, to stay defined."""
    # In plain floats: numpy's per-call overhead (np.cross ~30 µs) dominates on 3-vectors, and
    # this runs in the modelling hot path.
    x0, x1, x2 = np.asarray(x_axis, dtype=float).reshape(3).tolist()
    n = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 / n, x1 / n, x2 / n
    y0, y1, y2 = -x1, x0, 0.0  # z_world × x
    if math.hypot(y0, y1) < 1e-6:
        y0, y1, y2 = 0.0, x2, -x1  # x × x_world
    n = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    y0, y1, y2 = y0 / n, y1 / n, y2 / n
    o0, o1, o2 = np.asarray(origin, dtype=float).reshape(3).tolist()
    return np.array(
        [
            [x0, y0, x1 * y2 - x2 * y1, o0],
            [x1, y1, x2 * y0 - x0 * y2, o1],
            [x2, y2, x0 * y1 - x1 * y0, o2],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
