"""`cableplug sim scene` as users run it: a subprocess writing both cameras' images."""

import json
import subprocess
import sys

import cv2
import numpy as np


def test_sim_scene_writes_both_cameras_and_the_truth(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "service.cli.main",
            "sim",
            "scene",
            "--seed",
            "3",
            "--initial",
            "left",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    for cam in ("wrist", "head"):
        color = cv2.imread(str(tmp_path / f"{cam}_color.png"))
        depth = cv2.imread(str(tmp_path / f"{cam}_depth.png"), cv2.IMREAD_UNCHANGED)
        assert color.shape == (480, 640, 3) and depth.dtype == np.uint16
        assert 300 < np.median(depth[depth > 0]) < 3000  # millimetres, wall in view
    info = json.loads((tmp_path / "scene.json").read_text())
    np.testing.assert_allclose(info["plug_tip_m"], info["source_m"], atol=1e-9)


def test_sim_scene_rejects_bad_options(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "service.cli.main",
            "sim",
            "scene",
            "--cable",
            "usb",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "usb" in r.stderr
