"""The held HDMI cable at the pre-insert pose (issue 7), through the service's perception and
model, against the simulator's truth.

The situation of the failing whole tasks (seed 0, HDMI, middle; the task grasped at 16.8 cm from
the tip): from the fixed wrist camera, behind and above the hand, the self-filter's 2-D
silhouette of the palm covered the 5 cm of cable in front of the jaws although that cable was
seen beside the palm, not behind it. The held stretch then showed 29-100 points over 30-45 mm
of y: the cloud fell below perception's 50 points or the model below its 50 mm of y, and the
alignment ran on the few models left. With the silhouette refined by depth the stretch is seen.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers.protocol import RGBDFrame
from service.modeling.config import ModelingConfig
from service.modeling.model import fit_cable
from service.perception.cable_cloud import extract_cable_cloud
from service.perception.config import PerceptionConfig
from service.perception.detectors import make_detector
from service.perception.node import mask_arm
from service.perception.self_filter import SelfFilter
from sim.drivers import still_frame
from sim.render import render_with_labels
from sim.scenario import Scenario, make_world
from sim.scripted import constant, place_at_grasp, run_for, tip_servo
from sim.world_scene import FINGER_COLOR, LINK_COLOR, build_scene

PCFG = PerceptionConfig()
GRASP_ARC_M = 0.168  # where the failing tasks held the cable (arc length from the tip)
TIP_TOLERANCE_M = 0.005
ANGLE_TOLERANCE_DEG = 8.0


@pytest.fixture(scope="module")
def held_at_pre_insert():
    """(world, scenario): the HDMI cable held at GRASP_ARC_M, unplugged, its tip servoed to
    3 cm in front of the target socket along the socket's axis."""
    sc = Scenario.from_seed(0, cable="hdmi", initial="middle")
    world = make_world(sc)
    assert place_at_grasp(world, GRASP_ARC_M), "set-up: grasp pose unreachable"
    world.command_gripper(True)
    run_for(world, 1.0, on_step=lambda w: w.gripper.holding and not w.gripper.moving)
    run_for(world, 1.0, twist=constant([0.0, 0.08, 0.0]))
    T = world.truth().T_world_target
    goal = T[:3, 3] + 0.03 * T[:3, 0]
    run_for(world, 6.0, twist=tip_servo(goal, -T[:3, 0]))
    run_for(world, 0.3)
    truth = world.truth()
    assert truth.plug_state.value == "held", "set-up: the plug is not held out of the sockets"
    assert np.linalg.norm(truth.plug_tip_m - goal) < 0.01, "set-up: the tip is not at its goal"
    return world, sc


def node_frame(world, sc) -> RGBDFrame:
    """The wrist frame as the perception node sees it while holding (``node.mask_arm``)."""
    cam, truth = sc.wrist, world.truth()
    frame = still_frame(cam, world)
    dark = PCFG.cable.dark_max_gray
    return mask_arm(frame, SelfFilter(), truth.q_rad, True, truth.T_world_ee, dark)


def _labels(world, sc):
    """(depth_m, arm pixels, pixels of the cable 3-10 cm in front of the jaws) of the ideal
    render: the truth of which pixel shows what."""
    scene = build_scene(world)
    arm_caps = np.flatnonzero(
        np.all(scene.capsules_color == LINK_COLOR, axis=1)
        | np.all(scene.capsules_color == FINGER_COLOR, axis=1)
    )
    _, depth, label = render_with_labels(scene, sc.wrist)
    T, X = world.T_world_ee, world.rod.positions_m
    ahead = (X - T[:3, 3]) @ T[:3, 0]
    stretch = [c for c in range(len(X) - 2) if 0.03 < ahead[c] and ahead[c + 1] < 0.10]
    return depth, np.isin(label, arm_caps), np.isin(label, stretch)


def test_the_depth_refined_mask_gives_back_the_held_stretch_and_keeps_the_arm(held_at_pre_insert):
    world, sc = held_at_pre_insert
    depth, arm_px, stretch_px = _labels(world, sc)
    assert stretch_px.sum() > 30, "set-up: the held stretch is not in the wrist camera's view"
    k, T, q = sc.wrist.intrinsics, sc.wrist.T_world_camera, world.arm.q_rad
    flat = SelfFilter().mask(q, k, T, closed=True)
    refined = SelfFilter().mask(q, k, T, closed=True, depth_m=depth)
    assert flat[stretch_px].mean() > 0.5  # the failure: the silhouette hid the stretch
    assert refined[stretch_px].mean() < 0.1
    assert refined[arm_px].mean() > 0.995  # the arm itself stays masked


def test_perception_sees_the_held_stretch_and_the_model_tip_is_on_the_true_tip(
    held_at_pre_insert,
):
    world, sc = held_at_pre_insert
    T_jaws = world.truth().T_world_ee  # held: the node gives the jaws' pose
    est = extract_cable_cloud(
        node_frame(world, sc), make_detector(PCFG.detector), PCFG.cable, None, T_jaws
    )
    assert est.found, est.reason
    assert est.plug is not None, "the held plug was not identified"
    y_span_m = float(np.ptp(est.points_m[:, 1]))
    assert len(est.points_m) >= 150 and y_span_m >= 0.07, (len(est.points_m), y_span_m)
    fit = fit_cable(est.points_m, ModelingConfig(), "hdmi", est.plug.tip_m, None)
    assert fit.valid, fit.reason
    T_true = world.truth().T_world_plug_tip
    err_m = float(np.linalg.norm(fit.T_world_tip[:3, 3] - T_true[:3, 3]))
    angle_deg = float(np.degrees(np.arccos(np.clip(fit.T_world_tip[:3, 0] @ T_true[:3, 0], -1, 1))))
    assert err_m < TIP_TOLERANCE_M, f"model tip {err_m * 1e3:.1f} mm off the true tip"
    assert angle_deg < ANGLE_TOLERANCE_DEG, f"model tip axis {angle_deg:.1f} deg off"
