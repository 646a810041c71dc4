"""Perception's plug axis against the simulator's truth: seated HDMI plugs (the 7 mm capsule with
its 10 mm face plate) seen by the wrist camera with its noise, through the service's cable
cloud (``extract_cable_cloud``; the detector's box from the true cable, as ``bench model``).
Truth: ``T_world_plug_tip`` x, the axis the renderer draws the plug along. Measured on the
middle state, seeds 0-9: 0.6-2.2° (1.1-3.6° before the per-cross-section radius)."""

from __future__ import annotations

import numpy as np
import pytest

from service.perception.cable_cloud import extract_cable_cloud
from service.perception.config import PerceptionConfig
from sim.drivers import still_frame
from sim.harness.model_sim import TruthBoxDetector
from sim.scenario import Scenario, make_world


def _plug_axis_error_deg(seed: int) -> float:
    scenario = Scenario.from_seed(seed, "hdmi", "middle")
    world = make_world(scenario)
    truth, cam = world.truth(), scenario.wrist
    frame = still_frame(cam, world)
    uv, _ = cam.project(truth.centerline_m)
    det = TruthBoxDetector(np.asarray(uv), cam.intrinsics.width, cam.intrinsics.height)
    est = extract_cable_cloud(frame, det, PerceptionConfig().cable)
    assert est.found and est.plug is not None
    c = float(est.plug.direction @ truth.T_world_plug_tip[:3, 0])
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_seated_hdmi_plug_axis_is_within_3_deg_of_the_truth(seed):
    assert _plug_axis_error_deg(seed) < 3.0  # 1.4, 1.4, 2.2 (2.8, 3.6, 3.6 before)
