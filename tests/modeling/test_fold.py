"""The fold test and the ⊃ rule on folded and unfolded clouds with a known upper branch."""

import numpy as np

from modeling.clouds import polyline_cloud, quadratic_cloud
from service.config import ServiceConfig
from service.modeling.fold import apply_fold_rule, is_folded
from service.modeling.model import fit_cable

CFG = ServiceConfig().modeling


def _folded_centerline(lower_to_y=-0.40):
    """A ⊃ in the y-z plane: an upper branch z = 0.30 - 0.3 (y + 0.55)² from the plug at
    y = -0.55 to the turn at y = -0.20, a half circle of radius 6 cm down, and a lower branch
    back towards the wall to ``lower_to_y``."""
    y_up = np.linspace(-0.55, -0.20, 200)
    upper = np.stack([np.zeros_like(y_up), y_up, 0.30 - 0.3 * (y_up + 0.55) ** 2], axis=1)
    z_turn = upper[-1, 2]
    t = np.linspace(np.pi / 2, -np.pi / 2, 100)
    turn = np.stack(
        [np.zeros_like(t), -0.20 + 0.06 * np.cos(t), z_turn - 0.06 + 0.06 * np.sin(t)], 1
    )
    y_lo = np.linspace(-0.20, lower_to_y, 150)
    lower = np.stack([np.zeros_like(y_lo), y_lo, np.full_like(y_lo, z_turn - 0.12)], axis=1)
    return np.vstack([upper, turn[1:], lower[1:]]), upper


def _xyz(points):
    return np.ascontiguousarray(np.asarray(points, dtype=float).T)


def test_an_unfolded_cable_is_not_folded_and_untouched():
    xyz = _xyz(quadratic_cloud(noise_m=0.002))
    kept, note, reason, _ = apply_fold_rule(xyz, 0.01, 0.03, 0.03)
    assert note == "" and reason == "" and kept.shape == xyz.shape


def test_a_steep_single_branch_is_not_a_fold():
    # a cable dropping 30 cm over 10 cm of y: tall columns, but one run each
    xyz = _xyz(quadratic_cloud(a=[0, 0, 0], b=[-3.0, -20.0, -30.0], y_lo=-0.5, y_hi=-0.3))
    assert not is_folded(xyz[1], xyz[2], 0.01, 0.03, 0.03)


def test_the_fold_rule_keeps_the_upper_branch_and_the_fit_recovers_it():
    centerline, upper = _folded_centerline()
    pts = polyline_cloud(centerline, n=4000, noise_m=0.0015)
    assert is_folded(pts[:, 1].astype(float), pts[:, 2].astype(float), 0.01, 0.03, 0.03)
    fit = fit_cable(pts, CFG)
    assert fit.valid, fit.reason
    assert "⊃ rule on y-z" in fit.reason
    # the model follows the upper branch: z = 0.30 - 0.3 (y + 0.55)^2
    y = fit.samples_m[:, 1]
    np.testing.assert_allclose(fit.samples_m[:, 2], 0.30 - 0.3 * (y + 0.55) ** 2, atol=0.004)
    assert fit.samples_m[0, 1] < -0.54  # the tip end stays the plug's end


def test_the_plug_hint_picks_the_branch_it_is_on():
    centerline, _ = _folded_centerline()
    pts = polyline_cloud(centerline, n=4000, noise_m=0.0015)
    lower_plug = np.array([0.0, -0.40, centerline[-1, 2]])  # as if the plug were on the lower end
    fit = fit_cable(pts, CFG, plug_tip_m=lower_plug)
    assert "below the rightmost point" in fit.reason
    if fit.valid:
        assert np.all(fit.samples_m[:, 2] < centerline[-1, 2] + 0.07)


def test_a_fold_that_remains_is_rejected():
    # an α: the lower branch turns up again and crosses back over the upper one
    y = np.linspace(-0.55, -0.2, 200)
    a1 = np.stack([np.zeros_like(y), y, np.full_like(y, 0.30)], 1)
    t = np.linspace(np.pi / 2, 3 * np.pi / 2, 100)
    turn1 = np.stack(
        [np.zeros_like(t), -0.2 - 0.05 * np.cos(t + np.pi), 0.25 + 0.05 * np.sin(t)], 1
    )
    y2 = np.linspace(-0.2, -0.45, 100)
    a2 = np.stack([np.zeros_like(y2), y2, np.full_like(y2, 0.20)], 1)
    turn2 = np.stack([np.zeros_like(t), -0.45 + 0.05 * np.cos(t), 0.25 - 0.05 * np.sin(t)], 1)
    y3 = np.linspace(-0.45, -0.30, 80)
    a3 = np.stack([np.zeros_like(y3), y3, np.full_like(y3, 0.35)], 1)
    pts = polyline_cloud(np.vstack([a1, turn1, a2, turn2, a3]), n=5000)
    fit = fit_cable(pts, CFG)
    assert not fit.valid
    assert "fold" in fit.reason or "RMS" in fit.reason or "S shape" in fit.reason
    assert fit.T_world_tip is None
