"""The steep cut on a cable that leaves the plug along y and then hangs down (the sim's scenes)."""

import numpy as np

from modeling.clouds import polyline_cloud
from service.config import ServiceConfig
from service.modeling.model import fit_cable
from service.modeling.steep import steep_cut

CFG = ServiceConfig().modeling


def _hook(radius_m=0.30, drop_m=0.30):
    """Straight 5 cm along +y from y = -0.54, a quarter circle of ``radius_m`` bending down, then
    a vertical drop: the true centerline and the y where the tangent reaches 60° from y."""
    straight = np.stack([np.zeros(20), np.linspace(-0.54, -0.49, 20), np.full(20, 0.30)], 1)
    t = np.linspace(0, np.pi / 2, 200)
    arc = np.stack(
        [np.zeros_like(t), -0.49 + radius_m * np.sin(t), 0.30 - radius_m * (1 - np.cos(t))], 1
    )
    z = np.linspace(arc[-1, 2], arc[-1, 2] - drop_m, 100)
    down = np.stack([np.zeros_like(z), np.full_like(z, arc[-1, 1]), z], 1)
    y_60 = -0.49 + radius_m * np.sin(np.radians(60))
    return np.vstack([straight, arc[1:], down[1:]]), y_60


def _xyz(points):
    return np.ascontiguousarray(np.asarray(points, dtype=float).T)


def test_a_cable_along_y_is_not_cut():
    line = np.stack([np.zeros(50), np.linspace(-0.55, -0.15, 50), np.full(50, 0.3)], 1)
    xyz = _xyz(polyline_cloud(line, noise_m=0.002))
    kept, note = steep_cut(xyz, 0.01, 0.03, CFG.steep_span_m)
    assert note == "" and kept.shape == xyz.shape


def test_the_cut_is_where_the_cable_turns_steep():
    line, y_60 = _hook()
    kept, note = steep_cut(_xyz(polyline_cloud(line, n=4000)), 0.01, 0.03, CFG.steep_span_m)
    assert "turns steep" in note
    y_cut = kept[1].max()
    assert y_60 - 0.06 < y_cut < y_60 + 0.03  # about 60° from y (span = slope x cell + thickness)


def test_the_model_of_a_hook_follows_its_near_part():
    line, _ = _hook()
    fit = fit_cable(polyline_cloud(line, n=4000), CFG)
    assert fit.valid, fit.reason
    # the samples lie on the true centerline (within a few mm)
    d = np.min(np.linalg.norm(fit.samples_m[:, None, :] - line[None], axis=2), axis=1)
    assert d.max() < 0.006
