"""The messages of the key space (ARCHITECTURE.md, "Key space"). Geometry is in ``world``.

Units are in every field name. Arrays are numpy arrays (see ``schemas.base.Array``).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from schemas.base import Array, Message, Pose, Strict, Vec3


class CircleCandidate(Strict):
    """A Hough circle on the head camera: center pixel (u, v), radius [px], rule score."""

    pixel_uv: tuple[float, float]
    radius_px: float
    score: float


class SocketPose(Message):
    """`perception/socket`: the target socket's pose from the head camera (paper III-A).

    pose: the ``target_socket`` frame in world: origin at the hole's center, x along the wall
    normal pointing out of the wall, y horizontal. None when not found (``reason`` says why).
    position_on_plane_m: the hole's centre projected onto the fitted wall plane (v2).
    """

    SCHEMA = "cableplug.SocketPose"
    VERSION = 2

    found: bool
    reason: str = ""
    pose: Pose | None = None
    normal: Vec3 | None = None
    pixel_uv: tuple[float, float] | None = None
    radius_px: float | None = None
    depth_m: float | None = None
    position_on_plane_m: Vec3 | None = None
    confidence: float = Field(default=0.0, ge=0.0, le=1.0)
    inlier_ratio: float = Field(default=0.0, ge=0.0, le=1.0)
    candidates: list[CircleCandidate] = Field(default_factory=list)


class CableCloud(Message):
    """`perception/cable_cloud`: the cable's points from the wrist camera (paper III-B).

    points_m: (N, 3) float32 in world, the plug's points removed. box_uv: detector box
    (u0, v0, u1, v1) [px]. plug_tip_m / plug_direction: where the plug was identified (its
    tip, the name `CableModel` carries it under too, and its axis pointing out of the cable),
    None when not identified (v3: the tip was ``plug_position_m``).
    camera_position_m: where the camera was (world) when it saw the points: the points lie on
    the cable's visible surface, and modelling moves its samples from that side to the
    cable's axis (v2); None when unknown.
    """

    SCHEMA = "cableplug.CableCloud"
    VERSION = 3

    found: bool
    reason: str = ""
    points_m: Array("float32", None, 3)
    box_uv: tuple[float, float, float, float] | None = None
    box_score: float = 0.0
    center_pixel_uv: tuple[int, int] | None = None
    center_m: Vec3 | None = None
    plug_tip_m: Vec3 | None = None
    plug_direction: Vec3 | None = None
    camera_position_m: Vec3 | None = None


class CableModel(Message):
    """`model/cable`: the two-plane quadratic model and the frames from it (paper III-C, III-D).

    x = a0 + a1 y + a2 y², z = b0 + b1 y + b2 y² (eqs. 2, 3). samples_m: (N, 3), p1 (the tip end)
    first. T_world_tip: the ``cable_tip`` frame (at the plug's tip, x pointing out of the cable).
    T_world_grasp: the ``cable`` frame at the grasp sample. T_world_ee_grasp: the end effector's
    grasp pose. When ``valid`` is False the frames must not be used (``reason`` says why).
    On a valid model ``reason`` holds notes (⊃ rule applied, cut where the cable turns steep);
    grasp_index is -1 and the grasp frames None when no sample lies in the profile's grasp
    window (the tip frame stays usable). arc_lengths_m: from the plug's tip (the ``cable_tip``
    origin) to each sample, so arc_lengths_m[0] is the plug's length.
    plug_tip_m: perception's measured plug tip in the cloud this model came from (the plug is
    rigid and measured on its own, `CableCloud.plug_tip_m`), carried also on an invalid model;
    None when the plug was not identified (v2).
    """

    SCHEMA = "cableplug.CableModel"
    VERSION = 2

    valid: bool
    reason: str = ""
    cloud_stamp_ns: int = Field(ge=0)
    profile: str = "power"
    a: Vec3 = (0.0, 0.0, 0.0)
    b: Vec3 = (0.0, 0.0, 0.0)
    samples_m: Array("float64", None, 3)
    arc_lengths_m: Array("float64", None)
    T_world_tip: Pose | None = None
    grasp_index: int = -1
    grasp_arc_length_m: float = 0.0
    T_world_grasp: Pose | None = None
    T_world_ee_grasp: Pose | None = None
    residual_rms_m: float = 0.0
    point_count: int = Field(default=0, ge=0)
    plug_tip_m: Vec3 | None = None


class GripperInfo(Strict):
    closed: bool
    holding: bool
    moving: bool


class ArmState(Message):
    """`arm/state`: measured joints, the last command, the end effector's pose (100 Hz)."""

    SCHEMA = "cableplug.ArmState"
    VERSION = 1

    position_rad: Array("float64", 6)
    velocity_radps: Array("float64", 6)
    command_radps: Array("float64", 6)
    T_world_ee: Pose
    gripper: GripperInfo
    goal_id: int = 0
    stale_input: bool = False


