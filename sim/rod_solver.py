"""Projected Gauss-Newton minimisation of the rod's energy (the static equilibrium).

The equilibrium of ``sim.rod_energy``'s E(X) with clamped nodes fixed and nodes kept in front of
the wall (y >= wall_y) is the bound-constrained minimum

    min_X E(X)  s.t.  x_i = p_i (clamped dofs),  y_i >= wall_y (wall nodes).

Each iteration (projected Newton, Bertsekas 1982): the wall's active set is the nodes on the wall
whose energy gradient pushes into it (dE/dy > 0); their y and all clamped dofs are held; the
Gauss-Newton step H dx = -g on the free dofs comes from one banded Cholesky solve; the step is
capped in length, projected onto y >= wall_y and backtracked until the energy drops (Armijo).
Near the solution the steps are full Newton steps and convergence is quadratic, so a warm start
after a small motion of the clamps takes 1-3 iterations.

Converged when the largest free force component |dE/dx| is below the tolerance [N]. The contact
force of the wall on node i is dE/dy_i on the active nodes (>= 0, along +y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from sim.rod_energy import KD, BandedHessian, Bending, Stretch


@dataclass
class Problem:
    """Everything the minimisation needs; rebuilt by the rod when clamps or masses change."""

    stretch: Stretch
    bending: Bending
    hessian: BandedHessian
    ab_constant: np.ndarray
    gravity_gradient: np.ndarray      # -m_i g, shape (n, 3) [N]
    fixed: np.ndarray                 # (3n,) clamped dofs
    wall_y_m: float | None
    wall_nodes: np.ndarray            # (n,) bool: nodes the wall acts on
    max_step_m: float

    def energy_change_j(self, X: np.ndarray, X_new: np.ndarray) -> float:
        """E(X_new) - E(X), with the gravity part computed from the difference (no cancellation
        of large potential energies)."""
        internal = (self.stretch.energy_j(X_new) + self.bending.energy_j(X_new)
                    - self.stretch.energy_j(X) - self.bending.energy_j(X))
        return internal + float(np.sum(self.gravity_gradient * (X_new - X)))

    def gradient(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g, K = self.stretch.gradient_and_blocks(X)
        return g + self.bending.gradient(X) + self.gravity_gradient, K

    def wall_active(self, X: np.ndarray, g: np.ndarray) -> np.ndarray:
        if self.wall_y_m is None:
            return np.zeros(X.shape[0], dtype=bool)
        return self.wall_nodes & (X[:, 1] <= self.wall_y_m + 1e-12) & (g[:, 1] > 0.0)

    def project(self, X: np.ndarray) -> np.ndarray:
        if self.wall_y_m is not None:
            y = X[:, 1]
            X[:, 1] = np.where(self.wall_nodes & (y < self.wall_y_m), self.wall_y_m, y)
        return X


@dataclass(frozen=True)
class SolveResult:
    X: np.ndarray
    gradient: np.ndarray       # dE/dX at X, all dofs (n, 3) [N]
    wall_active: np.ndarray    # (n,) bool
    iterations: int
    residual_n: float
    converged: bool


def _free_gradient(problem: Problem, X: np.ndarray, g: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    active = problem.wall_active(X, g)
    fixed = problem.fixed.copy()
    fixed[3 * np.flatnonzero(active) + 1] = True
    gf = g.ravel().copy()
    gf[fixed] = 0.0
    return gf, fixed, active


def _newton_step(problem: Problem, K: np.ndarray, gf: np.ndarray, fixed: np.ndarray
                 ) -> np.ndarray | None:
    """Solve H dx = -g on the free dofs; None when the matrix is not positive definite even
    after regularisation."""
    scale = float(np.max(problem.ab_constant[KD])) + float(np.max(problem.stretch.k))
    for regularization in (1e-12 * scale, 1e-8 * scale, 1e-5 * scale):
        ab = problem.hessian.assemble(problem.ab_constant, K, fixed, regularization)
        _, dx, info = lapack.dpbsv(ab, -gf, lower=0, overwrite_ab=1, overwrite_b=0)
        if info == 0 and np.all(np.isfinite(dx)):
            return dx.reshape(-1, 3)
    return None


def _line_search(problem: Problem, X: np.ndarray, dx: np.ndarray, g: np.ndarray
                 ) -> np.ndarray | None:
    longest = float(np.max(np.linalg.norm(dx, axis=1)))
    if longest > problem.max_step_m:
        dx = dx * (problem.max_step_m / longest)
    alpha = 1.0
    for _ in range(30):
        X_new = problem.project(X + alpha * dx)
        slope = float(np.sum(g * (X_new - X)))
        if problem.energy_change_j(X, X_new) <= 1e-4 * slope:
            return X_new
        alpha *= 0.5
    return None


def minimize(problem: Problem, X: np.ndarray, max_iterations: int, tolerance_n: float
             ) -> SolveResult:
    """Iterate from X (warm start) until converged or ``max_iterations``; never raises."""
    X = problem.project(np.array(X, dtype=float))
    g, K = problem.gradient(X)
    gf, fixed, active = _free_gradient(problem, X, g)
    residual = float(np.max(np.abs(gf)))
    iterations = 0
    while residual > tolerance_n and iterations < max_iterations:
        dx = _newton_step(problem, K, gf, fixed)
        X_new = None if dx is None else _line_search(problem, X, dx, g)
        iterations += 1
        if X_new is None:
            break
        step = float(np.max(np.abs(X_new - X)))
        X = X_new
        g, K = problem.gradient(X)
        gf, fixed, active = _free_gradient(problem, X, g)
        residual = float(np.max(np.abs(gf)))
        if step < 1e-13:
            break
    return SolveResult(X, g, active, iterations, residual, residual <= tolerance_n)
