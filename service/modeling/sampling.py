"""Samples along the model and their arc lengths from the plug's tip (paper III-C, III-D)."""

from __future__ import annotations

import math

import numpy as np

from service.modeling.polyfit import TwoPlaneFit


def sample_along_y(fit: TwoPlaneFit, count: int) -> tuple[np.ndarray, np.ndarray]:
    """((count, 3) points of the model at ``count`` y values spaced uniformly over the observed
    extent (the fit's), ordered from the tip: p1 at the smallest y (the wall's side, the end the
    plug is on), p_N at the largest; (count, 3) the unit tangents there, towards the tip)."""
    return fit.samples_and_tangents(count)


def arc_lengths_m(samples_m: np.ndarray, plug_length_m: float) -> np.ndarray:
    """(N,) distance along the cable from the plug's tip to each sample [m].

    The paper's eq. 4, d_s = Σ_{i=1}^{s} l_i with l_i = |p_{i+1} - p_i|, is the polyline length
    from p1 to p_{s+1}. We measure from the ``cable_tip`` origin, the plug's tip, which lies
    ``plug_length_m`` beyond p1 along the tangent, so that the profile's [d_min, d_max] bounds
    the lever arm between the grasp and the point the controller aligns:
    d[0] = plug_length_m, d[k] = plug_length_m + Σ_{i<k} |p_{i+1} - p_i|.
    """
    d, total = [plug_length_m], plug_length_m
    points = samples_m.tolist()  # ten points: plain floats beat numpy's per-call overhead
    for a, b in zip(points, points[1:], strict=False):
        total += math.dist(a, b)
        d.append(total)
    return np.array(d)