class GoalKind(StrEnum):
    HOLD = "hold"  # zero velocity, keep the gripper as it is
    MOVE_POSE = "move_pose"  # IK to T_world_ee_target, then a Ruckig joint trajectory
    MOVE_JOINTS = "move_joints"  # Ruckig joint trajectory to joints_rad
    LINE = "line"  # straight Cartesian line of the end effector: direction, distance, speed
    ALIGN = "align"  # the paper's pose-alignment servo: cable_tip -> T_world_pre
    GRIPPER = "gripper"  # open or close the fingers, done when they stopped


class ControlGoal(Message):
    """`control/goal`: what the 100 Hz loop runs now. A new goal replaces the running one.

    Only the fields of its ``kind`` are read: move_pose: T_world_ee_target; move_joints:
    joints_rad; line: direction (world, unit), distance_m, speed_mps, stop_on_contact; align:
    T_world_pre (the ``pre_insert`` frame), law ("" = the configured ``control.align.law``,
    else ``paper_pd`` or ``tip_servo``); gripper: close.
    """

    SCHEMA = "cableplug.ControlGoal"
    VERSION = 2

    goal_id: int = Field(ge=0)
    kind: GoalKind
    T_world_ee_target: Pose | None = None
    joints_rad: tuple[float, float, float, float, float, float] | None = None
    direction: Vec3 | None = None
    distance_m: float | None = Field(default=None, ge=0.0)
    speed_mps: float | None = Field(default=None, gt=0.0)
    stop_on_contact: bool = False
    T_world_pre: Pose | None = None
    law: Literal["", "paper_pd", "tip_servo"] = ""
    close: bool | None = None
    timeout_s: float = Field(default=30.0, gt=0.0)


class GoalState(StrEnum):
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


class ControlStatus(Message):
    """`control/status`: the state of the running goal (on change and at 10 Hz).

    position_error_m / rotation_error_rad: for align, the deviations of T_pre_ct (max over the
    axes); for motions, the distance to the reference. contact: a line motion stopped because the
    end effector could not advance (what the arm felt, not simulator truth).
    """

    SCHEMA = "cableplug.ControlStatus"
    VERSION = 1

    goal_id: int = Field(ge=0)
    kind: GoalKind
    state: GoalState
    reason: str = ""
    elapsed_s: float = 0.0
    position_error_m: float | None = None
    rotation_error_rad: float | None = None
    contact: bool = False


class Twist(Message):
    """`control/twist`: what was commanded this period.

    linear_mps / angular_radps: end-effector twist, expressed in ``header.frame_id``
    (``world``); command_radps: the joint velocities sent; scaled: the limits scaled the vector.
    """

    SCHEMA = "cableplug.Twist"
    VERSION = 1

    linear_mps: Vec3
    angular_radps: Vec3
    command_radps: Array("float64", 6)
    scaled: bool = False
    goal_id: int = 0


class TaskRequest(Message):
    """`task/run` query payload: which socket to plug into, which cable, how long at most.

    A request moves the arm, so it must be explicit: the cable profile has no default (the
    wrong one grasps at the wrong arc length), and an empty query is refused.
    stop_after: run the phases up to and including this one, then end DONE (for experiments and
    commissioning: e.g. "grasp" grasps and holds). None runs the whole task.
    """

    SCHEMA = "cableplug.TaskRequest"
    VERSION = 3

    target_socket: str = "target"
    cable_profile: Literal["power", "hdmi"]
    timeout_s: float = Field(default=120.0, gt=0.0, le=3600.0)
    stop_after: Literal["initialize", "grasp", "unplug", "pre_insert", "insert"] | None = None


class Phase(StrEnum):
    IDLE = "idle"
    INITIALIZE = "initialize"
    GRASP = "grasp"
    UNPLUG = "unplug"
    PRE_INSERT = "pre_insert"
    INSERT = "insert"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


