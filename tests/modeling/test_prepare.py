"""The compiled cluster filter, ⊃ rule and steep cut against the geometry of known clouds, and
against the numpy form on clouds that exercise every branch."""

import re
from pathlib import Path

import numpy as np
import pytest

from service.modeling.config import ModelingConfig
from service.modeling.prepare import prepare_points, prepare_points_numpy
from service.modeling.validity import screen_points
from tests.modeling.clouds import polyline_cloud, quadratic_cloud

CFG = ModelingConfig()
REPO = Path(__file__).resolve().parents[2]


def _prepared(points, hint=None, fn=prepare_points):
    xyz, reason, bounds = screen_points(points, CFG)
    assert not reason
    return fn(xyz, CFG, None if hint is None else np.asarray(hint, dtype=float), bounds)


def _fold_cloud(seed=0):
    """A ⊃ on the y-z plane: the upper branch from the tip (y = -0.55) to the turn at
    y = -0.30, then the lower branch back to y = -0.45, 10 cm below."""
    t = np.linspace(0.0, np.pi, 60)
    turn = np.stack([np.zeros(60), -0.30 + 0.05 * np.sin(t), 0.30 - 0.05 * (1 - np.cos(t))], 1)
    upper = np.stack([np.zeros(50), np.linspace(-0.55, -0.30, 50), np.full(50, 0.30)], 1)
    lower = np.stack([np.zeros(30), np.linspace(-0.30, -0.45, 30), np.full(30, 0.20)], 1)
    return polyline_cloud(np.vstack([upper, turn, lower]), n=3000, noise_m=0.001, seed=seed)


def test_a_fold_drops_the_points_below_the_rightmost_point():
    xyz, note, reason = _prepared(_fold_cloud())
    assert not reason and "⊃ rule on y-z" in note and "above the rightmost point" in note
    # the rightmost point is the turn's (y = -0.25, z = 0.25): nothing of the lower branch
    # (z = 0.20) is left, the upper branch from the tip is
    assert np.all(xyz[2] > 0.25 - 0.005) and xyz[1].max() < -0.25
    assert xyz[1].min() < -0.54 and np.count_nonzero(np.abs(xyz[2] - 0.30) < 0.005) > 1000


def test_a_stray_cluster_is_removed():
    cable = quadratic_cloud(n=3000, seed=1)
    rng = np.random.default_rng(2)
    stray = (np.array([0.25, -0.50, 0.05]) + rng.normal(0, 0.003, (200, 3))).astype(np.float32)
    xyz, note, reason = _prepared(np.vstack([cable, stray]))
    assert not reason and "dropped 200 points in 1 others" in note
    assert xyz.shape[1] == 3000
    assert np.all(np.abs(xyz[0] - 0.25) > 0.1)  # no stray point (at x = 0.25) is left


def test_the_plug_hint_chooses_its_cluster():
    cable = quadratic_cloud(n=3000, seed=1)
    rng = np.random.default_rng(2)
    other = (np.array([0.30, -0.40, 0.0]) + rng.normal(0, 0.003, (600, 3))).astype(np.float32)
    xyz, note, _ = _prepared(np.vstack([cable, other]), hint=[0.30, -0.40, 0.0])
    assert "nearest the plug" in note and xyz.shape[1] == 600


def test_a_steep_end_is_cut_where_it_turns():
    # along y to y = -0.30, then straight down: the vertical part starts in the column at -0.30
    along = np.stack([np.zeros(2), [-0.55, -0.30], [0.30, 0.30]], 1)
    down = np.array([[0.0, -0.30, 0.30], [0.0, -0.29, 0.0]])
    xyz, note, reason = _prepared(polyline_cloud(np.vstack([along, down[1:]]), 4000, 0.001))
    assert not reason and "cut where the cable turns steep" in note
    assert xyz[1].max() < -0.30 + 0.002 and np.all(xyz[2] > 0.285)


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_pass_keeps_what_the_numpy_form_keeps(seed):
    rng = np.random.default_rng(seed)
    clouds = [_fold_cloud(seed), quadratic_cloud(n=2500, seed=seed)]
    stray = rng.normal([0.2, -0.4, 0.1], 0.004, (150, 3)).astype(np.float32)
    clouds.append(np.vstack([clouds[1], stray]))
    for cloud in clouds:
        hint = None if seed % 2 else cloud[np.argmin(cloud[:, 1])]
        a, b = _prepared(cloud, hint), _prepared(cloud, hint, prepare_points_numpy)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:] == b[1:]


def test_screen_reports_nan_and_keeps_float32_values_exactly():
    pts = quadratic_cloud(n=500)
    xyz, reason, bounds = screen_points(pts, CFG)
    np.testing.assert_array_equal(xyz, pts.T.astype(np.float64))
    np.testing.assert_array_equal(bounds[0], pts.min(axis=0))
    np.testing.assert_array_equal(bounds[1], pts.max(axis=0))
    pts[7, 2] = np.nan
    pts[9, 0] = np.inf
    assert screen_points(pts, CFG)[1] == "2 of 500 points are NaN or inf"
    pts[11, 1], pts[11, 2] = np.inf, -np.inf  # one point, two bad values (inf - inf is NaN)
    pts[13, 1] = -np.inf
    assert screen_points(pts, CFG)[1] == "4 of 500 points are NaN or inf"
    assert screen_points(pts.astype(np.float64), CFG)[1] == "4 of 500 points are NaN or inf"


def test_the_unit_caches_the_compiled_kernels_where_it_may_write():
    unit = (REPO / "deploy" / "cableplug.service").read_text()
    assert re.search(r"^ProtectSystem=strict$", unit, re.M)  # the modules' dir is read-only
    assert re.search(r"^CacheDirectory=cableplug$", unit, re.M)
    assert re.search(r"^Environment=NUMBA_CACHE_DIR=%C/cableplug$", unit, re.M)
