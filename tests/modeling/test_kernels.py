"""The compiled sums of the fit against the definitions written out with numpy."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from service.modeling.kernels import (
    CENTER,
    COEF_X,
    COEF_Z,
    RMS,
    SCALE,
    TIP_OK,
    fit_pass,
    power_sums,
    residual_sums,
    solve_small,
)


def _cloud(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    y = rng.uniform(-0.6, -0.1, n)
    return np.stack([0.1 + 0.3 * y + rng.normal(0, 0.002, n), y, 0.2 - y * y]), rng


def test_power_sums_are_the_sums_they_name():
    xyz, _ = _cloud()
    center, scale, h = -0.35, 0.25, 0.6
    s = power_sums(xyz, center, scale, h)
    x, y, z = xyz
    u = (y - center) / scale
    near = u <= h - 1.0
    v = (u[near] + 1.0) / h
    want = [len(u), *(np.sum(u**k) for k in range(1, 7))]
    want += [np.sum(u**k * x) for k in range(4)] + [np.sum(u**k * z) for k in range(4)]
    want += [np.sum(x * x), np.sum(z * z)]
    want += [np.sum(v**k) for k in range(5)]
    want += [np.sum(v**k * x[near]) for k in range(3)] + [np.sum(v**k * z[near]) for k in range(3)]
    want += [near.sum()]
    np.testing.assert_allclose(s, want, rtol=1e-11, atol=1e-11)
    assert 0 < s[28] < len(u)


def test_no_tip_window_sums_nothing_near_the_tip():
    xyz, _ = _cloud()
    s = power_sums(xyz, -0.35, 0.25, 0.0)
    assert s[28] == 0 and not np.any(s[17:28])


def test_residual_sums_vanish_on_exact_curves_and_equal_the_noise_otherwise():
    n = 4000
    rng = np.random.default_rng(1)
    u = rng.uniform(-1, 1, n)
    center, scale = -0.3, 0.2
    quad = np.array([[0.1, 0.02, -0.03], [0.5, -0.1, 0.04]])
    cubic = np.array([[0.1, 0.02, -0.03, 0.01], [0.5, -0.1, 0.04, -0.02]])
    x = quad[0, 0] + u * (quad[0, 1] + u * quad[0, 2])
    z = cubic[1, 0] + u * (cubic[1, 1] + u * (cubic[1, 2] + u * cubic[1, 3]))
    noise = rng.normal(0, 0.003, n)
    xyz = np.stack([x + noise, center + scale * u, z])
    r = residual_sums(xyz, center, scale, quad, cubic)
    assert r[0] == np.sum(noise**2) or abs(r[0] - np.sum(noise**2)) < 1e-12
    assert r[3] < 1e-25  # z is the cubic exactly
    np.testing.assert_allclose(r[1], np.sum((cubic[1, 3] * u**3) ** 2), rtol=1e-9)
    np.testing.assert_allclose(r[2], np.sum((noise - cubic[0, 3] * u**3) ** 2), rtol=1e-9)


@pytest.mark.parametrize("m", [3, 4])
def test_solve_small_recovers_a_known_solution(m):
    rng = np.random.default_rng(m)
    u = rng.uniform(-1, 1, 500)
    gram = np.array([[np.sum(u ** (i + j)) for j in range(m)] for i in range(m)])
    x_true = rng.normal(0, 1, (m, 2))
    rhs = gram @ x_true
    assert solve_small(gram.copy(), rhs)
    np.testing.assert_allclose(rhs, x_true, rtol=1e-10, atol=1e-12)


def test_solve_small_pivots_on_a_zero_leading_entry():
    gram = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    rhs = np.array([[1.0, 2.0], [3.0, 4.0], [2.0, 6.0]])
    assert solve_small(gram, rhs)
    np.testing.assert_allclose(rhs, [[3.0, 4.0], [1.0, 2.0], [1.0, 3.0]])


@pytest.mark.parametrize("distinct", [1, 2])
def test_solve_small_reports_too_few_distinct_abscissae(distinct):
    """A quadratic through points at fewer than 3 distinct u is not determined."""
    u = np.repeat(np.linspace(0.1, 0.9, distinct), 50)
    gram = np.array([[np.sum(u ** (i + j)) for j in range(3)] for i in range(3)])
    assert not solve_small(gram, np.ones((3, 2)))


def test_fit_pass_gives_no_tip_refit_when_the_window_holds_two_distinct_y():
    """20 points at two y values in the tip's window: the window's quadratic is undetermined,
    so there is no refit (the tip falls back to the whole-cloud curve), and the whole-cloud
    quadratics still recover the curve the points lie on."""
    y = np.concatenate([np.repeat([-0.50, -0.49], 10), np.linspace(-0.2, 0.0, 200)])
    xyz = np.ascontiguousarray(np.stack([0.1 + 0.3 * y + y * y, y, 0.2 - 0.5 * y]))
    out = fit_pass(xyz, 0.05, 8)
    assert out[TIP_OK] == 0.0
    center, scale = out[CENTER], out[SCALE]
    assert center == pytest.approx(-0.25) and scale == pytest.approx(0.25)
    # x = 0.1 + 0.3 y + y² in u = (y - c) / s: coefficients of 1, u, u²
    want_x = [0.1 + 0.3 * center + center**2, (0.3 + 2 * center) * scale, scale**2]
    np.testing.assert_allclose(out[COEF_X : COEF_X + 3], want_x, atol=1e-12)
    np.testing.assert_allclose(
        out[COEF_Z : COEF_Z + 3], [0.2 - 0.5 * center, -0.5 * scale, 0.0], atol=1e-12
    )
    assert out[RMS] < 1e-12 and out[RMS + 1] < 1e-12


_WARM_CHECK = """
import numpy as np
from modeling.clouds import quadratic_cloud
from service.modeling import kernels, prepare_kernels
from service.modeling.config import ModelingConfig
from service.modeling.model import fit_cable

kernels.warm_up()
dispatchers = [f for m in (kernels, prepare_kernels) for f in vars(m).values()
               if hasattr(f, "signatures") and hasattr(f, "py_func")]
before = {f.__name__: len(f.signatures) for f in dispatchers}
cfg = ModelingConfig()
pts = quadratic_cloud(noise_m=0.001, n=2000)
hint, axis = np.array([0.0, -0.6, 0.3]), np.array([0.0, -1.0, 0.0])
for cloud in (pts, pts.astype(np.float64)):
    assert fit_cable(cloud, cfg).valid
    fit_cable(cloud, cfg, "hdmi", hint, None, axis)
after = {f.__name__: len(f.signatures) for f in dispatchers}
assert after == before, {k: (before[k], after[k]) for k in before if before[k] != after[k]}
"""


def test_warm_up_compiles_every_type_a_fit_uses():
    """After warm_up no fit compiles anything (a compile on the service's loop takes seconds):
    float32 and float64 clouds, with and without perception's plug tip and axis. In a fresh
    interpreter, so that no other test has compiled a type warm_up forgot."""
    tests = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tests.parent), str(tests)])}
    run = subprocess.run(
        [sys.executable, "-c", _WARM_CHECK], env=env, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr[-2000:]
