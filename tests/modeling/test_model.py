"""The whole model against analytic truth: tip frame, samples, arc lengths, grasp, bad input."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modeling.clouds import A_TRUE, B_TRUE, polyline_cloud, quad, quadratic_cloud
from schemas.base import Header
from service.config import ServiceConfig
from service.modeling.model import fit_cable, to_message

CFG = ServiceConfig().modeling
Y_LO, Y_HI = -0.55, -0.15


def _truth_point(y):
    return np.array([quad(A_TRUE, y), y, quad(B_TRUE, y)])


def _truth_out_direction(y):
    d = -np.array([A_TRUE[1] + 2 * A_TRUE[2] * y, 1.0, B_TRUE[1] + 2 * B_TRUE[2] * y])
    return d / np.linalg.norm(d)


def _angle_deg(u, v):
    return np.degrees(np.arccos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1)))


def test_tip_frame_against_the_analytic_end_and_derivative():
    pts = quadratic_cloud(noise_m=0.0015, n=4000)
    fit = fit_cable(pts, CFG, "power")
    assert fit.valid, fit.reason
    y1 = float(pts[:, 1].min())
    plug = CFG.profiles["power"].plug_length_m
    t = _truth_out_direction(y1)
    truth_origin = _truth_point(y1) + plug * t
    T = fit.T_world_tip
    assert np.linalg.norm(T[:3, 3] - truth_origin) < 0.003
    assert _angle_deg(T[:3, 0], t) < 1.0
    assert T[1, 0] < 0  # x points towards the wall (-y)
    assert abs(T[2, 1]) < 1e-9  # roll rule: y horizontal
    assert T[2, 2] > 0  # z up-ish


def test_samples_are_uniform_in_y_from_the_tip():
    pts = quadratic_cloud(noise_m=0.001)
    fit = fit_cable(pts, CFG)
    y = fit.samples_m[:, 1]
    assert len(y) == CFG.sample_count
    assert y[0] == pytest.approx(pts[:, 1].min(), abs=1e-6)
    assert y[-1] == pytest.approx(pts[:, 1].max(), abs=1e-6)
    np.testing.assert_allclose(np.diff(y), (y[-1] - y[0]) / (len(y) - 1), rtol=1e-9)


def _analytic_arc_length(y0, y1, n=200_001):
    """∫ |r'(y)| dy by the trapezoidal rule on a fine grid (independent of the model)."""
    y = np.linspace(y0, y1, n)
    speed = np.sqrt((A_TRUE[1] + 2 * A_TRUE[2] * y) ** 2 + 1 + (B_TRUE[1] + 2 * B_TRUE[2] * y) ** 2)
    return float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(y)))


def test_arc_lengths_converge_to_the_arc_length_integral():
    pts = quadratic_cloud(noise_m=0.0, n=4000)
    y0, y1 = float(pts[:, 1].min()), float(pts[:, 1].max())
    plug = CFG.profiles["power"].plug_length_m
    truth = plug + _analytic_arc_length(y0, y1)
    errors = []
    for n in (3, 5, 10, 40, 160):
        fit = fit_cable(pts, CFG.model_copy(update={"sample_count": n}))
        assert fit.arc_lengths_m[0] == pytest.approx(plug)
        assert np.all(np.diff(fit.arc_lengths_m) > 0)
        errors.append(truth - fit.arc_lengths_m[-1])
    assert all(e >= -1e-6 for e in errors)  # a polyline is never longer than the curve
    assert all(b < a for a, b in zip(errors, errors[1:], strict=False))
    assert errors[-1] < 1e-5  # second order: error ~ 1/N²


@pytest.mark.parametrize("profile", ["power", "hdmi"])
def test_grasp_is_the_sample_nearest_the_middle_of_the_window(profile):
    fit = fit_cable(quadratic_cloud(noise_m=0.001), CFG, profile)
    p = CFG.profiles[profile]
    d = fit.arc_lengths_m
    inside = [k for k in range(1, len(d)) if p.d_min_m <= d[k] <= p.d_max_m]
    assert inside, d
    best = min(inside, key=lambda k: abs(d[k] - 0.5 * (p.d_min_m + p.d_max_m)))
    assert fit.grasp_index == best
    assert fit.grasp_arc_length_m == pytest.approx(d[best])
    np.testing.assert_allclose(fit.T_world_grasp[:3, 3], fit.samples_m[best])


def test_ee_grasp_pose_approaches_from_above_with_fingers_across_the_cable():
    fit = fit_cable(quadratic_cloud(noise_m=0.001), CFG)
    k = fit.grasp_index
    T_ee, T_c = fit.T_world_ee_grasp, fit.T_world_grasp
    y = fit.samples_m[k, 1]
    tangent_to_tip = _truth_out_direction(y)
    assert _angle_deg(T_ee[:3, 0], tangent_to_tip) < 1.0
    assert T_ee[2, 2] < -0.5  # approach along +z of the hand = downwards
    assert abs(T_ee[:3, 1] @ tangent_to_tip) < 0.02  # fingers close across the cable
    # the cable frame is the hand's frame turned half a turn about x
    np.testing.assert_allclose(T_ee[:3, :3], T_c[:3, :3] @ np.diag([1.0, -1.0, -1.0]), atol=1e-9)


def test_no_grasp_sample_keeps_the_tip_valid():
    pts = quadratic_cloud(y_lo=-0.55, y_hi=-0.45)  # 10 cm seen: the plug held after unplugging
    fit = fit_cable(pts, CFG, "power")
    assert fit.valid and fit.grasp_index == -1 and fit.T_world_grasp is None
    assert fit.T_world_tip is not None and "no sample" in fit.reason


