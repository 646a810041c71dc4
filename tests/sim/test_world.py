"""The world's mechanics against geometry and physics: grasp, unplug, insert, stall, tip mass.

Worlds come from seeded scenarios; the arm is placed by IK and driven by scripted Cartesian
velocities (``sim.scripted``), renewed every 10 ms as the service's control loop does.
"""

import numpy as np
import pytest

from sim.config import SimConfig
from sim.scenario import Scenario, make_world
from sim.scripted import constant, place_at_grasp, run_for, tip_servo
from sim.truth import PlugState

GRASP_ARC_M = {"power": 0.24, "hdmi": 0.18}


def grasped_world(cable="power", seed=2, **cfg):
    w = make_world(Scenario.from_seed(seed, cable, "middle", SimConfig(**cfg)))
    assert place_at_grasp(w, GRASP_ARC_M[cable])
    w.command_gripper(True)
    run_for(w, 0.5)
    assert w.truth().gripper_holding
    return w


def unplugged_world(cable="power"):
    w = grasped_world(cable)
    face_y = w.sockets["source"].face_center_m[1]
    run_for(
        w, 3.0, constant([0, 0.02, 0]), on_step=lambda w: w.rod.tip_position_m[1] > face_y + 0.04
    )
    assert w.truth().plug_state is PlugState.HELD
    return w


def in_ee(T, p):
    return T[:3, :3].T @ (p - T[:3, 3])


def test_closing_on_the_cable_grasps_it_and_it_moves_with_the_end_effector():
    w = grasped_world()
    tr = w.truth()
    k = tr.grasp_node
    assert w.gripper_state().holding and not w.gripper_state().moving
    assert abs(tr.grasp_arc_m - GRASP_ARC_M["power"]) < 0.015
    p_ee0 = in_ee(tr.T_world_ee, tr.centerline_m[k])
    t_ee0 = tr.T_world_ee[:3, :3].T @ w.rod.tangent(k)
    run_for(w, 0.8, constant([0.02, 0.0, 0.02]))
    tr1 = w.truth()
    moved = tr1.T_world_ee[:3, 3] - tr.T_world_ee[:3, 3]
    assert np.linalg.norm(moved) > 0.015
    # the held node is fixed in the end-effector frame, position and direction
    np.testing.assert_allclose(in_ee(tr1.T_world_ee, tr1.centerline_m[k]), p_ee0, atol=5e-4)
    t_ee1 = tr1.T_world_ee[:3, :3].T @ w.rod.tangent(k)
    # (the plug stays seated during this sideways move, which bends the held stretch; the
    # discrete tangent next to a clamp then deviates by ~curvature x half a segment)
    assert np.degrees(np.arccos(np.clip(t_ee0 @ t_ee1, -1, 1))) < 3.0
    # ... so the cable there moved as the hand did
    np.testing.assert_allclose(tr1.centerline_m[k] - tr.centerline_m[k], moved, atol=1e-3)


def test_closing_3cm_from_the_cable_grasps_nothing():
    w = make_world(Scenario.from_seed(2, "power", "middle"))
    assert place_at_grasp(w, 0.24, offset_m=(0.0, 0.0, 0.03))
    w.command_gripper(True)
    run_for(w, 0.6)
    g = w.gripper_state()
    assert g.closed and not g.holding and not g.moving
    before = w.truth().centerline_m
    run_for(w, 0.5, constant([0.0, 0.0, 0.02]))
    np.testing.assert_allclose(w.truth().centerline_m, before, atol=1e-6)


@pytest.mark.parametrize("cable", ["power", "hdmi"])
def test_unplug_the_plug_stays_until_the_magnet_force_then_comes_out(cable):
    w = grasped_world(cable)
    sock = w.sockets["source"]
    seated_pulls, seated_tips = [], []

    def watch(w):
        if w.seated_in == "source":
            seated_pulls.append(w.truth().socket_pull_n)
            seated_tips.append(w.rod.tip_position_m)
        return w.seated_in is None and w.rod.tip_position_m[1] > sock.face_center_m[1] + 0.01

    run_for(w, 3.0, constant([0, 0.005, 0]), on_step=watch)
    assert max(seated_pulls) <= sock.magnet_force_n
    np.testing.assert_allclose(
        np.array(seated_tips), sock.face_center_m[None].repeat(len(seated_tips), 0), atol=1e-9
    )  # held at the seat while seated
    (event,) = [e for e in w.events if e.kind == "unseated"]
    assert event.pull_n > sock.magnet_force_n
    # an inextensible cable transmits a pull only once straight between jaws and plug
    tr = w.truth()
    X, k = tr.centerline_m, tr.grasp_node
    chord = np.linalg.norm(X[k] - X[0])
    assert chord > 0.99 * w.rod.arc_length_m[k]
    assert tr.plug_state is PlugState.HELD


