"""How the simulator's truth judges a trial (the rules are listed in ``sim.harness.trials``):
the truth verdict per ``stop_after``, the false-success rule, and the true tip's errors against
the true target socket and pre_insert frames."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def truth_verdict(
    stop_after: str | None,
    plug_state: str,
    gripper_holding: bool,
    radial_m: float | None = None,
    angle_deg: float | None = None,
    capture_radius_m: float = 0.005,
    capture_angle_deg: float = 8.0,
) -> bool | None:
    """What the simulator says about the phases asked for (``sim.harness.trials``)."""
    if stop_after in (None, "insert"):
        return plug_state == "target"
    if stop_after == "grasp":
        return bool(gripper_holding)
    if stop_after == "unplug":
        return plug_state == "held"
    if stop_after == "pre_insert":
        return (
            plug_state == "held"
            and radial_m is not None
            and angle_deg is not None
            and radial_m <= capture_radius_m
            and angle_deg <= capture_angle_deg
        )
    return None


def is_false_success(success: bool, truth_success: bool | None) -> bool:
    """A success the truth contradicts (no truth: never false)."""
    return bool(success) and truth_success is False


def true_alignment_error(truth: Any, stand_off_m: float) -> tuple[float, float]:
    """(position [m], rotation [rad]) of the true `cable_tip` against the true `pre_insert`."""
    from service.control.alignment import pre_insert_pose

    T_pre = pre_insert_pose(truth.T_world_target, stand_off_m)
    T_tip = truth.T_world_plug_tip
    pos = float(np.linalg.norm(T_tip[:3, 3] - T_pre[:3, 3]))
    c = (np.trace(T_pre[:3, :3].T @ T_tip[:3, :3]) - 1.0) / 2.0
    return pos, float(np.arccos(np.clip(c, -1.0, 1.0)))


def true_capture_offsets(truth: Any) -> tuple[float, float]:
    """(distance of the true tip from the target socket's axis [m], angle of the true insertion
    direction from the axis into the wall [deg])."""
    T_s = truth.T_world_target
    n = T_s[:3, 0]
    d = truth.T_world_plug_tip[:3, 3] - T_s[:3, 3]
    radial = float(np.linalg.norm(d - (d @ n) * n))
    x = truth.T_world_plug_tip[:3, 0]
    c = float(-(x @ n) / max(np.linalg.norm(x), 1e-12))
    return radial, math.degrees(math.acos(max(-1.0, min(1.0, c))))