def _invalid(points, *words, **kw):
    fit = fit_cable(points, CFG, **kw)
    assert not fit.valid
    assert all(w in fit.reason for w in words), fit.reason
    assert fit.T_world_tip is None and fit.T_world_grasp is None and fit.T_world_ee_grasp is None
    assert np.isfinite(fit.a).all() and np.isfinite(fit.b).all()
    return fit


def test_bad_inputs_give_invalid_models_with_the_reason():
    good = quadratic_cloud()
    _invalid(good[:10], "10 points", "at least 20")
    _invalid(np.empty((0, 3)), "0 points")
    one_y = good.copy()
    one_y[:, 1] = -0.3
    _invalid(one_y, "distinct")
    _invalid(np.repeat(good[:5], 400, axis=0), "5 distinct")
    narrow = quadratic_cloud(y_lo=-0.30, y_hi=-0.28)
    _invalid(narrow, "span", "mm of y")
    for bad in (np.nan, np.inf, -np.inf):
        p = good.copy()
        p[17, 2] = bad
        _invalid(p, "NaN or inf")
    far = good.copy()
    far[:200] += 50.0
    _invalid(far, "outside the workspace box")
    _invalid(good[:, :2], "expected an (N, 3) array")
    _invalid(np.array([["a", "b", "c"]] * 30), "expected an (N, 3) array")
    _invalid(good, "unknown cable profile", profile="usb")


def test_a_few_stray_points_outside_the_box_are_dropped():
    pts = quadratic_cloud()
    pts[:5] = (9.0, 9.0, 9.0)
    fit = fit_cable(pts, CFG)
    assert fit.valid and fit.point_count == len(pts) - 5


@pytest.mark.parametrize("amplitude_m, words", [(0.015, ("S shape", "y-x")), (0.08, ())])
def test_an_s_shape_is_rejected(amplitude_m, words):
    y = np.linspace(-0.55, -0.15, 300)
    x = amplitude_m * np.sin((y + 0.55) / 0.40 * 2 * np.pi)  # one full S across the extent
    pts = polyline_cloud(np.stack([x, y, 0.3 - 0.2 * (y + 0.55) ** 2], axis=1), n=3000)
    _invalid(pts, *words)  # a strong S fails the residual test first


def test_clutter_gives_a_large_residual():
    rng = np.random.default_rng(2)
    pts = quadratic_cloud(n=1500)
    blob = rng.uniform([-0.2, -0.5, 0.0], [0.2, -0.2, 0.4], (500, 3)).astype(np.float32)
    fit = fit_cable(np.vstack([pts, blob]), CFG)
    assert not fit.valid
    assert "RMS" in fit.reason or "fold" in fit.reason, fit.reason


def test_the_message_carries_the_model():
    fit = fit_cable(quadratic_cloud(), CFG)
    msg = to_message(fit, stamp_ns=5, cloud_stamp_ns=3)
    assert msg.valid and msg.cloud_stamp_ns == 3 and msg.header == Header(stamp_ns=5)
    np.testing.assert_allclose(msg.T_world_tip.matrix(), fit.T_world_tip, atol=1e-9)
    bad = to_message(fit_cable(np.empty((0, 3)), CFG), stamp_ns=5, cloud_stamp_ns=3)
    assert not bad.valid and bad.T_world_tip is None and bad.samples_m.shape == (0, 3)


@settings(max_examples=60, deadline=None)
@given(
    a1=st.floats(-1.5, 1.5),
    a2=st.floats(-2.0, 2.0),
    b1=st.floats(-2.0, 2.0),
    b2=st.floats(-3.0, 3.0),
    y_lo=st.floats(-0.6, -0.3),
    length=st.floats(0.08, 0.5),
    noise=st.floats(0.0, 0.004),
    seed=st.integers(0, 2**16),
)
def test_invariants_on_random_single_bend_cables(a1, a2, b1, b2, y_lo, length, noise, seed):
    pts = quadratic_cloud([0.0, a1, a2], [0.3, b1, b2], y_lo, y_lo + length, 800, noise, seed)
    fit = fit_cable(pts, CFG)
    if not fit.valid:
        assert fit.reason and fit.T_world_tip is None
        return
    assert np.isfinite(fit.samples_m).all() and np.isfinite(fit.arc_lengths_m).all()
    assert np.argmin(fit.samples_m[:, 1]) == 0  # the tip is the smallest-y end
    for T in (fit.T_world_tip, fit.T_world_grasp, fit.T_world_ee_grasp):
        if T is None:
            continue
        R = T[:3, :3]
        assert np.isfinite(T).all()
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
    assert fit.T_world_tip[1, 0] < 0  # pointing out of the cable, towards the wall


def test_the_finite_check_sees_any_nan_or_inf_and_skips_absent_frames():
    from service.modeling.model import _all_finite

    T = np.eye(4)
    assert _all_finite(np.zeros((10, 3)), T, None, T)
    for bad in (np.nan, np.inf, -np.inf):
        broken = T.copy()
        broken[1, 3] = bad
        assert not _all_finite(np.zeros((10, 3)), T, broken, None)
        samples = np.zeros((10, 3))
        samples[4, 2] = bad
        assert not _all_finite(samples, T, None, None)
    plus, minus = T.copy(), T.copy()
    plus[0, 3], minus[0, 3] = np.inf, -np.inf  # inf - inf is NaN: still not finite
    assert not _all_finite(plus, minus)
