"""Foxglove views of single messages, read back through an MCAP file and Foxglove's schemas."""

from __future__ import annotations

import numpy as np
import pytest
from foxglove import Context, open_mcap
from foxglove.messages import RawImage
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from schemas.base import Header, Pose
from schemas.codec import encode
from schemas.messages import CableModel, CameraFrame, CameraIntrinsics, ControlGoal, GoalKind
from service.record.views import Views, raw_image_bytes, timestamp


def _decode_all(path):
    out = []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
            pool = descriptor_pool.DescriptorPool()
            for fd in fds.file:
                pool.Add(fd)
            cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            out.append((channel.topic, cls.FromString(message.data)))
    return out


def _view(tmp_path, key, msg):
    ctx = Context()
    path = tmp_path / "v.mcap"
    writer = open_mcap(path, context=ctx)
    Views(ctx).handle(key, encode(msg), 123)
    writer.close()
    return _decode_all(path)


def test_an_align_goal_gives_the_pre_insert_frame(tmp_path) -> None:
    T = np.eye(4)
    T[:3, 3] = (0.1, -0.4, 0.3)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # 90 deg about z
    goal = ControlGoal.of(
        Header(stamp_ns=5_000_000_123), 3, GoalKind.ALIGN, T_world_pre=Pose.from_matrix(T)
    )
    ((topic, tfs),) = _view(tmp_path, "control/goal", goal)
    (tf,) = tfs.transforms
    assert topic == "/tf" and tf.parent_frame_id == "world" and tf.child_frame_id == "pre_insert"
    assert (tf.timestamp.seconds, tf.timestamp.nanos) == (5, 123)
    assert np.allclose([tf.translation.x, tf.translation.y, tf.translation.z], T[:3, 3])
    s = np.sqrt(0.5)
    assert np.allclose([tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w], [0, 0, s, s])


def test_a_model_is_a_line_through_its_samples_with_its_frames(tmp_path) -> None:
    samples = np.array([[0.0, -0.3, 0.2], [0.01, -0.25, 0.19], [0.02, -0.2, 0.17]])
    tip = Pose(position_m=(0.0, -0.33, 0.2), quat_xyzw=(0.0, 0.0, 0.0, 1.0))
    model = CableModel(
        header=Header(stamp_ns=1),
        valid=True,
        cloud_stamp_ns=1,
        samples_m=samples,
        arc_lengths_m=np.array([0.05, 0.1, 0.15]),
        T_world_tip=tip,
        plug_tip_m=(0.0, -0.33, 0.2),
    )
    out = dict(_view(tmp_path, "model/cable", model))
    (entity,) = out["/scene/model"].entities
    (line,) = entity.lines
    assert np.allclose([[p.x, p.y, p.z] for p in line.points], samples)
    assert len(entity.spheres) == len(samples) + 1  # the samples and the plug tip
    assert [t.child_frame_id for t in out["/tf"].transforms] == ["cable_tip"]


def test_a_message_that_does_not_decode_is_counted_not_raised(tmp_path) -> None:
    ctx = Context()
    views = Views(ctx)
    views.handle("model/cable", b"\x93not a map", 1)
    assert views.errors == 1 and not views.counts


def _frame() -> CameraFrame:
    rng = np.random.default_rng(3)
    h, w = 48, 64
    T = np.eye(4)
    T[:3, 3] = (0.2, -0.1, 0.5)
    return CameraFrame(
        header=Header(stamp_ns=1_500_000_123, frame_id="wrist_optical"),
        camera="wrist",
        intrinsics=CameraIntrinsics(width=w, height=h, fx=60.0, fy=61.0, cx=32.0, cy=24.0),
        T_world_camera=T,
        color=rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
        depth_m=rng.uniform(0.1, 2.0, (h, w)).astype(np.float32),
    )


def test_a_frame_gives_its_pixels_and_depth_as_they_travelled(tmp_path) -> None:
    frame = _frame()
    ctx = Context()
    path = tmp_path / "v.mcap"
    writer = open_mcap(path, context=ctx)
    Views(ctx, depth_images=True).handle("camera/wrist/frame", encode(frame), 123)
    writer.close()
    out = dict(_decode_all(path))
    color, depth = out["/camera/wrist/color"], out["/camera/wrist/depth"]
    for img, enc, step in ((color, "rgb8", 3 * 64), (depth, "32FC1", 4 * 64)):
        assert (img.width, img.height, img.encoding, img.step) == (64, 48, enc, step)
        assert img.frame_id == "wrist_optical"
        assert (img.timestamp.seconds, img.timestamp.nanos) == (1, 500_000_123)
    assert color.data == frame.color.tobytes()
    assert depth.data == frame.depth_m.astype("<f4").tobytes()
    assert out["/camera/wrist/calibration"].K[0] == 60.0


@pytest.mark.parametrize("frame_id", ["", "wrist_optical", "caméra"])
@pytest.mark.parametrize("nbytes", [0, 1, 127, 128, 300_000])  # varint lengths of 1 to 3 bytes
def test_raw_image_bytes_are_foxglove_s_own_encoding(frame_id: str, nbytes: int) -> None:
    pixels = (np.arange(nbytes) % 251).astype(np.uint8)
    want = RawImage(
        timestamp=timestamp(12_000_000_345),
        frame_id=frame_id,
        width=640,
        height=480,
        encoding="rgb8",
        step=1920,
        data=pixels.tobytes(),
    ).encode()
    assert raw_image_bytes(12_000_000_345, frame_id, 640, 480, "rgb8", 1920, pixels) == want
