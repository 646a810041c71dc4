"""The two-plane least squares (eqs. 2, 3) against known quadratics and finite differences."""

import numpy as np
import pytest

from modeling.clouds import A_TRUE, B_TRUE, quad, quadratic_cloud
from service.modeling.polyfit import fit_two_planes


def _fit(points):
    return fit_two_planes(np.ascontiguousarray(np.asarray(points, dtype=float).T))


def test_exact_quadratic_recovers_the_paper_coefficients():
    fit = _fit(quadratic_cloud(noise_m=0.0).astype(float))
    a, b = fit.paper_coefficients()
    np.testing.assert_allclose(a, A_TRUE, atol=1e-4)  # float32 points: ~1e-7 m rounding
    np.testing.assert_allclose(b, B_TRUE, atol=1e-4)
    assert fit.residual_rms_m < 1e-6


@pytest.mark.parametrize("seed", range(5))
def test_noisy_quadratic_recovers_the_curve_within_the_noise(seed):
    noise = 0.002
    pts = quadratic_cloud(noise_m=noise, n=3000, seed=seed)
    fit = _fit(pts)
    y = np.linspace(-0.55, -0.15, 50)
    model = fit.evaluate(y)
    # the curve (not the coefficients, which trade off) is within a few σ/√N of the truth
    assert np.abs(model[:, 0] - quad(A_TRUE, y)).max() < 0.001
    assert np.abs(model[:, 2] - quad(B_TRUE, y)).max() < 0.001
    # residual RMS of independent x and z noise: σ √2
    assert fit.residual_rms_m == pytest.approx(noise * np.sqrt(2), rel=0.1)


def test_the_paper_form_evaluates_like_the_centred_form():
    fit = _fit(quadratic_cloud(a=[0.3, -1.2, 2.0], b=[-0.2, 0.4, -3.0], seed=3))
    a, b = fit.paper_coefficients()
    y = np.linspace(-0.55, -0.15, 7)
    np.testing.assert_allclose(fit.evaluate(y)[:, 0], quad(a, y), atol=1e-12)
    np.testing.assert_allclose(fit.evaluate(y)[:, 2], quad(b, y), atol=1e-12)


def test_residuals_match_explicit_residuals():
    pts = quadratic_cloud(noise_m=0.004, seed=7).astype(float)
    fit = _fit(pts)
    r = pts[:, [0, 2]] - fit.evaluate(pts[:, 1])[:, [0, 2]]
    assert fit.rms_x_m == pytest.approx(np.sqrt(np.mean(r[:, 0] ** 2)), rel=1e-6)
    assert fit.rms_z_m == pytest.approx(np.sqrt(np.mean(r[:, 1] ** 2)), rel=1e-6)


def test_a_cubic_is_seen_by_the_cubic_fit_only():
    rng = np.random.default_rng(0)
    y = rng.uniform(-0.5, -0.1, 2000)
    x = 0.1 + 8.0 * (y + 0.3) ** 3  # inflection at y = -0.3, the middle
    fit = _fit(np.stack([x, y, np.zeros_like(y)], axis=1))
    assert fit.cubic_rms_x_m < 1e-9 < fit.rms_x_m
    u0 = -0.3 - fit.center_m
    assert fit.inflection_x_u == pytest.approx(u0 / fit.scale_m, abs=1e-6)


@pytest.mark.parametrize(
    "a, b",
    [
        ([0.1, 0.5, 2.5], [0.0, -1.0, -4.0]),  # sharpest at an end of the extent
        ([0.0, 1.0, 3.0], [0.0, 2.8, 8.0]),  # sharpest inside (z' = 0 at y = -0.175)
    ],
)
def test_curvature_against_finite_differences(a, b):
    fit = _fit(quadratic_cloud(a=a, b=b, noise_m=0.0))
    y = np.linspace(-0.55, -0.15, 4001)
    r = fit.evaluate(y)
    d1 = np.gradient(r, y, axis=0)
    d2 = np.gradient(d1, y, axis=0)
    kappa_fd = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
    np.testing.assert_allclose(fit.curvature_per_m(y)[5:-5], kappa_fd[5:-5], rtol=1e-4)
    dense = fit.curvature_per_m(y).max()  # checked against the differences just above
    assert fit.max_curvature_per_m(-0.55, -0.15) == pytest.approx(dense, rel=1e-6)


def test_the_fit_matches_lstsq_far_from_the_origin():
    # world rows are used unshifted: a cloud near the box's corner keeps millimetre residuals
    pts = quadratic_cloud(a=[1.4, 0.1, 0.2], b=[1.8, -0.6, -0.8], noise_m=0.001, seed=4)
    pts = pts.astype(float)
    fit = _fit(pts)
    V = np.vander(pts[:, 1], 3, increasing=True)
    for k, (coef, rms) in enumerate(
        ((fit.paper_coefficients()[0], fit.rms_x_m), (fit.paper_coefficients()[1], fit.rms_z_m))
    ):
        v = pts[:, 2 * k]
        c = np.linalg.lstsq(V, v, rcond=None)[0]
        np.testing.assert_allclose(coef, c, rtol=1e-6, atol=1e-9)
        assert rms == pytest.approx(np.sqrt(np.mean((v - V @ c) ** 2)), rel=1e-6)


@pytest.mark.parametrize("window", [0.05, 0.15, 0.3])
def test_the_tip_refit_is_the_least_squares_quadratic_of_the_window(window):
    pts = quadratic_cloud(noise_m=0.002, n=3000, seed=5).astype(float)
    fit = fit_two_planes(np.ascontiguousarray(pts.T), tip_window_m=window, tip_min_points=8)
    y0 = pts[:, 1].min()
    near = pts[pts[:, 1] <= y0 + window]
    (x0, dx), (z0, dz) = fit.tip_local
    for v, value, slope in ((near[:, 0], x0, dx), (near[:, 2], z0, dz)):
        c = np.polynomial.polynomial.polyfit(near[:, 1] - y0, v, 2)  # an independent solver
        assert value == pytest.approx(c[0], abs=1e-9)
        assert slope == pytest.approx(c[1], abs=1e-7)


def test_no_tip_refit_without_a_window_or_points():
    pts = np.ascontiguousarray(quadratic_cloud(n=500).astype(float).T)
    assert fit_two_planes(pts).tip_local is None
    assert fit_two_planes(pts, tip_window_m=0.0001, tip_min_points=50).tip_local is None


@pytest.mark.parametrize("count", [2, 3, 10, 41])
def test_samples_lie_on_the_curve_and_tangents_are_its_finite_differences(count):
    fit = _fit(quadratic_cloud(noise_m=0.002, n=2000, seed=3).astype(float))
    pts, tangents = fit.samples_and_tangents(count)
    lo, hi = fit.center_m - fit.scale_m, fit.center_m + fit.scale_m
    y = np.linspace(lo, hi, count)
    np.testing.assert_allclose(pts, fit.evaluate(y), atol=1e-12)
    h = 1e-6  # central difference of the curve, towards smaller y
    fd = (fit.evaluate(y - h) - fit.evaluate(y + h)) / (2 * h)
    fd /= np.linalg.norm(fd, axis=1, keepdims=True)
    np.testing.assert_allclose(tangents, fd, atol=1e-8)
    assert np.all(tangents[:, 1] < 0)
