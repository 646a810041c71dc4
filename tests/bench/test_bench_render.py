"""`cableplug bench render` runs end to end and writes figures that are consistent."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from service.bench.render import moved_arm, stats_ms, time_cameras
from sim.camera import NO_NOISE, head_camera
from sim.render_example import example_scene
from sim.render_sensor import CameraSensor


def test_stats_of_known_samples():
    s = stats_ms([0.001] * 99 + [0.101])
    assert s["median_ms"] == 1.0 and s["min_ms"] == 1.0 and abs(s["max_ms"] - 101.0) < 1e-9
    assert 1.0 < s["p99_ms"] <= 101.0


def test_time_cameras_reports_every_camera_and_the_pair():
    sensors = [CameraSensor(head_camera(noise=NO_NOISE))]
    out = time_cameras(lambda i: example_scene(sway_m=0.01 * i), sensors, frames=3, warmup=1)
    assert set(out) == {"pair", "head"}
    head = out["head"]
    assert head["render_wall"]["median_ms"] <= head["wall"]["max_ms"]
    assert out["pair"]["wall"]["min_ms"] > 0 and sensors[0].frames_captured == 4


def test_moved_arm_moves_every_arm_capsule_and_nothing_else():
    scene = example_scene()
    moved = moved_arm(scene, 0.02)
    changed = np.any(moved.capsules_p0 != scene.capsules_p0, axis=1)
    assert changed[-7:].all() and not changed[:-7].any()  # 4 links and 3 fingers
    assert np.allclose(moved.capsules_p1[-7:] - scene.capsules_p1[-7:], [0.02, 0.0, 0.02])


@pytest.mark.slow  # the CLI imports every command's module: ~10 s on this machine
def test_cli_writes_json(tmp_path):
    path = tmp_path / "render.json"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "service.cli.main",
            "bench",
            "render",
            "--frames",
            "3",
            "--json",
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    data = json.loads(path.read_text())
    assert data["frames"] == 3 and data["pair"]["wall"]["median_ms"] > 0
    assert "pair median" in done.stdout
