"""Frames the task derives from perception: the target socket's wall plane and a robust mean of
socket estimates. The `pre_insert` frame is ``service.control.alignment.pre_insert_pose``."""

from __future__ import annotations

import numpy as np

from schemas.geometry import frame_from_x_axis


def distance_from_wall_m(point_m: np.ndarray, T_world_socket: np.ndarray) -> float:
    """Signed distance [m] of a point in front of the socket's wall plane (positive: out)."""
    return float(np.dot(np.asarray(point_m) - T_world_socket[:3, 3], T_world_socket[:3, 0]))


def average_socket_frames(frames: list[np.ndarray]) -> np.ndarray:
    """Robust mean of several `target_socket` estimates: the median origin, the normalised mean
    normal, the roll rule again (y horizontal)."""
    origins = np.median(np.array([T[:3, 3] for T in frames]), axis=0)
    normal = np.mean(np.array([T[:3, 0] for T in frames]), axis=0)
    return frame_from_x_axis(normal / np.linalg.norm(normal), origins)
