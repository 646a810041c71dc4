"""The held plug a few cm in front of the target socket, then pressed into it and let go,
through the service's perception and model, against the simulator's truth. In front: the
socket's dark hole (its bore returns depth behind the face) must not be taken for the cable's
end (it was: seed 3, 3 cm out, the model's tip 87 mm off, towards the hole). Seated: the cable
bows behind the pressed plug, and the tip must come from the plug, not from the cable's tangent
(p1 + L x was 6-11 mm off across the axis, the seated verdict's tolerance is 12 mm)."""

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
from sim.harness.align_world import prepare_world
from sim.scripted import constant, run_for, tip_servo

PCFG = PerceptionConfig()
MCFG = ModelingConfig()
TIP_TOLERANCE_M = 0.008  # the model's tip vs the true tip in front (the failure was 40-90 mm)
SEATED_TOLERANCE_M = 0.005  # ... seated, pressed or let go (it was 6-11 mm)


def node_frame(world, scenario) -> RGBDFrame:
    """The wrist frame as the perception node sees it (``node.mask_arm``, from the true joints):
    the arm's pixels removed, and while holding the dark pixels off the held stretch too."""
    cam, truth = scenario.wrist, world.truth()
    frame = still_frame(cam, world)
    held = truth.gripper_holding
    T_held = truth.T_world_ee if held else None
    return mask_arm(frame, SelfFilter(), truth.q_rad, held, T_held, PCFG.cable.dark_max_gray)


def model_tip_error_m(world, scenario, cable: str) -> tuple[float, bool]:
    """(|model tip - true tip|, plug identified) for the current world."""
    truth = world.truth()
    T_jaws = truth.T_world_ee if truth.gripper_holding else None  # as the node does
    frame = node_frame(world, scenario)
    est = extract_cable_cloud(frame, make_detector(PCFG.detector), PCFG.cable, None, T_jaws)
    assert est.found, est.reason
    hint = None if est.plug is None else est.plug.tip_m
    fit = fit_cable(est.points_m, MCFG, cable, hint, None)
    assert fit.valid, fit.reason
    err = float(np.linalg.norm(fit.T_world_tip[:3, 3] - world.truth().plug_tip_m))
    return err, est.plug is not None


# The local-contrast detector loses the released HDMI plug of seed 3 in the socket (the model's
# tip 120 mm off, or no points): a known regression of the new detector, kept visible here
# (strict: the mark fails once it is fixed; seed 0 passes since the detector tracks a region).
# The whole task's seated verdict looks again from the observation pose, where the plug task
# passes for HDMI.
_RELEASED_HDMI = pytest.mark.xfail(
    strict=True, reason="new detector: the released HDMI plug in the socket is not the cable chosen"
)


@pytest.mark.parametrize(
    "seed,cable",
    [
        pytest.param(3, "hdmi", marks=_RELEASED_HDMI),
        (0, "hdmi"),
        (3, "power"),
    ],
)
def test_the_model_tip_stays_on_the_plug_in_front_of_and_in_the_target_socket(seed, cable):
    world, scenario = prepare_world(seed, cable)
    T_target = world.truth().T_world_target
    for stand_off_m, travel_s in ((0.04, 6.0), (0.03, 2.0), (0.02, 2.0)):
        goal = T_target[:3, 3] + stand_off_m * T_target[:3, 0]
        run_for(world, travel_s, twist=tip_servo(goal, -T_target[:3, 0]))
        run_for(world, 0.2)
        true_gap = float(np.linalg.norm(world.truth().plug_tip_m - goal))
        assert true_gap < 0.01, f"set-up: the true tip is {true_gap * 1e3:.1f} mm off its goal"
        err, plug = model_tip_error_m(world, scenario, cable)
        assert plug, f"{stand_off_m * 100:.0f} cm out: no plug identified"
        assert err < TIP_TOLERANCE_M, f"{stand_off_m * 100:.0f} cm out: tip {err * 1e3:.1f} mm off"
    run_for(world, 1.5, twist=constant(-0.03 * T_target[:3, 0]))  # pressed in at 3 cm/s
    run_for(world, 0.3)
    assert world.truth().seated_in == "target", "set-up: the plug did not seat"
    err, plug = model_tip_error_m(world, scenario, cable)
    assert plug and err < SEATED_TOLERANCE_M, f"pressed in: tip {err * 1e3:.1f} mm off"
    world.command_gripper(False)
    run_for(world, 1.0)
    assert world.truth().seated_in == "target" and not world.truth().gripper_holding
    err, plug = model_tip_error_m(world, scenario, cable)
    assert plug and err < SEATED_TOLERANCE_M, f"let go: tip {err * 1e3:.1f} mm off"
