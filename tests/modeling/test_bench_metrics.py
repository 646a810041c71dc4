"""The benchmark's geometry against hand-computed values (TrackDLO's metric, the truth section)."""

import numpy as np
import pytest

from sim.harness.model_sim import (
    TruthBoxDetector,
    densify,
    observed_truth,
    point_to_polyline_m,
    symmetric_polyline_distance_m,
)


def test_point_to_polyline_on_a_right_angle():
    line = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    pts = np.array([[0.5, 0.3, 0.0], [1.2, 0.5, 0.0], [-1.0, 0.0, 0.0], [0.5, 0.0, 0.4]])
    np.testing.assert_allclose(point_to_polyline_m(pts, line), [0.3, 0.2, 1.0, 0.4])


def test_symmetric_distance_of_parallel_lines_is_their_offset():
    a = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    b = a + [0.003, 0.0, 0.004]
    assert symmetric_polyline_distance_m(a, b) == pytest.approx(0.005, rel=1e-6)
    assert symmetric_polyline_distance_m(a, a) == pytest.approx(0.0, abs=1e-12)


def test_densify_keeps_the_ends_and_the_step():
    line = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]])
    d = densify(line, 0.002)
    assert len(d) == 51 and np.allclose(d[0], line[0]) and np.allclose(d[-1], line[1])


def test_observed_truth_starts_behind_the_plug_and_stops_at_the_observed_y():
    y = np.linspace(-0.59, -0.09, 51)  # 1 cm nodes from the plug's tip
    line = np.stack([np.zeros_like(y), y, np.zeros_like(y)], axis=1)
    part = observed_truth(line, plug_length_m=0.05, y_hi_m=-0.30)
    assert part[0, 1] == pytest.approx(-0.54) and part[-1, 1] == pytest.approx(-0.29)


def test_truth_box_covers_the_projected_points_with_a_margin():
    det = TruthBoxDetector(np.array([[100.0, 50.0], [300.0, 200.0], [-5.0, 10.0]]), 640, 480)
    (box,) = det.detect(np.zeros((480, 640, 3), np.uint8))
    assert box.box_uv == (88.0, 38.0, 312.0, 212.0)
    assert TruthBoxDetector(np.array([[-10.0, -10.0]]), 640, 480).detect(None) == []
