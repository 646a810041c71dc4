"""Frames the task derives from perception: the target socket's wall plane and `pre_insert`."""

from __future__ import annotations

import numpy as np

from schemas.geometry import frame_from_x_axis


def pre_insert_frame(T_world_socket: np.ndarray, stand_off_m: float) -> np.ndarray:
    """T_world_pre: ``stand_off_m`` in front of the target socket along its x (the wall normal,
    out of the wall), with x pointing INTO the wall (the insertion direction) and y horizontal,
    so that an aligned plug has T_pre_ct = I (ARCHITECTURE.md, "Frames and conventions")."""
    n = T_world_socket[:3, 0]
    origin = T_world_socket[:3, 3] + stand_off_m * n
    return frame_from_x_axis(-n, origin)


def distance_from_wall_m(point_m: np.ndarray, T_world_socket: np.ndarray) -> float:
    """Signed distance [m] of a point in front of the socket's wall plane (positive: out)."""
    return float(np.dot(np.asarray(point_m) - T_world_socket[:3, 3], T_world_socket[:3, 0]))


def average_socket_frames(frames: list[np.ndarray]) -> np.ndarray:
    """Robust mean of several `target_socket` estimates: the median origin, the normalised mean
    normal, the roll rule again (y horizontal)."""
    origins = np.median(np.array([T[:3, 3] for T in frames]), axis=0)
    normal = np.mean(np.array([T[:3, 0] for T in frames]), axis=0)
    return frame_from_x_axis(normal / np.linalg.norm(normal), origins)
