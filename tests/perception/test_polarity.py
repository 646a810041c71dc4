"""A cable lighter than its background: the pixels that may be it and the painting-out of removed
pixels (``service.perception.polarity``), on a synthetic image against its construction, and the
white example cable (``deploy/examples/cables/white.toml``) held out of its socket in a
cluttered scene, through the arm mask and the cable stage, against the simulator's truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from service.config import load_config
from service.perception.cable_cloud import extract_cable_cloud
from service.perception.detectors import make_detector
from service.perception.node import mask_arm
from service.perception.polarity import LIGHT_MIN_CONTRAST, may_be_cable, paint_out
from service.perception.self_filter import SelfFilter
from sim.drivers import still_frame
from sim.render import render_with_labels
from sim.scenario import Scenario, make_world
from sim.scripted import hold_pulled_out

CONFIG = Path(__file__).resolve().parents[2] / "deploy" / "examples" / "cables" / "white.toml"
TIP_TOLERANCE_M = 0.008
WALL, LINE, BLOCK = 170, 230, 60


def _image() -> np.ndarray:
    """A wall (170) with a light line 6 px wide (230) and a dark block 120 px wide (60)."""
    img = np.full((240, 320, 3), WALL, np.uint8)
    img[100:106, 20:300] = LINE
    img[150:230, 100:220] = BLOCK
    return img


def test_a_light_line_may_be_the_cable_and_paints_out_to_its_background():
    img = _image()
    light = may_be_cable(img, 24, light=True)
    assert light[100:106, 20:300].all()
    assert light.sum() == 6 * 280  # not the wall, not the dark block
    dark = may_be_cable(img, 80, light=False)
    assert dark[150:230, 100:220].all() and dark.sum() == 80 * 120
    painted = paint_out(img, light, light=True)
    assert np.abs(painted[100:106, 20:300].astype(int) - WALL).max() < LIGHT_MIN_CONTRAST
    assert (painted[~light] == img[~light]).all()
    assert (paint_out(img, dark, light=False)[dark] == 255).all()


@pytest.fixture(scope="module")
def held_white_cable():
    """(config, world, scenario): the white cable held in the middle of its grasp window and
    pulled 8 cm out of its socket (where pre_insert starts), seed 0, cluttered."""
    cfg = load_config(CONFIG)
    sc = Scenario.from_config(cfg.sim.model_copy(update={"seed": 0, "scene": "cluttered"}))
    world = make_world(sc)
    profile = cfg.modeling.profile(cfg.sim.cable_name)
    grasp_m = 0.5 * (profile.d_min_m + profile.d_max_m)
    assert hold_pulled_out(world, grasp_m), "set-up: the plug is not held out"
    return cfg, world, sc


def test_the_held_white_cable_is_found_with_its_plug_on_the_true_tip(held_white_cable):
    cfg, world, sc = held_white_cable
    truth = world.truth()
    raw = still_frame(sc.wrist, world)
    frame = mask_arm(
        raw, SelfFilter(), truth.q_rad, True, truth.T_world_ee, cfg.perception.cable.dark_max_gray,
        light=True,
    )  # fmt: skip
    # the stretch hanging behind the jaws (the truth's cable pixels off the held slab) is gone
    _, _, label = render_with_labels(world.scene_geometry(), sc.wrist)
    n = len(world.rod.positions_m) - 2
    behind = (label > truth.grasp_node) & (label < n)
    assert behind.sum() > 100, "set-up: the hanging stretch is not in view"
    assert (frame.depth_m[behind] == 0).mean() > 0.9  # the sensor alone drops a third
    pc = cfg.perception
    est = extract_cable_cloud(frame, make_detector(pc.detector), pc.cable)
    assert est.found, est.reason
    assert est.plug is not None, f"the held plug was not identified ({len(est.points_m)} points)"
    tip_err_m = float(np.linalg.norm(est.plug.tip_m - truth.T_world_plug_tip[:3, 3]))
    assert tip_err_m < TIP_TOLERANCE_M, f"plug tip {tip_err_m * 1e3:.1f} mm off the true tip"
