"""`cableplug bench perception-real` on a folder this test draws in each known layout, whose
cables are known by construction (the real images are not needed)."""

from __future__ import annotations

import json

import cv2
import numpy as np

from service.bench.perception_real import find_datasets, negative_depth_m, split_union
from service.cli.main import main


def _cable_image(shape=(480, 640), value=(40, 40, 40), bg=200, width=5, y0=100):
    img = np.full((*shape, 3), bg, np.uint8)
    pts = np.array([[30, y0], [250, y0 + 150], [450, y0 + 120], [610, y0 + 260]], np.int32)
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, value, width)
    mask = np.zeros(shape, np.uint8)
    cv2.polylines(mask, [pts.reshape(-1, 1, 2)], False, 255, width)
    return img, mask, pts


def test_the_layouts_are_found_and_scored(tmp_path):
    ar = tmp_path / "wires" / "simple"
    ar.mkdir(parents=True)
    for i in range(2):
        img, mask, _ = _cable_image(y0=80 + 40 * i)
        cv2.imwrite(str(ar / f"0000{i}.jpg"), img)
        cv2.imwrite(str(ar / f"0000{i}_mask_all.png"), mask)
        cv2.imwrite(str(ar / f"0000{i}_mask_0.png"), mask)
    mb = tmp_path / "ropes" / "S1"
    (mb / "images").mkdir(parents=True)
    (mb / "gt_masks").mkdir()
    img, mask, _ = _cable_image(value=(230, 120, 150), bg=10, width=12)
    cv2.imwrite(str(mb / "images" / "img0.png"), img)
    cv2.imwrite(str(mb / "gt_masks" / "img0.png"), mask)
    rgb = tmp_path / "wall" / "rgb"
    rgb.mkdir(parents=True)
    img, _, pts = _cable_image()
    cv2.imwrite(str(rgb / "a.png"), img)
    lines = tmp_path / "lines.json"
    lines.write_text(json.dumps({"band_px": 4, "images": {"a.png": {"c": pts.tolist()}}}))
    neg = tmp_path / "rgbd"
    neg.mkdir()
    cv2.imwrite(str(neg / "TUM_color.png"), np.full((480, 640, 3), 128, np.uint8))
    cv2.imwrite(str(neg / "TUM_depth.png"), np.full((480, 640), 10000, np.uint16))  # 2 m
    kinds = {d.name: d.kind for d in find_datasets(tmp_path, json.loads(lines.read_text()))}
    assert kinds == {
        "wires/simple": "masks per cable",
        "ropes/S1": "union masks",
        "wall/rgb": "centrelines",
        "rgbd": "negatives (RGB-D)",
    }
    out, md, grid = tmp_path / "r.json", tmp_path / "r.md", tmp_path / "g.png"
    args = ["bench", "perception-real", "--data", str(tmp_path), "--centrelines", str(lines)]
    assert main([*args, "--json", str(out), "--markdown", str(md), "--grid", str(grid)]) == 0
    summary = {s["set"]: s for s in json.loads(out.read_text())["summary"]}
    for name in ("wires/simple", "ropes/S1", "wall/rgb"):
        s = summary[name]
        assert s["found"] == s["images"] and s["precision_median"] >= 0.95, s
        assert s["coverage_median"] >= 0.8 and s["on_a_cable"] == 1.0, s
    assert summary["rgbd"]["false_found"] == 0
    assert "| wall/rgb |" in md.read_text()
    assert cv2.imread(str(grid)).shape[1] > 0


def test_union_masks_split_by_colour_and_depth_conversions():
    img = np.zeros((200, 300, 3), np.uint8)
    mask = np.zeros((200, 300), np.uint8)
    cv2.line(img, (10, 20), (290, 180), (230, 120, 150), 9)
    cv2.line(img, (10, 180), (290, 20), (200, 220, 60), 9)
    cv2.line(mask, (10, 20), (290, 180), 255, 9)
    cv2.line(mask, (10, 180), (290, 20), 255, 9)
    parts = split_union(mask, img)
    assert len(parts) == 2 and all(p.sum() > 1500 for p in parts)
    raw = np.array([[5000, 0]], np.uint16)
    assert np.allclose(negative_depth_m("TUM", raw), [[1.0, 0.0]])
    mm = 1500
    rotated = np.array([[((mm << 3) | (mm >> 13)) & 0xFFFF]], np.uint16)  # SUN's storage
    assert np.allclose(negative_depth_m("SUN", rotated), [[1.5]])
    assert negative_depth_m("NYU", np.array([[2047]], np.uint16))[0, 0] == 0.0
    assert np.isclose(negative_depth_m("NYU", np.array([[800]], np.uint16))[0, 0], 351.3 / 292.5)
