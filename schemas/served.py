"""The messages of a simulated world served by its own process (`cableplug sim serve`).

Keys under ``cableplug/{robot}/`` (ARCHITECTURE.md, "Key space"):

- `sim/arm/state` (:class:`ServedArmState`): the joints and the fingers as the arm's own sensors
  report them, after every world step; ``header.stamp_ns`` is the world's time.
- `sim/arm/command` (:class:`ArmCommand`): a joint-velocity command valid for the arm's stale
  time from ``header.stamp_ns`` (the commander's clock, the same host's), and the fingers'
  wanted state (None: unchanged).
- `sim/truth` (queryable, :class:`SimTruth`): the world's ground truth, for tests and benches.
- `camera/{name}/request` (:class:`FrameRequest`): a reader of a served camera asks for its
  next frame (on `camera/{name}/frame`).
"""

from __future__ import annotations

from pydantic import Field

from schemas.base import Array, Message, Vec3
from schemas.messages import GripperInfo


class ServedArmState(Message):
    """`sim/arm/state`: measured joints [rad, rad/s] and the fingers, at world time."""

    SCHEMA = "cableplug.ServedArmState"
    VERSION = 1

    position_rad: Array("float64", 6)
    velocity_radps: Array("float64", 6)
    gripper: GripperInfo
    #: Commands the server refused (bad payload, out of order, stale on arrival) so far.
    refused_commands: int = Field(default=0, ge=0)


class ArmCommand(Message):
    """`sim/arm/command`: joint velocities [rad/s] from ``header.stamp_ns`` and the fingers'
    wanted state (True: closed, False: open, None: leave them)."""

    SCHEMA = "cableplug.ArmCommand"
    VERSION = 1

    qdot_radps: Array("float64", 6)
    gripper_closed: bool | None = None


class SimTruthRequest(Message):
    """A query of `sim/truth` (no fields beyond the header)."""

    SCHEMA = "cableplug.SimTruthRequest"
    VERSION = 1


class SimTruth(Message):
    """`sim/truth`: ``sim.truth.WorldTruth`` on the wire (its docstring says what each is);
    poses as (4, 4) float64 matrices, the arm's counters by name."""

    SCHEMA = "cableplug.SimTruth"
    VERSION = 1

    centerline_m: Array("float64", None, 3)
    T_world_plug_tip: Array("float64", 4, 4)
    plug_state: str = Field(pattern="^(source|target|held|free)$")
    seated_in: str | None = None
    T_world_source: Array("float64", 4, 4)
    T_world_target: Array("float64", 4, 4)
    gripper_holding: bool
    grasp_node: int | None = None
    grasp_arc_m: float | None = None
    q_rad: Array("float64", 6)
    qdot_radps: Array("float64", 6)
    T_world_ee: Array("float64", 4, 4)
    counters: dict[str, int] = Field(default_factory=dict)
    socket_pull_n: float = 0.0
    grip_force_n: Vec3 = (0.0, 0.0, 0.0)
    tip_mass_kg: float = 0.0
    arm_wall_contacts: int = 0


class FrameRequest(Message):
    """`camera/{name}/request`: the camera's reader wants its next frame (a served camera renders
    one frame per request, from the newest instant of the world: nothing queues up)."""

    SCHEMA = "cableplug.FrameRequest"
    VERSION = 1

    camera: str = Field(min_length=1)
