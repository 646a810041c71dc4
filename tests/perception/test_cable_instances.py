"""The cable's instances by local contrast (``cable_instances``) on drawn images whose cables
are known by construction, and on the real images of ``../shared/realdata`` when present."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from drivers.protocol import Intrinsics
from service.perception import skeleton as sk
from service.perception.cable_instances import DARK, LIGHT, find_cable
from service.perception.config import DetectorConfig

CFG = DetectorConfig()
K = Intrinsics(640, 480, 600.0, 600.0, 319.5, 239.5)
REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "realdata"
CENTRELINES = Path(__file__).parent / "data" / "wall_centrelines.json"


def curve(x0, y0, x1, y1, bow, n=400) -> np.ndarray:
    """(n, 2) int32 points of a smooth arc from (x0, y0) to (x1, y1) bowed by ``bow`` px."""
    t = np.linspace(0, 1, n)
    nx, ny = -(y1 - y0), x1 - x0
    norm = np.hypot(nx, ny)
    x = x0 + (x1 - x0) * t + bow * np.sin(np.pi * t) * nx / norm
    y = y0 + (y1 - y0) * t + bow * np.sin(np.pi * t) * ny / norm
    return np.column_stack([x, y]).round().astype(np.int32)


def draw(img, pts, value, width):
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, value, width, cv2.LINE_AA)


def truth_mask(shape, pts, width) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.polylines(m, [pts.reshape(-1, 1, 2)], False, 255, width)
    return m > 0


def near(mask, r=2) -> np.ndarray:
    return cv2.dilate(mask.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0


def precision(sel, truth) -> float:
    return float((sel & near(truth)).sum() / max(sel.sum(), 1))


def wall(seed=0) -> np.ndarray:
    """A lit wall: a brightness ramp and mild noise."""
    rng = np.random.default_rng(seed)
    ramp = np.linspace(170, 220, 640)[None, :, None] * np.ones((480, 1, 3))
    return np.clip(ramp + rng.normal(0, 3, (480, 640, 3)), 0, 255).astype(np.uint8)


def test_the_cable_beats_a_cabinet_a_box_edge_and_a_blob():
    img = wall()
    cable = curve(60, 420, 600, 120, 80)
    img[:, :140] = (25, 25, 28)  # a dark cabinet filling the left side (a step edge)
    cv2.rectangle(img, (380, 330), (560, 470), (60, 45, 35), -1)  # a box
    cv2.circle(img, (250, 120), 30, (20, 20, 20), -1)  # a round dark thing
    draw(img, cable, (45, 45, 45), 5)  # a thin lit black cable, gray ~45, not <= 24
    ch = find_cable(img, CFG)
    assert ch.found, ch.reason
    sel = ch.full_mask(img) > 0
    t = truth_mask(img.shape[:2], cable, 5)
    assert precision(sel, t) >= 0.9
    assert (t & near(sel)).sum() >= 0.6 * t.sum()
    assert all(c.reason for c in ch.candidates if c is not ch.chosen and c.length_px > 300)


def test_light_and_coloured_cables_are_cables():
    dark_bg = np.full((480, 640, 3), 15, np.uint8)
    rope = curve(40, 240, 600, 260, 120)
    draw(dark_bg, rope, (230, 120, 150), 14)  # a pink rope on black
    ch = find_cable(dark_bg, CFG)
    assert ch.found and ch.chosen.polarity == LIGHT
    assert precision(ch.full_mask(dark_bg) > 0, truth_mask((480, 640), rope, 14)) >= 0.9
    white = np.full((480, 640, 3), 235, np.uint8)
    wire = curve(100, 100, 550, 400, -90)
    draw(white, wire, (225, 215, 40), 6)  # yellow on white: a gray contrast of ~20 only
    ch = find_cable(white, CFG)
    assert ch.found and ch.chosen.polarity == DARK and ch.chosen.channel == 2  # the blue one
    assert precision(ch.full_mask(white) > 0, truth_mask((480, 640), wire, 6)) >= 0.9


def test_crossing_cables_stay_apart():
    img = wall(1)
    a = curve(20, 100, 620, 380, 40)
    b = curve(40, 400, 600, 60, -40)
    draw(img, a, (30, 30, 30), 5)
    draw(img, b, (30, 30, 30), 5)
    ch = find_cable(img, CFG)
    accepted = [c for c in ch.candidates if not c.reason]
    assert len(accepted) >= 2
    for c in accepted[:2]:  # each candidate follows one of the two, through the crossing
        da = np.min(np.hypot(*(c.points_uv[:, None, :] - a[None, :, :]).transpose(2, 0, 1)), 1)
        db = np.min(np.hypot(*(c.points_uv[:, None, :] - b[None, :, :]).transpose(2, 0, 1)), 1)
        on_one = max(np.mean(da < 5), np.mean(db < 5))
        assert on_one >= 0.95 and c.length_px >= 450


def test_no_cable_is_said_with_the_reason():
    blank = wall(2)
    ch = find_cable(blank, CFG)
    assert not ch.found and ch.reason.startswith("no cable")
    scribble = wall(3)
    rng = np.random.default_rng(3)
    for _ in range(40):  # short strokes and corners: texture, lettering
        x, y = rng.integers(20, 600), rng.integers(20, 440)
        pts = np.array([[x, y], [x + 15, y + 12], [x + 2, y + 25]], np.int32)
        draw(scribble, pts, (40, 40, 40), 3)
    ch = find_cable(scribble, CFG)
    assert not ch.found and ch.candidates
    assert all(c.reason for c in ch.candidates)
    assert not find_cable(np.zeros((480, 640, 3), np.uint8), CFG).found
    assert not find_cable(np.zeros((480, 640), np.uint8), CFG).found


def scene_depth(cable, standoff_m, wall_m=1.0, width=5):
    z = np.full((480, 640), wall_m, np.float32)
    m = truth_mask((480, 640), cable, width)
    z[m] = wall_m - standoff_m
    return z


def test_with_depth_a_painted_line_and_a_wrong_width_lose():
    img = wall(4)
    line = curve(60, 300, 600, 200, 60)
    draw(img, line, (40, 40, 40), 5)
    # 5 px at 1 m with f = 600: an 8 mm cable is 4.8 px
    off = find_cable(img, CFG, scene_depth(line, 0.05), K)
    assert off.found, off.reason
    assert off.chosen.depth_m == pytest.approx(0.95, abs=0.01)
    painted = find_cable(img, CFG, scene_depth(line, 0.0), K)
    assert not painted.found and "flush" in painted.reason
    far = find_cable(img, CFG, scene_depth(line, 0.05, wall_m=0.3), K)  # 5 px at 0.25 m: 19 px
    assert not far.found and "width" in far.reason
    holes = find_cable(img, CFG, np.zeros((480, 640), np.float32), K)
    assert not holes.found and "no depth" in holes.reason


def test_continuity_prefers_the_previous_cable():
    img = wall(5)
    a = curve(40, 120, 600, 140, 30)
    b = curve(40, 360, 600, 380, -30)
    draw(img, a, (35, 35, 35), 5)
    draw(img, b, (35, 35, 35), 5)
    first = find_cable(img, CFG)
    assert first.found
    for prior_line in (a, b):
        prior = next(
            c
            for c in first.candidates
            if np.mean(np.abs(c.points_uv[:, 1] - prior_line[:, 1].mean()) < 40) > 0.9
        )
        again = find_cable(img, CFG, prior=prior)
        assert again.chosen.prior_overlap > 0.9
        assert np.abs(again.chosen.points_uv[:, 1].mean() - prior_line[:, 1].mean()) < 30


def test_region_around_the_prior_and_the_whole_image_when_the_cable_left_it():
    """With a prior the region around it is analysed (the analysis' origin is inside the
    image) and finds the cable the whole image finds; a cable that moved out of the region is
    still found (the whole image) on its drawn line."""
    img = wall(7)
    here = curve(60, 60, 300, 90, 20)  # the upper left: the region is a part of the image
    draw(img, here, (30, 30, 30), 5)
    first = find_cable(img, CFG)
    assert first.found and first.analysis[3] == (0, 0)
    again = find_cable(img, CFG, prior=first.chosen)
    assert again.found and again.analysis[3] != (0, 0)
    assert abs(again.chosen.length_px - first.chosen.length_px) < 0.05 * first.chosen.length_px
    sel = again.full_mask(img) > 0
    assert precision(sel, truth_mask(img.shape[:2], here, 5)) > 0.9
    moved = wall(7)
    there = curve(300, 380, 600, 420, -20)  # far outside the region around the prior
    draw(moved, there, (30, 30, 30), 5)
    after = find_cable(moved, CFG, prior=first.chosen)
    assert after.found and after.analysis[3] == (0, 0)  # the whole image
    sel = after.full_mask(moved) > 0
    assert precision(sel, truth_mask(moved.shape[:2], there, 5)) > 0.9


def test_skeleton_kernels():
    img = np.zeros((60, 80), np.uint8)
    cv2.line(img, (8, 30), (70, 30), 1, 7)  # the border stays 0 (the kernels' contract)
    cv2.line(img, (40, 8), (40, 52), 1, 7)
    rr, cc = sk.thin(img)
    assert img.sum() == len(rr) and np.all(img[rr, cc] == 1)
    assert np.all(img.sum(axis=0)[10:30] == 1)  # one pixel thick along the horizontal arm
    jl = sk.junction_labels(img, rr, cc)
    assert jl.max() >= 1 and np.all(np.abs(np.argwhere(jl > 0) - (30, 40)).max(axis=1) <= 6)
    pts, off, ends = sk.trace_branches(img, rr, cc, jl, 2)
    assert len(off) - 1 == 4 and np.all((ends > 0).sum(axis=1) == 1)  # four arms, one end each
    v = np.zeros((60, 80), np.uint8)
    cv2.polylines(v, [np.array([[5, 5], [40, 50], [75, 5]], np.int32).reshape(-1, 1, 2)], False, 1)
    rr, cc = sk.thin(v)
    jl = sk.junction_labels(v, rr, cc)
    pts, off, ends = sk.trace_branches(v, rr, cc, jl, 2)
    steps = np.full(len(off) - 1, 6, np.int64)
    off2, _ = sk.split_at_bends(pts, off, ends, steps, np.radians(60))
    assert len(off2) - 1 == 2  # the V's corner (~75 deg) splits it into its two strokes


# -- real images (read in place; never copied) -------------------------------------------------

needs_real = pytest.mark.skipif(
    not REAL.is_dir(), reason=f"no real images: {REAL} is absent (a user's clone has none)"
)


def _rgb(path: Path) -> np.ndarray:
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


@needs_real
def test_real_wall_frames_choose_a_cable():
    from service.bench.perception_real import score_centrelines

    truth = json.loads(CENTRELINES.read_text())
    for name, lines in truth["images"].items():
        rgb = _rgb(REAL / "artemiy_cables_wall" / "rgb" / name)
        ch = find_cable(rgb, CFG)
        assert ch.found, name
        p, c = score_centrelines(ch.full_mask(rgb) > 0, lines, truth["band_px"])
        assert p >= 0.9 and c >= 0.5, (name, p, c)


@needs_real
def test_real_ropes_on_black():
    for i in (0, 10, 20, 30, 40):
        rgb = _rgb(REAL / "mbest" / "S1" / "images" / f"img{i}.jpg")
        gt = cv2.imread(str(REAL / "mbest" / "S1" / "gt_masks" / f"img{i}.png"), 0) > 127
        ch = find_cable(rgb, CFG)
        assert ch.found and precision(ch.full_mask(rgb) > 0, gt) >= 0.9, i


@needs_real
def test_real_rgbd_frames_without_a_cable_report_none():
    from service.bench.perception_real import find_datasets, run_case

    (neg,) = [d for d in find_datasets(REAL, None) if d.kind.startswith("negatives")]
    assert len(neg.cases) == 3
    for case in neg.cases:
        assert not run_case(case, CFG)["found"], case.color.name
