"""Telling the plug from the cable in the cable's point cloud.

Rule (the plug is rigid, thicker than the cable, and at the cable's end nearest the wall, which
is the end with the smallest world y: the cable runs from the wall towards the robot):

1. the end: the point with the smallest y; the plug's axis a: the principal direction of the
   points within ``plug_length_m`` (in y) of it, oriented out of the cable (towards that end);
2. the plug: the points within ``plug_length_m`` of the extreme along a, i.e. (p − p_end)·a ≥ −L;
3. it is identified only when its width, the RMS distance of its points to their principal
   line, is at least ``plug_width_ratio`` times that of the cable segment of the same length
   next to it (an end cut off by the pass-through box is just cable); ratio 0 accepts always.

The plug's position is its tip: the point on its axis line (through its points' centroid) at
the extreme along a.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.perception.config import CableConfig

MIN_SEGMENT_POINTS = 10


@dataclass(frozen=True)
class PlugEstimate:
    """tip_m: the plug's tip end (world); direction: its axis pointing out of the cable (unit);
    width_ratio: plug width / cable width; point_count: points removed as the plug."""

    tip_m: np.ndarray
    direction: np.ndarray
    width_ratio: float
    point_count: int


def principal_axis(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centroid, unit principal direction, and the RMS distance of the points to that line."""
    c = p.mean(axis=0)
    q = p - c
    evals, evecs = np.linalg.eigh(q.T @ q / len(p))  # ascending
    return c, evecs[:, 2], float(np.sqrt(max(evals[0] + evals[1], 0.0)))


def split_plug(points_m: np.ndarray, cfg: CableConfig) -> tuple[np.ndarray, PlugEstimate | None]:
    """(cable points, plug) by the module's rule; the plug is None when not identified (then every
    point is returned as cable)."""
    L = cfg.plug_length_m
    if L <= 0 or len(points_m) < 3 * MIN_SEGMENT_POINTS:
        return points_m, None
    p = points_m.astype(np.float64)
    end = p[np.argmin(p[:, 1])]
    near = p[p[:, 1] <= end[1] + L]
    if len(near) < MIN_SEGMENT_POINTS:
        return points_m, None
    _, a, _ = principal_axis(near)
    if a @ (end - near.mean(axis=0)) < 0:
        a = -a
    s = p @ a
    s_end = s.max()
    is_plug = s >= s_end - L
    nxt = p[(s < s_end - L) & (s >= s_end - 2 * L)]
    if is_plug.sum() < MIN_SEGMENT_POINTS:
        return points_m, None
    c, a_plug, w_plug = principal_axis(p[is_plug])
    a_plug = a_plug if a_plug @ a >= 0 else -a_plug
    ratio = np.inf
    if len(nxt) >= MIN_SEGMENT_POINTS:
        ratio = w_plug / max(principal_axis(nxt)[2], 1e-6)
    elif cfg.plug_width_ratio > 0:
        return points_m, None
    if ratio < cfg.plug_width_ratio:
        return points_m, None
    tip = c + a_plug * float(((p[is_plug] - c) @ a_plug).max())
    plug = PlugEstimate(tip, a_plug, float(ratio), int(is_plug.sum()))
    return points_m[~is_plug], plug
