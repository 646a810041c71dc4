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


def test_cable_from_an_rgb_image_alone_writes_its_mask_and_overlay(tmp_path, capsys):
    # in-process: no depth, the image stages only; the cable is known by construction
    from service.cli.main import main

    img = np.full((480, 640, 3), 200, np.uint8)
    pts = np.array([[40, 400], [200, 250], [420, 200], [600, 90]], np.int32).reshape(-1, 1, 2)
    cv2.polylines(img, [pts], False, (40, 40, 40), 5)
    cv2.rectangle(img, (450, 300), (620, 460), (30, 30, 30), -1)  # a dark box beside it
    color = tmp_path / "c.png"
    cv2.imwrite(str(color), img)
    mask, over = tmp_path / "m.png", tmp_path / "o.png"
    k = ["--fx", "600", "--fy", "600", "--cx", "319.5", "--cy", "239.5"]
    args = ["perceive", "cable", "--color", str(color), *k, "--out-mask", str(mask)]
    assert main([*args, "--overlay", str(over), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["found"] and out["frame"] == "image" and out["cable_pixels"]["polarity"] == "dark"
    m = cv2.imread(str(mask), cv2.IMREAD_UNCHANGED)
    assert m.dtype == np.uint8 and m.shape == (480, 640) and set(np.unique(m)) <= {0, 255}
    truth = np.zeros((480, 640), np.uint8)
    cv2.polylines(truth, [pts], False, 255, 9)  # the line +- 2 px
    assert (m > 0).sum() > 1000 and ((m > 0) & (truth > 0)).sum() >= 0.95 * (m > 0).sum()
    o = cv2.imread(str(over))
    assert o.shape == (480, 640, 3) and np.any(o != img)
    assert main([*args, "--out-points", str(tmp_path / "p.npy")]) == 2  # a cloud needs depth
    assert "needs --depth" in capsys.readouterr().err
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640, 3), 200, np.uint8))
    assert main(["perceive", "cable", "--color", str(blank), *k, "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["found"] is False and out["reason"].startswith("no cable")
