"""The recorder on a simulated task: every key, every message the publishers sent, valid
schemas (the lossless channels decode; the Foxglove ones parse with their own schemas). And
between two sessions: its own bus's messages (taken by the tap) and another session's (by
Zenoh) each recorded once, the on-demand camera frames included."""

from __future__ import annotations

import json

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from record_frames import small_frame

from schemas.base import Header
from schemas.codec import decode_any
from schemas.messages import CameraFrame, Phase, TaskStatus
from service.record.raw import MESSAGE_ENCODING, parse_schema_name
from service.record.recorder import Recorder


def read_all(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = list(reader.iter_messages())
    return summary, msgs


def test_every_key_and_every_message_the_publishers_sent(recorded_task) -> None:
    summary, _ = read_all(recorded_task.path)
    counts = summary.statistics.channel_message_counts
    recorded = {
        ch.topic: counts.get(cid, 0)
        for cid, ch in summary.channels.items()
        if ch.message_encoding == MESSAGE_ENCODING
    }
    sent = {k: n for k, n in recorded_task.sent.items() if n > 0}
    assert recorded_task.result.success, recorded_task.result.failure_reason
    for key in (
        "arm/state",
        "camera/wrist/frame",
        "camera/head/frame",
        "model/cable",
        "perception/cable_cloud",
        "perception/socket",
        "control/goal",
        "task/status",
    ):
        assert key in sent, f"the task published nothing on {key}"
    assert recorded == sent
    assert recorded_task.stats["dropped_queue"] == 0 and recorded_task.stats["dropped_size"] == 0


def test_lossless_channels_decode_to_their_schema(recorded_task) -> None:
    summary, msgs = read_all(recorded_task.path)
    stamps: dict[str, list[int]] = {}
    for schema, channel, message in msgs:
        if channel.message_encoding != MESSAGE_ENCODING:
            continue
        msg = decode_any(message.data, channel.topic)
        assert parse_schema_name(schema.name) == (msg.SCHEMA, msg.VERSION)
        doc = json.loads(schema.data)
        assert set(doc["properties"]) == set(type(msg).model_fields)
        stamps.setdefault(channel.topic, []).append(msg.header.seq)
    # each key's messages are all there, in publishing order (a single publisher per key)
    for key in ("arm/state", "model/cable", "camera/wrist/frame"):
        assert stamps[key] == list(range(len(stamps[key])))


def _protobuf_class(schema):
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def test_foxglove_channels_parse_with_their_schemas(recorded_task) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    summary, msgs = read_all(recorded_task.path)
    topics = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
    want = {
        "/camera/wrist/color": "foxglove.RawImage",
        "/camera/wrist/depth": "foxglove.RawImage",
        "/camera/wrist/calibration": "foxglove.CameraCalibration",
        "/camera/head/color": "foxglove.RawImage",
        "/perception/cable_cloud": "foxglove.PointCloud",
        "/scene/model": "foxglove.SceneUpdate",
        "/scene/socket": "foxglove.SceneUpdate",
        "/tf": "foxglove.FrameTransforms",
        "/arm/joints": "cableplug.view.ArmJoints",
        "/control/alignment": "cableplug.view.ControlStatus",
        "/task/status": "cableplug.view.TaskStatus",
    }
    if not recorded_task.sent.get("control/status"):
        del want["/control/alignment"]  # initialize ran no goal long enough to report on
    assert {t: topics.get(t) for t in want} == want
    classes, children = {}, set()
    frame_of_raw: dict[int, object] = {}
    for schema, channel, message in msgs:
        if channel.message_encoding == "protobuf":
            cls = classes.get(schema.id) or classes.setdefault(schema.id, _protobuf_class(schema))
            m = cls.FromString(message.data)
            if schema.name == "foxglove.FrameTransforms":
                children |= {t.child_frame_id for t in m.transforms}
            if channel.topic == "/camera/wrist/depth":
                depth = np.frombuffer(m.data, "<f4").reshape(m.height, m.width)
                frame_of_raw[m.timestamp.seconds * 10**9 + m.timestamp.nanos] = depth
        elif channel.message_encoding == "json":
            doc = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(doc)
            jsonschema.validate(json.loads(message.data), doc)
    # (pre_insert comes with an align goal, after initialize: tests/record/test_views.py)
    assert {"end_effector", "target_socket", "cable_tip", "cable", "grasp"} <= children
    # the viewed depth image is the raw frame's depth, bit for bit
    raw = [decode_any(m.data) for _, c, m in msgs if c.topic == "camera/wrist/frame"]
    by_stamp = {f.header.stamp_ns: f for f in raw}
    assert frame_of_raw
    for stamp, depth in frame_of_raw.items():
        assert np.array_equal(depth, by_stamp[stamp].depth_metres(), equal_nan=True)


def _status(i: int) -> TaskStatus:
    return TaskStatus(header=Header(stamp_ns=i), task_id=i, phase=Phase.IDLE, running=False)


async def test_own_and_another_sessions_messages_are_each_recorded_once(bus_pair, tmp_path) -> None:
    """The recorder's bus ``a`` (its messages come by the tap) and a second session ``b``
    (they come by Zenoh) publish on the same key; frames on demand, which nobody outside wants
    (so they never enter Zenoh). The file holds each message once, in each publisher's order."""
    import asyncio

    a, b = bus_pair
    path = tmp_path / "two.mcap"
    rec = Recorder(a, a.clock, ["task/**", "camera/**"], path=path).start()
    own = a.publisher("task/status", TaskStatus, block=True)
    frames = a.publisher("camera/wrist/frame", CameraFrame, on_demand=True)
    other = b.publisher("task/status", TaskStatus, block=True)
    probe = b.publisher("task/probe", TaskStatus, block=True)
    async with asyncio.timeout(10):  # until the recorder's subscriber hears the other session
        while not rec.received["task/probe"]:
            probe.put(_status(0))
            await asyncio.sleep(0.02)
    for i in range(20):
        assert own.put(_status(i)) and other.put(_status(100 + i))
        assert frames.put(small_frame(i))
        await asyncio.sleep(0.005)
    assert not frames.matched  # no other session subscribes to frames: Zenoh never had them
    await asyncio.sleep(0.3)
    stats = rec.close()
    _, msgs = read_all(path)
    ids = [decode_any(m.data).task_id for _, c, m in msgs if c.topic == "task/status"]
    seqs = [decode_any(m.data).camera_seq for _, c, m in msgs if c.topic == "camera/wrist/frame"]
    assert [i for i in ids if i < 100] == list(range(20))
    assert [i for i in ids if i >= 100] == list(range(100, 120))
    assert seqs == list(range(20))
    assert stats["per_key"]["task/status"] == 40 and stats["dropped_queue"] == 0
