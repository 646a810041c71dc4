"""PerceptionNode on the memory bus with scripted cameras: found and not-found messages, camera
failures and bad frames, nothing raised out of run()."""

from __future__ import annotations

import asyncio
import dataclasses
import itertools

import numpy as np
import pytest
from synthetic_scenes import head_frame, wrist_frame

from drivers.protocol import DriverError
from schemas.messages import CableCloud, SocketPose
from service.clock import MonotonicClock
from service.perception.config import PerceptionConfig
from service.perception.node import PerceptionNode


class ScriptedCamera:
    """Returns (or raises) the scripted items in a loop, one per ``period_s``."""

    name = "scripted"

    def __init__(self, items, period_s: float) -> None:
        self.items = itertools.cycle(items)
        self.period_s = period_s

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc):
        return None

    async def next_frame(self):
        await asyncio.sleep(self.period_s)
        item = next(self.items)
        if isinstance(item, BaseException):
            raise item
        return item


def _drain(sub) -> list:
    out = []
    while (m := sub.get_nowait()) is not None:
        out.append(m)
    return out


@pytest.fixture(scope="module")
def frames():
    wrist, _ = wrist_frame(depth_sigma_m=0.001)
    head, _ = head_frame()
    return wrist, head


async def test_publishes_clouds_and_sockets_and_survives_bad_input(memory_bus, frames):
    wrist, head = frames
    bad = dataclasses.replace(wrist, depth_m=wrist.depth_m[:100])
    blank = dataclasses.replace(wrist, color=np.zeros_like(wrist.color))
    wrist_cam = ScriptedCamera([wrist, DriverError("wrist: USB gone"), bad, blank, "junk"], 0.03)
    head_cam = ScriptedCamera([head, DriverError("head: timeout")], 0.01)
    cfg = PerceptionConfig(socket_rate_hz=20.0)
    clouds = memory_bus.subscribe("perception/cable_cloud", CableCloud, maxsize=256)
    sockets = memory_bus.subscribe("perception/socket", SocketPose, maxsize=256)
    node = PerceptionNode(cfg, memory_bus, MonotonicClock(), wrist_cam, head_cam)
    task = asyncio.create_task(node.run())
    # two rounds of the wrist script and a few head frames, after the kernels' warm-up (a few
    # seconds on a loaded machine: waited for, not timed)
    loop = asyncio.get_running_loop()
    deadline = loop.time() + 60.0
    while loop.time() < deadline and not task.done():
        if node.counters["cable_frames"] >= 10 and node.counters["socket_frames"] >= 4:
            break
        await asyncio.sleep(0.05)
    assert not task.done(), task.exception() if task.done() else None
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    await asyncio.sleep(0.1)
    got_c, got_s = _drain(clouds), _drain(sockets)
    found = [m for m in got_c if m.found]
    assert found and all(len(m.points_m) >= cfg.cable.min_points for m in found)
    assert all(m.center_m is not None and m.box_uv is not None for m in found)
    lost = [m for m in got_c if not m.found]
    reasons = " | ".join(m.reason for m in lost)
    assert "USB gone" in reasons and "differ" in reasons and "expected an RGBDFrame" in reasons
    assert all(len(m.points_m) == 0 and m.center_m is None for m in lost)
    assert any(m.found and m.pose is not None for m in got_s)
    assert any(not m.found and "timeout" in m.reason and m.pose is None for m in got_s)
    assert node.counters["wrist_camera_errors"] >= 1 and node.counters["cable_found"] >= 1


def test_step_functions_never_raise(frames):
    wrist, head = frames

    class Boom:
        def detect(self, color):
            raise RuntimeError("boom")

    class FakeBus:
        def publisher(self, key, schema):
            return None

    node = PerceptionNode(PerceptionConfig(), FakeBus(), MonotonicClock(), None, None, Boom())
    msg = node.cable_step(wrist)
    assert not msg.found and "boom" in msg.reason
    assert node.socket_step(head).found
    assert not node.socket_step(None).found


def _holding_node(
    holding: bool, stamp_ns: int, T_world_ee: np.ndarray | None = None
) -> PerceptionNode:
    """A node whose `arm/state` says the gripper holds (or not) with the jaws at ``T_world_ee``
    (default the origin), the arm far from the view."""
    from schemas.base import Header, Pose
    from schemas.messages import ArmState, GripperInfo
    from service.kinematics.jaco import HOME_RAD

    class FakeBus:
        def publisher(self, key, schema):
            return None

    class Latest:
        def __init__(self, msg):
            self.msg = msg

        def get(self):
            return self.msg

    state = ArmState(
        header=Header(stamp_ns=stamp_ns),
        position_rad=np.array(HOME_RAD),
        velocity_radps=np.zeros(6),
        command_radps=np.zeros(6),
        T_world_ee=Pose.from_matrix(np.eye(4) if T_world_ee is None else T_world_ee),
        gripper=GripperInfo(closed=holding, holding=holding, moving=False),
    )
    node = PerceptionNode(PerceptionConfig(), FakeBus(), MonotonicClock(), None, None)
    node._arm = Latest(state)
    return node


def _jaws_on(centerline_m: np.ndarray, arc_m: float) -> np.ndarray:
    """The jaws holding the cable ``arc_m`` from its tip end, x along it towards the tip."""
    seg = np.linalg.norm(np.diff(centerline_m, axis=0), axis=1)
    i = int(np.searchsorted(np.cumsum(seg), arc_m))
    x = centerline_m[i - 2] - centerline_m[i + 2]
    T = np.eye(4)
    T[:3, 0] = x / np.linalg.norm(x)
    T[:3, 1] = np.cross([0.0, 0.0, 1.0], T[:3, 0])
    T[:3, 1] /= np.linalg.norm(T[:3, 1])
    T[:3, 2] = np.cross(T[:3, 0], T[:3, 1])
    T[:3, 3] = centerline_m[i]
    return T


@pytest.mark.parametrize("with_plug", [True, False])
def test_a_held_cable_without_its_plug_in_view_is_not_found(with_plug):
    """Held, the cloud must end in the plug: without one (here: a scene with no plug) the
    cloud's end is not the tip, and a model of it would put the tip a plug length off."""
    frame, truth = wrist_frame(with_plug=with_plug)
    free = _holding_node(False, frame.stamp_ns).cable_step(frame)
    assert free.found and (free.plug_tip_m is not None) == with_plug  # not held: as before
    node = _holding_node(True, frame.stamp_ns, _jaws_on(truth.centerline_m, 0.2))
    node.arm_mask_frame = lambda f, state=None: f  # the rule, not the masks, is tested here
    held = node.cable_step(frame)
    assert held.found == with_plug
    if not with_plug:
        assert "no plug identified" in held.reason and len(held.points_m) == 0
        assert node.counters["held_without_plug"] == 1
    no_split = PerceptionConfig().cable.model_copy(update={"remove_plug": False})
    node.cfg = node.cfg.model_copy(update={"cable": no_split})
    assert node.cable_step(frame).found  # no plug split configured: nothing to require
