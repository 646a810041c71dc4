"""`cableplug perceive socket|cable` as subprocesses on images this test writes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic_scenes import distance_to_polyline, head_frame, wrist_frame

ROOT = Path(__file__).resolve().parents[2]
SCALE = 0.0001  # 0.1 mm per unit: 6.5 m range in uint16


def write(tmp_path: Path, frame, name: str) -> list[str]:
    color, depth = tmp_path / f"{name}_c.png", tmp_path / f"{name}_d.png"
    cv2.imwrite(str(color), cv2.cvtColor(frame.color, cv2.COLOR_RGB2BGR))
    d = np.nan_to_num(frame.depth_m, nan=0.0) / SCALE
    cv2.imwrite(str(depth), np.clip(np.round(d), 0, 65535).astype(np.uint16))
    k = frame.intrinsics
    return [
        "--color",
        str(color),
        "--depth",
        str(depth),
        "--depth-scale",
        str(SCALE),
        "--fx",
        str(k.fx),
        "--fy",
        str(k.fy),
        "--cx",
        str(k.cx),
        "--cy",
        str(k.cy),
    ]


def cableplug(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "service.cli.main", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


def pose_args(T: np.ndarray) -> list[str]:
    return ["--T-world-camera", *(repr(float(x)) for x in T.reshape(-1))]


@pytest.mark.slow
def test_socket_in_world_and_in_camera_frame(tmp_path):
    frame, truth = head_frame(depth_sigma_m=0.004)
    img = write(tmp_path, frame, "head")
    r = cableplug("perceive", "socket", *img, *pose_args(frame.T_world_camera), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["found"] and out["frame"] == "world"
    assert np.linalg.norm(np.array(out["position_m"]) - truth[0].center_world_m) < 0.005
    assert np.degrees(np.arccos(np.dot(out["normal"], truth[0].normal_world))) < 2
    assert len(out["quat_xyzw"]) == 4 and len(out["pixel"]) == 2 and out["radius_px"] > 0
    r = cableplug("perceive", "socket", *img, "--json")
    out = json.loads(r.stdout)
    T_cw = np.linalg.inv(frame.T_world_camera)
    p_cam = T_cw[:3, :3] @ truth[0].center_world_m + T_cw[:3, 3]
    assert out["found"] and out["frame"] == "camera"
    assert np.linalg.norm(np.array(out["position_m"]) - p_cam) < 0.005


@pytest.mark.slow
def test_cable_writes_the_points(tmp_path):
    frame, truth = wrist_frame(depth_sigma_m=0.001)
    img = write(tmp_path, frame, "wrist")
    pts_file = tmp_path / "p.npy"
    r = cableplug(
        "perceive",
        "cable",
        *img,
        *pose_args(frame.T_world_camera),
        "--out-points",
        str(pts_file),
        "--json",
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    pts = np.load(pts_file)
    assert pts.dtype == np.float32 and pts.shape == (out["point_count"], 3) and len(pts) > 500
    d = distance_to_polyline(pts.astype(float), truth.centerline_m) - truth.radius_m
    assert np.mean(np.abs(d) < 0.01) > 0.95
    assert len(out["box_uv"]) == 4 and len(out["center_pixel"]) == 2


def test_bad_input_exit_codes(tmp_path, capsys):
    # in-process (the subprocess path is covered above): exit codes and messages
    from service.cli.main import main

    frame, _ = head_frame(sockets=())
    img = write(tmp_path, frame, "bare")
    assert main(["perceive", "socket", *img, "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["found"] is False and out["reason"]
    cv2.imwrite(str(tmp_path / "d8.png"), np.zeros((480, 640), np.uint8))
    bad = img.copy()
    bad[bad.index("--depth") + 1] = str(tmp_path / "d8.png")
    assert main(["perceive", "cable", *bad]) == 2
    assert "uint16" in capsys.readouterr().err
    assert main(["perceive", "cable", *img, "--detector", "yolo"]) == 2
    assert "model_path" in capsys.readouterr().err
    bad[bad.index("--depth") + 1] = str(tmp_path / "missing.png")
    assert main(["perceive", "socket", *bad]) == 2
    assert "cannot read" in capsys.readouterr().err