class TaskResult(Message):
    """`task/run` reply: the verdict from the service's own sensing."""

    SCHEMA = "cableplug.TaskResult"
    VERSION = 1

    task_id: int = Field(ge=0)
    success: bool
    final_phase: Phase
    failed_phase: Phase | None = None
    failure_reason: str = ""
    phase_durations_s: dict[str, float] = Field(default_factory=dict)
    total_s: float = 0.0
    retries: dict[str, int] = Field(default_factory=dict)


class TaskStatus(Message):
    """`task/status`: ≥ 10 Hz and at every transition."""

    SCHEMA = "cableplug.TaskStatus"
    VERSION = 1

    task_id: int = Field(ge=0)
    phase: Phase
    running: bool
    elapsed_s: float = 0.0
    phase_elapsed_s: float = 0.0
    retries: dict[str, int] = Field(default_factory=dict)
    last_error: str = ""


class CancelRequest(Message):
    """`task/cancel` query payload (optional: an empty query cancels too)."""

    SCHEMA = "cableplug.CancelRequest"
    VERSION = 1

    reason: str = "cancelled by operator"


class CableProfileSelect(Message):
    """`model/profile`: the task tells modelling which cable it handles (plug length, d_min,
    d_max come from that profile of the modelling configuration)."""

    SCHEMA = "cableplug.CableProfileSelect"
    VERSION = 1

    profile: Literal["power", "hdmi"]


class CameraIntrinsics(Strict):
    """Pinhole intrinsics [px] of a camera frame: u = fx X / Z + cx, v = fy Y / Z + cy."""

    width: int = Field(gt=0, le=8192)
    height: int = Field(gt=0, le=8192)
    fx: float = Field(gt=0.0)
    fy: float = Field(gt=0.0)
    cx: float
    cy: float


class CameraFrame(Message):
    """`camera/{name}/frame` (debug key, ``[record] camera_frames``): a camera frame perception
    took as input, so that a recording can feed perception again (the ``bus`` camera driver).

    color: (H, W, 3) uint8 RGB; the depth along the optical axis, exactly one of: depth_m
    (H, W) float32 metres, 0 or NaN where there is no return; or depth_units (H, W) uint16
    counts of depth_unit_m metres (the sensor's own integers, 0 = no return: half the bytes),
    the metres being ``float32(count * depth_unit_m)`` (:meth:`depth_metres`);
    T_world_camera: the optical frame's pose in world (x right, y down, z forward), carried as
    the matrix so a replay sees the same bits; header.frame_id: the camera's frame id;
    camera_seq: the camera's own frame counter.
    """

    SCHEMA = "cableplug.CameraFrame"
    VERSION = 2

    camera: str = Field(min_length=1)
    camera_seq: int = Field(default=0, ge=0)
    intrinsics: CameraIntrinsics
    T_world_camera: Array("float64", 4, 4)
    color: Array("uint8", None, None, 3)
    depth_m: Array("float32", None, None, finite=False) | None = None
    depth_units: Array("uint16", None, None) | None = None
    depth_unit_m: float = Field(default=0.0, ge=0.0, le=1.0)

    @model_validator(mode="after")
    def _sizes(self) -> CameraFrame:
        k = self.intrinsics
        if self.color.shape[:2] != (k.height, k.width):
            raise ValueError(
                f"color is {self.color.shape[:2]}, intrinsics say {(k.height, k.width)}"
            )
        if (self.depth_m is None) == (self.depth_units is None):
            raise ValueError("exactly one of depth_m and depth_units is needed")
        depth = self.depth_m if self.depth_m is not None else self.depth_units
        assert depth is not None
        if depth.shape != (k.height, k.width):
            raise ValueError(f"depth is {depth.shape}, intrinsics say {(k.height, k.width)}")
        if self.depth_units is not None and not self.depth_unit_m > 0.0:
            raise ValueError("depth_units needs depth_unit_m > 0")
        return self

    def depth_metres(self) -> np.ndarray:
        """The depth as float32 metres (a new array when it travelled as units)."""
        if self.depth_m is not None:
            return self.depth_m
        from schemas.depth_units import units_to_depth  # numba: imported when needed

        assert self.depth_units is not None
        return units_to_depth(self.depth_units, self.depth_unit_m)


ALL_MESSAGES: tuple[type[Message], ...] = (
    SocketPose,
    CableCloud,
    CableModel,
    ArmState,
    ControlGoal,
    ControlStatus,
    Twist,
    TaskRequest,
    TaskResult,
    TaskStatus,
    CancelRequest,
    CableProfileSelect,
    CameraFrame,
)
