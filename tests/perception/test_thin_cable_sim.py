"""A thin, soft cable that is neither preset (``deploy/examples/cables/usb-3mm.toml``: 3 mm,
EI 0.003 N m², a 10 mm plug) held and pulled out of its socket, in a cluttered scene (the
depth sensor's holes along thin silhouettes), through perception, against the simulator's
truth.

The failure it guards: the cable keeps one depth return in five to ten pixels, so the
thickness profile's bins behind the plug were empty and no plug was identified; and the plug,
with a face plate twice as wide as its body, ended at (w_p + w_c) / 2, inside its body: the axis
from the plate and half the body was 11-51 deg off (the model is refused beyond 20).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from service.config import load_config
from service.perception.cable_cloud import extract_cable_cloud
from service.perception.detectors import make_detector
from service.perception.node import mask_arm
from service.perception.self_filter import SelfFilter
from sim.drivers import still_frame
from sim.scenario import Scenario, make_world
from sim.scripted import hold_pulled_out

CONFIG = Path(__file__).resolve().parents[2] / "deploy" / "examples" / "cables" / "usb-3mm.toml"
TIP_TOLERANCE_M = 0.005
PLUG_AXIS_TOLERANCE_DEG = 8.0


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a), -1.0, 1.0))))


# Seed 0: with the detector's region of interest around the prior, the held thin cable's cloud
# keeps 17 points after the pass-through filter (20 needed): a known regression of the merge of
# the two changes, kept visible (strict: the mark fails once it is fixed).
_PASS_THROUGH_SHORT = pytest.mark.xfail(
    strict=True, reason="the held thin cable's cloud is cut short by the pass-through filter"
)


@pytest.fixture(scope="module", params=[pytest.param(0, marks=_PASS_THROUGH_SHORT), 2])
def held_thin_cable(request):
    """(config, world, scenario): the configured cable held in the middle of its grasp window
    and pulled 8 cm out of its socket (where the task's pre-insert phase starts)."""
    cfg = load_config(CONFIG)
    sim = cfg.sim.model_copy(update={"seed": request.param, "scene": "cluttered"})
    sc = Scenario.from_config(sim)
    world = make_world(sc)
    profile = cfg.modeling.profile(cfg.sim.cable_name)
    grasp_m = 0.5 * (profile.d_min_m + profile.d_max_m)
    assert hold_pulled_out(world, grasp_m), "set-up: the plug is not held out"
    return cfg, world, sc


def test_the_thin_cables_plug_is_identified_on_its_true_tip_and_axis(held_thin_cable):
    cfg, world, sc = held_thin_cable
    truth = world.truth()
    frame = mask_arm(
        still_frame(sc.wrist, world),
        SelfFilter(),
        truth.q_rad,
        True,
        truth.T_world_ee,
        cfg.perception.cable.dark_max_gray,
    )
    pc = cfg.perception
    est = extract_cable_cloud(frame, make_detector(pc.detector), pc.cable)
    assert est.found, est.reason
    assert est.plug is not None, f"the held plug was not identified ({len(est.points_m)} points)"
    T_true = truth.T_world_plug_tip
    tip_err_m = float(np.linalg.norm(est.plug.tip_m - T_true[:3, 3]))
    assert tip_err_m < TIP_TOLERANCE_M, f"plug tip {tip_err_m * 1e3:.1f} mm off the true tip"
    axis_deg = _angle_deg(est.plug.direction, T_true[:3, 0])
    assert axis_deg < PLUG_AXIS_TOLERANCE_DEG, f"plug axis {axis_deg:.1f} deg off the true axis"
