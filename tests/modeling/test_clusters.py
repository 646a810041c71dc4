"""The cluster filter: clutter away from the cable goes, the tip's piece of a split cable stays."""

import numpy as np

from modeling.clouds import quadratic_cloud
from service.config import ServiceConfig
from service.modeling.clusters import cable_cluster
from service.modeling.model import fit_cable

CFG = ServiceConfig().modeling


def _xyz(points):
    return np.ascontiguousarray(np.asarray(points, dtype=float).T)


def _socket_hole(n=40, seed=0):
    """A dark ring 20 cm beside the cable's start, at the wall: the other socket's hole."""
    rng = np.random.default_rng(seed)
    return rng.normal([0.25, -0.59, 0.20], 0.004, (n, 3))


def test_a_clean_cloud_is_one_cluster():
    xyz = _xyz(quadratic_cloud())
    kept, note = cable_cluster(xyz, 0.02)
    assert note == "" and kept.shape == xyz.shape


def test_a_socket_hole_at_the_wall_is_dropped_even_at_the_smallest_y():
    cable = quadratic_cloud(n=2000)
    kept, note = cable_cluster(_xyz(np.vstack([cable, _socket_hole()])), 0.02)
    assert kept.shape[1] == 2000 and "dropped 40" in note
    fit = fit_cable(np.vstack([cable, _socket_hole()]), CFG)
    assert fit.valid and abs(fit.samples_m[0, 1] - cable[:, 1].min()) < 1e-6


def test_of_a_split_cable_the_piece_at_the_tip_is_kept_or_the_one_at_the_plug():
    cable = quadratic_cloud(n=3000)
    gap = (cable[:, 1] > -0.45) & (cable[:, 1] < -0.40)  # a 5 cm hole in the mask
    split = _xyz(cable[~gap])
    kept, _ = cable_cluster(split, 0.02)
    assert kept[1].max() < -0.45  # the tip's piece, though the far piece is larger
    far_plug = np.array([0.0, -0.40, 0.3])
    kept, note = cable_cluster(split, 0.02, plug_tip_m=far_plug)
    assert kept[1].min() > -0.40 and "nearest the plug" in note
