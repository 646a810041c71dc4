"""`cableplug bench perception`'s held-cable scenes: one held frame through the self-filter and
the cable stage with the jaws, its plug against the simulator's truth, and the summary's
held figures."""

from __future__ import annotations

from service.bench.perception import _one_held_scene, report, summarize
from service.config import ServiceConfig
from service.perception.detectors import make_detector

KEYS = (
    "socket_s", "cable_s", "o3d_s", "socket_cpu_s", "cable_cpu_s", "cable_first_cpu_s", "socket",
    "cable", "o3d", "held_mask_cpu_s", "held_cable_cpu_s", "held_total_cpu_s", "held",
)  # fmt: skip


def test_a_held_scene_is_timed_and_its_plug_found_on_the_true_tip():
    cfg = ServiceConfig().perception
    acc = {k: [] for k in KEYS}
    _one_held_scene(0, cfg, make_detector(cfg.detector), 2, acc)  # seed 0, the power cable
    (held,) = acc["held"]
    assert held["found"], held["reason"]
    assert held["plug_tip_error_mm"] < 8.0  # the held tests' tolerance for the power plug
    assert len(acc["held_mask_cpu_s"]) == len(acc["held_cable_cpu_s"]) == 2
    s = summarize(acc)
    assert s["held_scenes"] == 1 and s["held_found"] == 1
    assert s["held_total_cpu_ms"]["n"] == 2
    assert "held: 1/1 found with the plug" in report(s)
