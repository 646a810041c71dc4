"""Ground truth of the simulated world, for tests and benchmarks only.

Nothing in ``service/`` may import this module or call ``World.truth()``: the service knows the
world only through the drivers (``sim.drivers``), exactly as it knows the hardware.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from sim.arm import ArmCounters


class PlugState(StrEnum):
    """Where the plug is: seated in the source or the target socket, held by the gripper (and in
    no socket), or free (hanging)."""

    SOURCE = "source"
    TARGET = "target"
    HELD = "held"
    FREE = "free"


@dataclass(frozen=True)
class WorldTruth:
    """A consistent snapshot of the world's truth.

    - time_ns: world time (service clock) of the snapshot.
    - centerline_m: (n, 3) rod nodes, node 0 = the plug tip, node n-1 = the anchored end.
    - T_world_plug_tip: (4, 4) the true ``cable_tip`` frame: origin at the plug tip, x the
      insertion direction (from the cable towards the tip), roll by ``frame_from_x_axis``.
    - plug_state; seated_in: "source", "target" or None.
    - T_world_source, T_world_target: (4, 4) true socket frames (``target_socket`` convention).
    - gripper_holding; grasp_node; grasp_arc_m: arc length of the held node from the tip.
    - q_rad, qdot_radps, T_world_ee: the arm.
    - counters: limit violations, stale steps, stall steps (a copy).
    - socket_pull_n: the pull on the seated plug along the socket axis [N] (0 when not seated).
    - grip_force_n: (3,) the force the gripper exerts on the rod [N] (zeros when not holding).
    - tip_mass_kg; arm_wall_contacts: steps in which the hand touched the wall.
    """

    time_ns: int
    centerline_m: np.ndarray
    T_world_plug_tip: np.ndarray
    plug_state: PlugState
    seated_in: str | None
    T_world_source: np.ndarray
    T_world_target: np.ndarray
    gripper_holding: bool
    grasp_node: int | None
    grasp_arc_m: float | None
    q_rad: np.ndarray
    qdot_radps: np.ndarray
    T_world_ee: np.ndarray
    counters: ArmCounters
    socket_pull_n: float
    grip_force_n: np.ndarray
    tip_mass_kg: float
    arm_wall_contacts: int

    @property
    def plug_tip_m(self) -> np.ndarray:
        """(3,) the plug tip [m]."""
        return self.T_world_plug_tip[:3, 3].copy()
