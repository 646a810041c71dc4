"""Straight Cartesian lines of the end effector with its orientation held.

The path is p(s) = p₀ + s·d (d a unit direction in world, 0 ≤ s ≤ L) and the speed profile is
trapezoidal: s̈ = ±a_max up to the cruise speed v (a triangle when L is too short to reach v).
The unplug pull runs along world y, the insertion along the ``cable_tip`` x (``LineConfig``
documents the speeds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LineSample:
    """Arc position s [m], speed ṡ [m/s] at one time."""

    s_m: float
    speed_mps: float


class LineProfile:
    """Trapezoidal s(t) over distance ``distance_m`` at ``speed_mps`` with ``accel_mps2``."""

    def __init__(self, distance_m: float, speed_mps: float, accel_mps2: float) -> None:
        if not (math.isfinite(distance_m) and distance_m >= 0):
            raise ValueError(f"line distance must be finite and >= 0 m, got {distance_m!r}")
        if not (math.isfinite(speed_mps) and speed_mps > 0 and accel_mps2 > 0):
            raise ValueError(
                f"line speed and acceleration must be > 0, got {speed_mps!r}, {accel_mps2!r}"
            )
        self.distance_m = distance_m
        self.accel = accel_mps2
        # cruise speed limited by a triangle profile when the line is short
        self.v = min(speed_mps, math.sqrt(distance_m * accel_mps2))
        self.t_ramp = self.v / accel_mps2 if self.v > 0 else 0.0
        d_ramp = 0.5 * accel_mps2 * self.t_ramp**2
        self.t_cruise = (distance_m - 2 * d_ramp) / self.v if self.v > 0 else 0.0
        self.duration_s = 2 * self.t_ramp + self.t_cruise

    def at(self, t_s: float) -> LineSample:
        t = min(max(t_s, 0.0), self.duration_s)
        a, v, tr, tc = self.accel, self.v, self.t_ramp, self.t_cruise
        if t < tr:
            return LineSample(0.5 * a * t * t, a * t)
        if t < tr + tc:
            return LineSample(0.5 * a * tr * tr + v * (t - tr), v)
        tau = self.duration_s - t
        return LineSample(self.distance_m - 0.5 * a * tau * tau, a * tau)


def unit_direction(direction: np.ndarray) -> np.ndarray:
    """The direction normalized; raises ValueError when it is not a finite non-zero 3-vector."""
    d = np.asarray(direction, dtype=float).reshape(-1)
    n = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
    if d.shape != (3,) or not np.isfinite(d).all() or n < 1e-9:
        raise ValueError(f"expected a finite non-zero 3-vector direction, got {direction!r}")
    return d / n
