"""`cableplug bench perception`'s held-cable scenes: one held frame through the self-filter and
the cable stage with the jaws, its plug against the simulator's truth, and the summary's
held figures."""

from __future__ import annotations

from service.bench.perception import _one_held_scene, report, steps_report, summarize
from service.bench.perception_steps import StepTimer
from service.config import ServiceConfig
from service.perception import cable_cloud, node
from service.perception.detectors import make_detector

KEYS = (
    "socket_s", "cable_s", "o3d_s", "socket_cpu_s", "cable_cpu_s", "cable_first_cpu_s", "socket",
    "cable", "o3d", "held_mask_cpu_s", "held_cable_cpu_s", "held_total_cpu_s", "held",
    "cable_thread_cpu_s",
)  # fmt: skip


def test_a_held_scene_is_timed_and_its_plug_found_on_the_true_tip():
    cfg = ServiceConfig().perception
    acc = {k: [] for k in KEYS}
    split_plug, mask_arm = cable_cloud.split_plug, node.mask_arm
    with StepTimer() as steps:  # seed 0, the power cable
        _one_held_scene(0, cfg, make_detector(cfg.detector), 2, acc, steps)
    assert cable_cloud.split_plug is split_plug and node.mask_arm is mask_arm  # put back
    held_steps = {name: (ms, n) for name, ms, n in steps.summary("held")}
    mask_ms, n = held_steps["mask_arm (held: self-filter, held slab)"]
    assert n == 2 and 0 < mask_ms <= 1e3 * max(acc["held_mask_cpu_s"])  # thread <= process CPU
    find_ms, _ = held_steps["find_cable (2-D stages + depth tests)"]
    assert 0 < held_steps["  candidates (hysteresis, skeleton, widths, links)"][0] <= find_ms
    assert held_steps["the plug (split_plug)"][1] == 2 and steps.summary("tracked") == []
    assert "the plug (split_plug)" in steps_report(
        {k: steps.summary(k) for k in ("tracked", "first", "held")}
    )
    (held,) = acc["held"]
    assert held["found"], held["reason"]
    assert held["plug_tip_error_mm"] < 8.0  # the held tests' tolerance for the power plug
    assert len(acc["held_mask_cpu_s"]) == len(acc["held_cable_cpu_s"]) == 2
    s = summarize(acc)
    assert s["held_scenes"] == 1 and s["held_found"] == 1
    assert s["held_total_cpu_ms"]["n"] == 2
    assert "held: 1/1 found with the plug" in report(s)
