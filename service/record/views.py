"""The bus's messages as Foxglove's well-known schemas, for the topics a person looks at.

=============================  ==========================================================
bus key                        Foxglove topics (schema)
=============================  ==========================================================
`camera/{name}/frame`          ``/camera/{name}/color``, ``/depth`` (foxglove.RawImage rgb8,
                               32FC1), ``/calibration`` (foxglove.CameraCalibration),
                               ``/tf`` world -> the camera's optical frame
`perception/cable_cloud`       ``/perception/cable_cloud`` (foxglove.PointCloud, world)
`perception/socket`            ``/scene/socket`` (foxglove.SceneUpdate), ``/tf`` target_socket
`model/cable`                  ``/scene/model`` (the curve, the samples, the plug tip),
                               ``/tf`` cable_tip, cable (the grasp sample), grasp (the hand's
                               grasp pose)
`control/goal` (align)         ``/tf`` pre_insert
`arm/state`                    ``/arm/joints`` (JSON: joints, velocities, commands, gripper),
                               ``/tf`` end_effector
`control/status`               ``/control/alignment`` (JSON: the alignment errors)
`control/twist`                ``/control/twist`` (JSON)
`task/status`                  ``/task/status`` (JSON: phase, retries, last error)
=============================  ==========================================================

Every Foxglove message carries the bus message's own stamp (``header.stamp_ns``) as its
timestamp; the file's log time is when the message was seen on the bus. Images go out at most
at ``image_rate_hz`` per camera (the raw frame channel keeps every frame). A message that does
not decode is counted (``errors``) and skipped: the raw channel still has it.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
from foxglove import Channel, Context
from foxglove.channels import (
    CameraCalibrationChannel,
    FrameTransformsChannel,
    PointCloudChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    CameraCalibration,
    Color,
    CylinderPrimitive,
    Duration,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    PointCloud,
    Quaternion,
    RawImage,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)
from foxglove.messages import Pose as FoxPose

from schemas.base import Pose
from schemas.codec import DecodeError, decode_any
from schemas.messages import (
    ArmState,
    CableCloud,
    CableModel,
    CameraFrame,
    ControlGoal,
    ControlStatus,
    GoalKind,
    SocketPose,
    TaskStatus,
    Twist,
)
from service.bus.ratelog import RateLimitedLog

log = logging.getLogger("cableplug.record")
_ratelog = RateLimitedLog(log)

WORLD = "world"
TF_TOPIC = "/tf"
CABLE_COLOR = Color(r=1.0, g=0.55, b=0.0, a=1.0)
SAMPLE_COLOR = Color(r=1.0, g=0.9, b=0.1, a=1.0)
PLUG_COLOR = Color(r=0.9, g=0.1, b=0.1, a=1.0)
SOCKET_COLOR = Color(r=0.1, g=0.6, b=1.0, a=0.8)
INVALID_COLOR = Color(r=0.5, g=0.5, b=0.5, a=0.6)


def timestamp(stamp_ns: int) -> Timestamp:
    return Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)


def transform(stamp_ns: int, child: str, pose: Pose, parent: str = WORLD) -> FrameTransform:
    return FrameTransform(
        timestamp=timestamp(stamp_ns),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=Vector3(x=pose.position_m[0], y=pose.position_m[1], z=pose.position_m[2]),
        rotation=Quaternion(
            x=pose.quat_xyzw[0], y=pose.quat_xyzw[1], z=pose.quat_xyzw[2], w=pose.quat_xyzw[3]
        ),
    )


IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
ORIGIN = FoxPose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=IDENTITY)
SAMPLE_SIZE = Vector3(x=0.006, y=0.006, z=0.006)
TIP_SIZE = Vector3(x=0.012, y=0.012, z=0.012)


def fox_pose(position_m: Any, quat_xyzw: Any = None) -> FoxPose:
    p = [float(v) for v in position_m]
    if quat_xyzw is None:
        q = IDENTITY
    else:
        x, y, z, w = (float(v) for v in quat_xyzw)
        q = Quaternion(x=x, y=y, z=z, w=w)
    return FoxPose(position=Vector3(x=p[0], y=p[1], z=p[2]), orientation=q)


def _varint(n: int) -> bytes:
    out = bytearray()
    while n >= 0x80:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


_RAW_IMAGE_DATA = b"\x32"  # protobuf tag of foxglove.RawImage.data (field 6, bytes)
_RAW_IMAGE_FRAME_ID = b"\x3a"  # ... of frame_id (field 7, string)


def raw_image_bytes(
    stamp_ns: int, frame_id: str, width: int, height: int, encoding: str, step: int, pixels: Any
) -> bytes:
    """A ``foxglove.RawImage`` in its protobuf encoding, the same bytes as
    ``RawImage(...).encode()``, with ``pixels`` (a C-contiguous array, e.g. a view on the
    recorded message) copied once, into the result: foxglove's message object would copy
    them into itself and again into its encoding. The fields before ``data`` are encoded by
    foxglove; ``data`` and ``frame_id`` (fields 6 and 7) are appended in field order."""
    head = RawImage(
        timestamp=timestamp(stamp_ns), width=width, height=height, encoding=encoding, step=step
    ).encode()
    view = memoryview(pixels).cast("B")
    fid = frame_id.encode()
    parts: list[bytes | memoryview] = [head]
    if view.nbytes:
        parts += (_RAW_IMAGE_DATA, _varint(view.nbytes), view)
    if fid:
        parts += (_RAW_IMAGE_FRAME_ID, _varint(len(fid)), fid)
    return b"".join(parts)


def _json_schema(title: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": properties}


_NUM = {"type": ["number", "null"]}
_VEC6 = {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6}

JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "/arm/joints": _json_schema(
        "cableplug.view.ArmJoints",
        {
            "stamp_ns": {"type": "integer"},
            "position_rad": _VEC6,
            "velocity_radps": _VEC6,
            "command_radps": _VEC6,
            "gripper_closed": {"type": "boolean"},
            "gripper_holding": {"type": "boolean"},
            "stale_input": {"type": "boolean"},
            "goal_id": {"type": "integer"},
        },
    ),
    "/control/alignment": _json_schema(
        "cableplug.view.ControlStatus",
        {
            "stamp_ns": {"type": "integer"},
            "goal_id": {"type": "integer"},
            "kind": {"type": "string"},
            "state": {"type": "string"},
            "reason": {"type": "string"},
            "elapsed_s": {"type": "number"},
            "position_error_m": _NUM,
            "rotation_error_rad": _NUM,
            "contact": {"type": "boolean"},
        },
    ),
    "/control/twist": _json_schema(
        "cableplug.view.Twist",
        {
            "stamp_ns": {"type": "integer"},
            "linear_mps": {"type": "array", "items": {"type": "number"}},
            "angular_radps": {"type": "array", "items": {"type": "number"}},
            "scaled": {"type": "boolean"},
            "goal_id": {"type": "integer"},
        },
    ),
    "/task/status": _json_schema(
        "cableplug.view.TaskStatus",
        {
            "stamp_ns": {"type": "integer"},
            "task_id": {"type": "integer"},
            "phase": {"type": "string"},
            "running": {"type": "boolean"},
            "elapsed_s": {"type": "number"},
            "phase_elapsed_s": {"type": "number"},
            "retries": {"type": "object", "additionalProperties": {"type": "integer"}},
            "last_error": {"type": "string"},
        },
    ),
}

_TYPED = {
    "calibration": CameraCalibrationChannel,
    "cloud": PointCloudChannel,
    "scene": SceneUpdateChannel,
    "tf": FrameTransformsChannel,
}


class Views:
    """Converts bus messages (raw bytes of a key) and logs them on Foxglove channels of
    ``context``. ``handle`` is called from one thread (the recorder's writer)."""

    def __init__(
        self,
        context: Context,
        image_rate_hz: float = 5.0,
        view_rate_hz: float = 15.0,
        depth_images: bool = True,
    ) -> None:
        self.context = context
        self.depth_images = depth_images
        self.image_period_ns = int(1e9 / image_rate_hz)
        self.view_period_ns = int(1e9 / view_rate_hz)
        self.counts: Counter[str] = Counter()  # messages logged per Foxglove topic
        self.errors = 0
        self._channels: dict[str, Any] = {}
        self._last_image_ns: dict[str, int] = {}
        self._handlers: dict[type, Callable[[Any, int], None]] = {
            CameraFrame: self._frame,
            CableCloud: self._cloud,
            SocketPose: self._socket,
            CableModel: self._model,
            ControlGoal: self._goal,
            ArmState: self._arm,
            ControlStatus: self._control,
            Twist: self._twist,
            TaskStatus: self._task,
        }

    @staticmethod
    def wants(key: str) -> bool:
        """Whether ``key`` has a view (other keys are not decoded at all)."""
        if key.startswith("camera/") and key.endswith("/frame"):
            return True
        return key in _VIEWED_KEYS

    def handle(self, key: str, data: bytes, log_time_ns: int) -> None:
        """Convert and log one message of ``key`` (nothing when it has no view)."""
        if not self.wants(key):
            return
        period = self.image_period_ns if key.startswith("camera/") else self.view_period_ns
        if not self._due(key, log_time_ns, period):
            return
        try:
            msg = decode_any(data, key, copy=False)  # views only read: arrays are not copied
        except DecodeError as e:
            self.errors += 1
            _ratelog.warning(f"view:{key}", f"record: no Foxglove view of {key}: {e.reason}")
            return
        handler = self._handlers.get(type(msg))
        if handler is not None:
            handler(msg, log_time_ns)

    # -- channels ------------------------------------------------------------------------------

    def _channel(self, topic: str, kind: str) -> Any:
        ch = self._channels.get(topic)
        if ch is None:
            if kind == "json":
                ch = Channel(topic, schema=JSON_SCHEMAS[topic], context=self.context)
            elif kind == "image":  # RawImageChannel's schema; messages from raw_image_bytes
                ch = Channel(
                    topic,
                    schema=RawImage.get_schema(),
                    message_encoding="protobuf",
                    context=self.context,
                )
            else:
                ch = _TYPED[kind](topic, context=self.context)
            self._channels[topic] = ch
        return ch

    def _log(self, topic: str, kind: str, msg: Any, log_time_ns: int) -> None:
        self._channel(topic, kind).log(msg, log_time=log_time_ns)
        self.counts[topic] += 1

    def _tf(self, transforms: list[FrameTransform], log_time_ns: int) -> None:
        self._log(TF_TOPIC, "tf", FrameTransforms(transforms=transforms), log_time_ns)

    def _due(self, key: str, log_time_ns: int, period_ns: int) -> bool:
        """At most one view per period per key (the raw channel keeps every message); a small
        slack so that a stream at exactly the view rate is not halved by jitter."""
        last = self._last_image_ns.get(key)
        if last is not None and log_time_ns - last < 0.8 * period_ns:
            return False
        self._last_image_ns[key] = log_time_ns
        return True

    # -- conversions ---------------------------------------------------------------------------

    def _frame(self, m: CameraFrame, t: int) -> None:
        s, fid, k = m.header.stamp_ns, m.header.frame_id, m.intrinsics
        base = f"/camera/{m.camera}"
        image = raw_image_bytes(s, fid, k.width, k.height, "rgb8", 3 * k.width, m.color)
        self._log(f"{base}/color", "image", image, t)
        if self.depth_images:
            depth = np.ascontiguousarray(m.depth_metres(), dtype="<f4")
            image = raw_image_bytes(s, fid, k.width, k.height, "32FC1", 4 * k.width, depth)
            self._log(f"{base}/depth", "image", image, t)
        self._calibration(m, f"{base}/calibration", t)
        self._tf([transform(s, fid, Pose.from_matrix(m.T_world_camera))], t)

    def _calibration(self, m: CameraFrame, topic: str, t: int) -> None:
        k = m.intrinsics
        K = [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]
        P = [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        self._log(
            topic,
            "calibration",
            CameraCalibration(
                timestamp=timestamp(m.header.stamp_ns),
                frame_id=m.header.frame_id,
                width=k.width,
                height=k.height,
                distortion_model="plumb_bob",
                D=[0.0] * 5,
                K=K,
                R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                P=P,
            ),
            t,
        )

    def _cloud(self, m: CableCloud, t: int) -> None:
        pts = np.ascontiguousarray(m.points_m, dtype="<f4")
        f32 = PackedElementFieldNumericType.Float32
        self._log(
            "/perception/cable_cloud",
            "cloud",
            PointCloud(
                timestamp=timestamp(m.header.stamp_ns),
                frame_id=WORLD,
                pose=ORIGIN,
                point_stride=12,
                fields=[
                    PackedElementField(name=n, offset=4 * i, type=f32) for i, n in enumerate("xyz")
                ],
                data=pts.tobytes(),
            ),
            t,
        )

    def _socket(self, m: SocketPose, t: int) -> None:
        if not m.found or m.pose is None:
            return
        s = m.header.stamp_ns
        # the hole's face: a thin disc in the target_socket frame (x is the wall normal)
        disc = CylinderPrimitive(
            pose=fox_pose((0.0, 0.0, 0.0), (0.0, 0.7071067811865476, 0.0, 0.7071067811865476)),
            size=Vector3(x=0.03, y=0.03, z=0.004),
            bottom_scale=1.0,
            top_scale=1.0,
            color=SOCKET_COLOR,
        )
        self._log(
            "/scene/socket",
            "scene",
            SceneUpdate(
                entities=[
                    SceneEntity(
                        timestamp=timestamp(s),
                        frame_id="target_socket",
                        id="target_socket",
                        lifetime=Duration(sec=2, nsec=0),
                        frame_locked=True,
                        cylinders=[disc],
                    )
                ]
            ),
            t,
        )
        self._tf([transform(s, "target_socket", m.pose)], t)

    def _model(self, m: CableModel, t: int) -> None:
        s = m.header.stamp_ns
        xyz = m.samples_m.tolist()  # Python floats in one call
        pts = [Point3(x=x, y=y, z=z) for x, y, z in xyz]
        color = CABLE_COLOR if m.valid else INVALID_COLOR
        lines = (
            [
                LinePrimitive(
                    type=LinePrimitiveLineType.LineStrip,
                    thickness=0.004,
                    points=pts,
                    color=color,
                    pose=ORIGIN,
                )
            ]
            if len(pts) >= 2
            else []
        )
        spheres = [
            SpherePrimitive(
                pose=FoxPose(position=Vector3(x=x, y=y, z=z), orientation=IDENTITY),
                size=SAMPLE_SIZE,
                color=SAMPLE_COLOR,
            )
            for x, y, z in xyz
        ]
        if m.plug_tip_m is not None:
            spheres.append(
                SpherePrimitive(pose=fox_pose(m.plug_tip_m), size=TIP_SIZE, color=PLUG_COLOR)
            )
        entity = SceneEntity(
            timestamp=timestamp(s),
            frame_id=WORLD,
            id="cable_model",
            lifetime=Duration(sec=1, nsec=0),
            lines=lines,
            spheres=spheres,
        )
        self._log("/scene/model", "scene", SceneUpdate(entities=[entity]), t)
        if not m.valid:
            return
        tfs = [
            transform(s, name, pose)
            for name, pose in (
                ("cable_tip", m.T_world_tip),
                ("cable", m.T_world_grasp),
                ("grasp", m.T_world_ee_grasp),
            )
            if pose is not None
        ]
        if tfs:
            self._tf(tfs, t)

    def _goal(self, m: ControlGoal, t: int) -> None:
        if m.kind == GoalKind.ALIGN and m.T_world_pre is not None:
            self._tf([transform(m.header.stamp_ns, "pre_insert", m.T_world_pre)], t)

    def _arm(self, m: ArmState, t: int) -> None:
        s = m.header.stamp_ns
        self._log(
            "/arm/joints",
            "json",
            {
                "stamp_ns": s,
                "position_rad": m.position_rad.tolist(),
                "velocity_radps": m.velocity_radps.tolist(),
                "command_radps": m.command_radps.tolist(),
                "gripper_closed": m.gripper.closed,
                "gripper_holding": m.gripper.holding,
                "stale_input": m.stale_input,
                "goal_id": m.goal_id,
            },
            t,
        )
        self._tf([transform(s, "end_effector", m.T_world_ee)], t)

    def _control(self, m: ControlStatus, t: int) -> None:
        self._log(
            "/control/alignment",
            "json",
            {
                "stamp_ns": m.header.stamp_ns,
                "goal_id": m.goal_id,
                "kind": m.kind.value,
                "state": m.state.value,
                "reason": m.reason,
                "elapsed_s": m.elapsed_s,
                "position_error_m": m.position_error_m,
                "rotation_error_rad": m.rotation_error_rad,
                "contact": m.contact,
            },
            t,
        )

    def _twist(self, m: Twist, t: int) -> None:
        self._log(
            "/control/twist",
            "json",
            {
                "stamp_ns": m.header.stamp_ns,
                "linear_mps": list(m.linear_mps),
                "angular_radps": list(m.angular_radps),
                "scaled": m.scaled,
                "goal_id": m.goal_id,
            },
            t,
        )

    def _task(self, m: TaskStatus, t: int) -> None:
        self._log(
            "/task/status",
            "json",
            {
                "stamp_ns": m.header.stamp_ns,
                "task_id": m.task_id,
                "phase": m.phase.value,
                "running": m.running,
                "elapsed_s": m.elapsed_s,
                "phase_elapsed_s": m.phase_elapsed_s,
                "retries": dict(m.retries),
                "last_error": m.last_error,
            },
            t,
        )


_VIEWED_KEYS = frozenset(
    [
        "perception/cable_cloud",
        "perception/socket",
        "model/cable",
        "control/goal",
        "arm/state",
        "control/status",
        "control/twist",
        "task/status",
    ]
)
