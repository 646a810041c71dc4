"""Seeded scenarios: determinism, limits, the initial cable's shape, reachability of the grasp."""

import math

import numpy as np
import pytest

from service.control.config import ControlConfig
from service.control.ik import PoseIk
from service.kinematics.jaco import ArmModel
from sim.config import SimConfig
from sim.reach import grasp_pose
from sim.scenario import (
    SOCKET_SPACING_RANGE_M,
    SOCKET_X_RANGE_M,
    SOCKET_Z_RANGE_M,
    Scenario,
    ScenarioError,
    make_world,
)
from sim.sockets import Socket
from sim.truth import PlugState


def test_same_seed_same_world_and_other_seed_other_world():
    a = make_world(Scenario.from_seed(5, "hdmi", "random")).truth()
    b = make_world(Scenario.from_seed(5, "hdmi", "random")).truth()
    c = make_world(Scenario.from_seed(6, "hdmi", "random")).truth()
    np.testing.assert_array_equal(a.centerline_m, b.centerline_m)
    np.testing.assert_array_equal(a.T_world_target, b.T_world_target)
    assert not np.allclose(a.T_world_target, c.T_world_target)
    s1, s2 = Scenario.from_seed(5), Scenario.from_seed(5)
    assert s1.wrist.noise.seed == s2.wrist.noise.seed != s1.head.noise.seed


@pytest.mark.parametrize("seed", range(12))
def test_sockets_within_documented_limits(seed):
    s = Scenario.from_seed(seed)
    for p in (s.source_m, s.target_m):
        assert SOCKET_X_RANGE_M[0] <= p[0] <= SOCKET_X_RANGE_M[1]
        assert SOCKET_Z_RANGE_M[0] <= p[2] <= SOCKET_Z_RANGE_M[1]
        assert p[1] == pytest.approx(s.wall_y_m + 0.01)
    spacing = abs(s.source_m[0] - s.target_m[0])
    assert SOCKET_SPACING_RANGE_M[0] <= spacing <= SOCKET_SPACING_RANGE_M[1]


@pytest.mark.parametrize("cable", ["power", "hdmi"])
@pytest.mark.parametrize("initial", ["left", "middle", "right"])
def test_initial_cable_is_seated_one_bend_and_graspable_from_above(cable, initial):
    s = Scenario.from_seed(3, cable, initial)
    w = make_world(s)
    tr = w.truth()
    assert tr.plug_state is PlugState.SOURCE
    X, arc = tr.centerline_m, w.rod.arc_length_m
    np.testing.assert_allclose(X[0], s.source_m, atol=1e-9)
    first = X[arc <= 0.40]
    assert np.all(np.diff(first[:, 1]) > 0.005)  # y increasing away from the wall
    assert np.all(np.diff(first[:, 2]) < 1e-3)  # sagging: no hump
    side = X[np.argmin(np.abs(arc - 0.45)), 0] - X[0, 0]
    if initial == "left":
        assert side > 0.01
    elif initial == "right":
        assert side < -0.01
    else:
        assert abs(side) < 0.02
    model = ArmModel()
    lo, hi = (0.18, 0.30) if cable == "power" else (0.12, 0.24)
    for d in (lo, 0.5 * (lo + hi), hi):
        k = int(np.argmin(np.abs(arc - d)))
        # The service's own IK (several seeds) is the judge of what the arm can reach.
        r = PoseIk(model, ControlConfig().ik).solve(grasp_pose(X[k], -w.rod.tangent(k)), s.q0_rad)
        q, ok = r.q_rad, r.success
        assert ok, f"grasp at {d} m from the tip not reachable"
        hand = model.link_origins_m(q)[5:]  # link_5, link_6, end effector
        assert np.all(hand[:, 1] - 0.05 > s.wall_y_m), "the hand would touch the wall"


def test_config_maps_to_scenario_and_overrides_apply():
    cfg = SimConfig(
        seed=9,
        cable="hdmi",
        initial="left",
        source_socket_xz_m=(0.1, 0.3),
        magnet_force_n=5.0,
        wrist={"eye_m": (0.0, 0.0, 1.0), "target_m": (0, -0.5, 0.3)},
    )
    s = Scenario.from_config(cfg)
    assert (s.seed, s.cable, s.initial) == (9, "hdmi", "left")
    np.testing.assert_allclose(s.source_m[[0, 2]], (0.1, 0.3))
    assert s.sockets()[0].magnet_force_n == 5.0
    np.testing.assert_allclose(s.wrist.T_world_camera[:3, 3], (0.0, 0.0, 1.0))


def test_bad_scenario_arguments_are_rejected():
    with pytest.raises(ScenarioError, match="cable"):
        Scenario.from_seed(0, cable="usb")
    with pytest.raises(ScenarioError, match="initial"):
        Scenario.from_seed(0, initial="up")
    with pytest.raises(ScenarioError, match="seed"):
        Scenario.from_seed(-1)


def test_socket_capture_tolerance_geometry():
    s = Socket("t", np.array([0.0, -0.59, 0.3]))
    face, into = s.face_center_m, np.array([0.0, -1.0, 0.0])
    assert s.captures(face + [0.011, 0.009, 0], into)
    assert not s.captures(face + [0.013, 0.0, 0], into)  # 13 mm off the axis
    assert not s.captures(face + [0.0, 0.011, 0], into)  # 11 mm in front of the face

    def tilt(deg):
        return np.array([0.0, -math.cos(math.radians(deg)), math.sin(math.radians(deg))])

    assert s.captures(face + [0, 0.005, 0], tilt(7.5))
    assert not s.captures(face + [0, 0.005, 0], tilt(8.5))
    assert s.pull_n([0.0, -9.0, 0.0]) == pytest.approx(9.0) and s.releases([0.0, -9.0, 0.0])
    assert not s.releases([0.0, -7.0, 5.0])
    T = s.T_world_socket()  # target_socket frame
    np.testing.assert_allclose(T[:3, 0], [0, 1, 0])
    assert abs(T[2, 1]) < 1e-12 and T[2, 2] > 0.99


def test_a_camera_rate_override_changes_only_the_rate():
    base = Scenario.from_seed(3)
    slow = Scenario.from_seed(3, config=SimConfig(wrist={"rate_hz": 15.0}))
    assert slow.wrist.rate_hz == 15.0 and base.wrist.rate_hz != 15.0
    assert slow.wrist.intrinsics == base.wrist.intrinsics
    assert np.allclose(slow.wrist.T_world_camera, base.wrist.T_world_camera)
    assert slow.head.rate_hz == base.head.rate_hz