def test_a_magnet_stronger_than_the_arm_stalls_it():
    w = grasped_world(magnet_force_n=90.0)
    y0 = w.T_world_ee[1, 3]
    run_for(w, 0.5, constant([0, 0.01, 0]))
    tr = w.truth()
    assert tr.plug_state is PlugState.SOURCE
    assert tr.counters.stall_steps > 50
    assert w.T_world_ee[1, 3] - y0 < 0.001  # 5 mm commanded, < 1 mm achieved
    v_y = (w.arm.model.jacobian_world(w.arm.q_rad)[:3] @ w.arm.qdot_radps)[1]
    assert v_y < 0.2 * 0.01  # measured velocity falls short
    assert np.linalg.norm(tr.grip_force_n) < 2 * w.stall_force_n


def test_insert_within_capture_tolerance_seats_in_the_target():
    w = unplugged_world()
    face = w.sockets["target"].face_center_m
    goal = face + [0, 0.02, 0]
    run_for(
        w,
        8.0,
        tip_servo(goal, [0, -1, 0]),
        on_step=lambda w: np.linalg.norm(w.rod.tip_position_m - goal) < 1e-3,
    )
    assert np.linalg.norm(w.rod.tip_position_m - goal) < 2e-3
    run_for(
        w,
        3.0,
        tip_servo(face - [0, 0.01, 0], [0, -1, 0], max_speed_mps=0.01),
        on_step=lambda w: w.seated_in is not None,
    )
    tr = w.truth()
    assert tr.plug_state is PlugState.TARGET
    np.testing.assert_allclose(tr.plug_tip_m, tr.T_world_target[:3, 3], atol=1e-9)
    np.testing.assert_allclose(tr.T_world_plug_tip[:3, 0], -tr.T_world_target[:3, 0], atol=1e-6)


def test_insert_outside_capture_tolerance_is_blocked_by_the_face_and_the_arm_stalls():
    w = unplugged_world()
    sock = w.sockets["target"]
    off = sock.face_center_m + [0.015, 0, 0]  # 1.5 cm beside the hole, on the face
    run_for(
        w,
        8.0,
        tip_servo(off + [0, 0.02, 0], [0, -1, 0]),
        on_step=lambda w: np.linalg.norm(w.rod.tip_position_m - off - [0, 0.02, 0]) < 1e-3,
    )
    stalls0 = w.arm.counters.stall_steps
    ee_y0 = w.T_world_ee[1, 3]
    run_for(w, 3.0, constant([0, -0.01, 0]))  # 2 cm to the face, then 1 cm into it
    tr = w.truth()
    assert tr.plug_state is PlugState.HELD
    assert tr.plug_tip_m[1] >= sock.face_center_m[1] - 5e-4
    assert tr.plug_tip_m[1] < sock.face_center_m[1] + 3e-3  # it got there, then stopped
    assert ee_y0 - tr.T_world_ee[1, 3] < 0.0215  # the hand stopped with the tip
    assert tr.counters.stall_steps - stalls0 > 150  # ~1 s of 200 Hz steps stalled


def test_tip_mass_bends_the_held_cable_down_more_with_more_mass():
    w = unplugged_world("hdmi")
    run_for(w, 0.1)
    z = [w.rod.tip_position_m[2]]
    for m in (0.02, 0.05, 0.1):
        w.set_tip_mass(m)
        w.rod.solve_static()
        z.append(w.rod.tip_position_m[2])
    assert np.all(np.diff(z) < -1e-3)
    w.set_tip_mass(0.0)
    w.rod.solve_static()
    assert w.rod.tip_position_m[2] == pytest.approx(z[0], abs=5e-4)
    with pytest.raises(ValueError, match="tip mass"):
        w.set_tip_mass(-0.1)
