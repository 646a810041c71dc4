"""Both stages on the simulator's own rendering and noise, against the world's ground truth
(a few seeds; `cableplug bench perception` runs 50)."""

from __future__ import annotations

import numpy as np
import pytest

from service.perception.cable_cloud import extract_cable_cloud
from service.perception.config import PerceptionConfig
from service.perception.detectors import make_detector
from service.perception.socket_pose import estimate_socket_pose
from sim.harness.perception_truth import cable_errors, make_scene, socket_errors

CFG = PerceptionConfig()


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 7, 13])
def test_sim_scene_meets_the_accuracy_targets(seed):
    scene = make_scene(seed)
    sock = socket_errors(estimate_socket_pose(scene.head, CFG.socket), scene)
    assert sock["found"], sock
    assert sock["center_error_mm"] < 5.0 and sock["normal_error_deg"] < 2.0
    est = extract_cable_cloud(scene.wrist, make_detector(CFG.detector), CFG.cable)
    cab = cable_errors(est, scene, d_max_m=0.30)
    assert cab["found"], cab
    assert cab["within_1cm"] >= 0.95 and cab["coverage"] >= 0.9
    assert cab["plug_found"] and cab["plug_axis_error_deg"] < 10
    # no kept point lies on the seated plug (between the socket face and the plug's end)
    tip, axis = scene.T_world_plug_tip[:3, 3], scene.T_world_plug_tip[:3, 0]
    along = (tip - est.points_m.astype(float)) @ axis  # 0 at the tip, plug length at its end
    assert np.mean(along < scene.plug_length_m - 0.005) < 0.01
