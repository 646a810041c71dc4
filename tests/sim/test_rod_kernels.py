"""The compiled rod minimisation against the numpy reference (``rod_solver.minimize_numpy``),
and its banded Cholesky solve against a dense solve."""

from __future__ import annotations

import numpy as np
import pytest

from sim import rod_kernels, rod_solver
from sim.cable import PROFILES
from sim.rod import Clamp, Rod


def test_the_band_solve_matches_a_dense_solve_and_refuses_an_indefinite_matrix():
    rng = np.random.default_rng(3)
    N, KD = 30, rod_kernels.KD
    A = rng.normal(size=(N, N))
    H = A @ A.T + N * np.eye(N)
    H[np.abs(np.subtract.outer(np.arange(N), np.arange(N))) > KD] = 0.0  # banded, still SPD
    H += N * np.eye(N)
    ab = np.zeros((KD + 1, N))
    for c in range(N):
        for r in range(max(0, c - KD), c + 1):
            ab[KD + r - c, c] = H[r, c]
    b = rng.normal(size=N)
    x, ok = rod_kernels._band_solve(ab.copy(), b)
    assert ok
    np.testing.assert_allclose(x, np.linalg.solve(H, b), rtol=1e-10, atol=1e-12)
    ab[KD, 5] = -1.0  # a negative pivot: not positive definite
    assert not rod_kernels._band_solve(ab, b)[1]


def _walk(rod: Rod, minimize, steps: int) -> tuple[np.ndarray, list[int]]:
    """A gripper clamp dragged along a curve towards the wall, a mass hung on the plug half way;
    the positions after each update and the iterations."""
    import sim.rod as rod_module

    saved = rod_module.minimize
    rod_module.minimize = minimize
    try:
        rod.solve_static()
        wall_y = float(rod.positions_m[:, 1].min()) - 0.01
        rod.set_wall(wall_y)
        k = int(np.argmin(np.abs(rod.arc_length_m - 0.3)))
        start, tangent = rod.positions_m[k], rod.tangent(k)
        out, iterations = [], []
        for i in range(steps):
            t = 0.005 * i
            p = start + [0.05 * np.sin(3 * t), -0.2 * t, 0.04 * t]
            rod.set_clamp("gripper", Clamp(k, p, tangent=tangent))
            if i == steps // 2:
                rod.add_point_mass("load", 0, 0.08)
            iterations.append(rod.update().iterations)
            out.append(rod.positions_m)
        assert rod.solve_static().converged
        out.append(rod.positions_m)  # the equilibrium at the end of the walk
        return np.array(out), iterations, wall_y
    finally:
        rod_module.minimize = saved


def _rod(profile: str) -> Rod:
    rod = Rod(PROFILES[profile], 41)
    rod.set_shape(np.array([[0.0, -0.55, 0.0], [0.3, -0.3, -0.2], [0.6, 0.0, 0.0]]))
    rod.set_clamp("anchor", Clamp(rod.n_nodes - 1, rod.positions_m[-1]))
    return rod


@pytest.mark.parametrize("profile", ["power", "hdmi"])
def test_the_compiled_minimisation_follows_the_numpy_reference(profile):
    X_ref, it_ref, wall_y = _walk(_rod(profile), rod_solver.minimize_numpy, 120)
    X, it, _ = _walk(_rod(profile), rod_solver.minimize, 120)
    # step by step alike, to rounding, while the updates converge; an update stopped at its
    # iteration cap before convergence may take another path from a rounding's difference
    assert it[:10] == it_ref[:10]
    np.testing.assert_allclose(X[:10], X_ref[:10], atol=1e-8)
    np.testing.assert_allclose(X[-1], X_ref[-1], atol=1e-7)  # the same equilibrium
    assert np.sum(X_ref[-1, :, 1] <= wall_y + 1e-9) >= 3  # the walk pressed nodes onto the wall
