"""The held plug along the alignment path, through the perception node, against the
simulator's truth: cluttered and clean scenes, both cables, the wrist camera fixed and on the hand.

Set-up as the alignment experiment (``sim.harness.align_world``): the cable grasped at the
middle of the grasp window, unplugged by a pull along +y, then the TRUE tip servoed towards the
target's pre-insert pose (``sim.scripted.tip_servo``, a stand-in for the service's servo) for
``servo_s``; the node's ``cable_step`` on the wrist frame then, with an `arm/state` of the true
joints and pose (the gripper holding).

The poses are ones where the held plug was lost: in the cluttered scene a dark cabinet behind
the held cable in the image kept its points in the cloud (tens of centimetres behind the cable,
at the wall: the cloud's end by world y lay among them and no plug was identified); with the
camera on the hand the plug, 30-50 px across, is wider than the detector's widest cable and its
pixels were not the cable's (the cloud ended at the plug's back); and the black plug's depth
dropouts, painted out while held, left pinholes in its silhouette that the thickness profile
took for edges: the plug measured too thin to be told from the cable.
"""

from __future__ import annotations

import numpy as np
import pytest

from schemas.base import Header, Pose
from schemas.messages import ArmState, GripperInfo
from service.clock import MonotonicClock
from service.control.alignment import pre_insert_pose
from service.perception.config import PerceptionConfig
from service.perception.node import PerceptionNode
from sim.config import SimCameraConfig, SimConfig
from sim.drivers import still_frame
from sim.harness.align_world import GRASP_ARC_M
from sim.scenario import Scenario, make_world
from sim.scripted import constant, place_at_grasp, run_for, tip_servo

TIP_TOLERANCE_M = 0.010  # the plug's measured tip vs the true tip (a lost plug: no tip at all)
STAND_OFF_M = 0.03


def held_world(seed: int, cable: str, scene: str, mount: str, servo_s: float):
    """(world, scenario) with the plug held on the way to the target's pre-insert pose."""
    cfg = SimConfig(scene=scene, wrist=SimCameraConfig(mount=mount))
    sc = Scenario.from_seed(seed, cable=cable, initial="random", config=cfg)
    world = make_world(sc)
    assert place_at_grasp(world, GRASP_ARC_M[cable]), "set-up: grasp pose unreachable"
    world.command_gripper(True)
    run_for(world, 1.0, on_step=lambda w: w.gripper.holding and not w.gripper.moving)
    assert world.gripper.holding, "set-up: the gripper did not catch the cable"
    run_for(world, 1.0, twist=constant([0.0, 0.08, 0.0]))
    run_for(world, 0.2)
    T_pre = pre_insert_pose(world.truth().T_world_target, STAND_OFF_M)
    run_for(world, servo_s, twist=tip_servo(T_pre[:3, 3], T_pre[:3, 0]))
    assert world.truth().plug_state.value == "held", "set-up: the plug is not held"
    return world, sc


class _Latest:
    def __init__(self, msg) -> None:
        self.msg = msg

    def get(self):
        return self.msg


class _NoBus:
    def publisher(self, key, schema):
        return None


def node_cloud(world, sc):
    """The perception node's cloud of the wrist frame now, the arm state from the truth."""
    truth = world.truth()
    frame = still_frame(sc.wrist, world, world.time_ns)
    node = PerceptionNode(PerceptionConfig(), _NoBus(), MonotonicClock(), None, None)
    node._arm = _Latest(
        ArmState(
            header=Header(stamp_ns=frame.stamp_ns),
            position_rad=truth.q_rad,
            velocity_radps=np.zeros(6),
            command_radps=np.zeros(6),
            T_world_ee=Pose.from_matrix(truth.T_world_ee),
            gripper=GripperInfo(closed=True, holding=True, moving=False),
        )
    )
    return node.cable_step(frame)


CASES = [
    # seed, cable, scene, wrist mount, seconds of the servo
    pytest.param(4, "power", "cluttered", "world", 2.5, id="power-cluttered-cabinet-behind"),
    pytest.param(5, "hdmi", "cluttered", "world", 0.0, id="hdmi-cluttered"),
    # the sensor drops a third of the black plug's returns: painted out, they sieved its silhouette
    pytest.param(9, "power", "cluttered", "world", 1.0, id="power-cluttered-plug-dropouts"),
    pytest.param(0, "power", "clean", "world", 1.0, id="power-clean"),
    pytest.param(0, "power", "cluttered", "end_effector", 0.0, id="power-eye-in-hand"),
    pytest.param(1, "hdmi", "cluttered", "end_effector", 1.0, id="hdmi-eye-in-hand"),
]


@pytest.mark.parametrize(("seed", "cable", "scene", "mount", "servo_s"), CASES)
def test_the_held_plug_is_identified_at_its_true_tip(seed, cable, scene, mount, servo_s):
    world, sc = held_world(seed, cable, scene, mount, servo_s)
    msg = node_cloud(world, sc)
    assert msg.found, msg.reason
    assert msg.plug_tip_m is not None, "the held plug was not identified"
    err_m = float(np.linalg.norm(np.asarray(msg.plug_tip_m) - world.truth().plug_tip_m))
    assert err_m < TIP_TOLERANCE_M, f"plug tip {err_m * 1e3:.1f} mm off the true tip"
