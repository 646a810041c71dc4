"""Projected Gauss-Newton minimisation of the rod's energy (the static equilibrium).

The equilibrium of ``sim.rod_energy``'s E(X) with clamped nodes fixed and nodes kept in front of
the wall (y >= wall_y) is the bound-constrained minimum

    min_X E(X)  s.t.  x_i = p_i (clamped dofs),  y_i >= wall_y (wall nodes).

Each iteration (projected Newton, Bertsekas 1982): the wall's active set is the nodes on the wall
whose energy gradient pushes into it (dE/dy > 0); their y and all clamped dofs are held; the
Newton step H dx = -g on the free dofs comes from one banded Cholesky solve (the exact Hessian,
or its Gauss-Newton form when the exact one is not positive definite); the step is
capped in length, projected onto y >= wall_y and backtracked until the energy drops (Armijo;
below the energy's rounding, ~1e-12 J, until the free forces drop).
Near the solution the steps are full Newton steps and convergence is quadratic, so a warm start
after a small motion of the clamps takes 1-3 iterations.

Converged when the largest free force component |dE/dx| is below the tolerance [N]. The contact
force of the wall on node i is dE/dy_i on the active nodes (>= 0, along +y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from sim import rod_kernels
from sim.rod_energy import KD, BandedHessian, Bending, Stretch, StretchEval

#: Energy changes below this (x (1 + |E| / J)) are rounding of the stiff stretch terms' sum [J].
ENERGY_NOISE_J = 1e-12


@dataclass(frozen=True)
class Evaluation:
    """E_internal(X) [J] (stretch + bending, gravity apart), dE/dX (n, 3) [N], stretch terms."""

    energy_j: float
    gradient: np.ndarray
    stretch: StretchEval


@dataclass
class Problem:
    """Everything the minimisation needs; rebuilt by the rod when clamps or masses change."""

    stretch: Stretch
    bending: Bending
    hessian: BandedHessian
    ab_constant: np.ndarray
    gravity_gradient: np.ndarray  # -m_i g, shape (n, 3) [N]
    fixed: np.ndarray  # (3n,) clamped dofs
    wall_y_m: float | None
    wall_nodes: np.ndarray  # (n,) bool: nodes the wall acts on
    max_step_m: float

    def evaluate(self, X: np.ndarray, stretch: StretchEval | None = None) -> Evaluation:
        """Energy and gradient at X (``stretch``: its stretch terms, when already known)."""
        s = self.stretch.evaluate(X) if stretch is None else stretch
        e_bend, g_bend = self.bending.energy_and_gradient(X)
        return Evaluation(s.energy_j + e_bend, s.gradient + g_bend + self.gravity_gradient, s)

    def hessian_times(self, s: StretchEval, exact: bool, V: np.ndarray) -> np.ndarray:
        """H @ V for node displacements V (n, 3), from the terms (not the band)."""
        a, b = s.block_coefficients(exact)
        dV = V[1:] - V[:-1]
        f = a[:, None] * s.u * np.einsum("ij,ij->i", s.u, dV)[:, None] + b[:, None] * dV
        y = self.bending.hessian_nodes @ V
        y[:-1] -= f
        y[1:] += f
        return y

    def energy_change_j(
        self, X: np.ndarray, old: Evaluation, X_new: np.ndarray, new: Evaluation
    ) -> float:
        """E(X_new) - E(X), gravity computed from the difference (no cancellation of the large
        potential energies)."""
        return new.energy_j - old.energy_j + float(np.sum(self.gravity_gradient * (X_new - X)))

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
    gradient: np.ndarray  # dE/dX at X, all dofs (n, 3) [N]
    wall_active: np.ndarray  # (n,) bool
    iterations: int
    residual_n: float
    converged: bool
    stretch: StretchEval | None  # the stretch terms at X (a warm start), from the numpy path


def _free_gradient(
    problem: Problem, X: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    active = problem.wall_active(X, g)
    fixed = problem.fixed
    if active.any():
        fixed = fixed.copy()
        fixed[3 * np.flatnonzero(active) + 1] = True
    gf = g.ravel().copy()
    gf[fixed] = 0.0
    return gf, fixed, active


def _solve(
    problem: Problem,
    ev: Evaluation,
    rhs: np.ndarray,
    fixed: np.ndarray,
    lift: np.ndarray | None = None,
) -> np.ndarray | None:
    """dx with H dx = rhs on the free dofs (dx = 0 on the fixed ones), H the exact Hessian or,
    when that is not positive definite, its Gauss-Newton form, regularised if need be. With
    ``lift`` (prescribed moves of the fixed dofs, (n, 3)) the rhs becomes rhs - H lift. None
    when no attempt gives a finite solution."""
    scale = float(problem.ab_constant[KD].max()) + float(problem.stretch.k.max())
    attempts = ((True, 1e-12), (False, 1e-12), (False, 1e-8), (False, 1e-5))
    for exact, relative in attempts:
        ab = problem.hessian.assemble(problem.ab_constant, ev.stretch, exact, relative * scale)
        b = rhs
        if lift is not None:
            b = rhs - problem.hessian_times(ev.stretch, exact, lift).ravel()
            b[fixed] = 0.0
        _, dx, info = lapack.dpbsv(problem.hessian.hold(ab, fixed), b, lower=0, overwrite_ab=1)
        if info == 0 and np.isfinite(dx).all():
            return dx.reshape(-1, 3)
    return None


def predict(
    problem: Problem, X_old: np.ndarray, X_held: np.ndarray, old_stretch: StretchEval | None = None
) -> np.ndarray:
    """A warm start after the clamps moved from their places in ``X_old`` to those in
    ``X_held``: the free nodes follow by the linearised response at X_old,
    dx_free = -H_ff^-1 (g_f + H_fc dx_c). X_held (the clamped nodes simply moved) when the
    linearisation is out of its depth (a free node would move 10x more than the clamps plus
    a segment's fifth). ``old_stretch``: the stretch terms at X_old if known."""
    lift = X_held - X_old
    moved = float(np.abs(lift).max())
    if moved == 0.0:
        return X_held
    ev = problem.evaluate(X_old, old_stretch)
    gf, fixed, _ = _free_gradient(problem, X_old, ev.gradient)
    dx = _solve(problem, ev, -gf, fixed, lift)
    if dx is None or not float(np.abs(dx).max()) <= 10.0 * moved + 0.4 * problem.max_step_m:
        return X_held
    return problem.project(X_held + dx)


def _line_search(
    problem: Problem, X: np.ndarray, ev: Evaluation, dx: np.ndarray
) -> tuple[np.ndarray, Evaluation] | None:
    longest = float(np.sqrt(np.einsum("ij,ij->i", dx, dx).max()))
    if longest > problem.max_step_m:
        dx = dx * (problem.max_step_m / longest)
    alpha, residual = 1.0, None
    for _ in range(30):
        X_new = problem.project(X + alpha * dx)
        new = problem.evaluate(X_new)
        slope = float(np.sum(ev.gradient * (X_new - X)))
        change = problem.energy_change_j(X, ev, X_new, new)
        if change <= 1e-4 * slope:
            return X_new, new
        if abs(change) < ENERGY_NOISE_J * (1.0 + abs(ev.energy_j)):  # below rounding: forces
            if residual is None:
                residual = np.abs(_free_gradient(problem, X, ev.gradient)[0]).max()
            if np.abs(_free_gradient(problem, X_new, new.gradient)[0]).max() < residual:
                return X_new, new
        alpha *= 0.5
    return None


def minimize(
    problem: Problem,
    X_old: np.ndarray,
    X_held: np.ndarray,
    max_iterations: int,
    tolerance_n: float,
    old_stretch: StretchEval | None = None,
) -> SolveResult:
    """:func:`minimize_numpy`, compiled (``sim.rod_kernels``: the same iteration, without the
    GIL). ``old_stretch`` is not needed there; the result carries no stretch terms."""
    b, h = problem.bending, problem.hessian
    if b.D.shape[0] == 0:  # no bending row at all (a two-node rod): the reference handles it
        return minimize_numpy(problem, X_old, X_held, max_iterations, tolerance_n, old_stretch)
    X, g, active, iterations, residual, _, _, _ = rod_kernels.minimize(
        np.ascontiguousarray(X_old, dtype=float),
        np.ascontiguousarray(X_held, dtype=float),
        int(max_iterations),
        float(tolerance_n),
        problem.stretch.L,
        problem.stretch.k,
        b.D,
        b.k,
        np.ascontiguousarray(b.tau),
        b.DtK,
        problem.gravity_gradient,
        problem.ab_constant,
        h.flat,
        h.entry_a,
        h.entry_b,
        h.sign,
        h.entry_delta,
        b.hessian_nodes,
        problem.fixed,
        problem.wall_y_m is not None,
        0.0 if problem.wall_y_m is None else float(problem.wall_y_m),
        problem.wall_nodes,
        float(problem.max_step_m),
    )
    return SolveResult(
        X, g, active, int(iterations), float(residual), residual <= tolerance_n, None
    )


def minimize_numpy(
    problem: Problem,
    X_old: np.ndarray,
    X_held: np.ndarray,
    max_iterations: int,
    tolerance_n: float,
    old_stretch: StretchEval | None = None,
) -> SolveResult:
    """Iterate from the last state ``X_old`` whose clamped nodes are moved to where ``X_held``
    has them (see ``predict``) until converged or ``max_iterations``; never raises."""
    X = problem.project(np.array(X_held, dtype=float))
    if max_iterations > 0:
        X = predict(problem, X_old, X, old_stretch)
    ev = problem.evaluate(X)
    gf, fixed, active = _free_gradient(problem, X, ev.gradient)
    residual = float(np.abs(gf).max())
    iterations = 0
    while residual > tolerance_n and iterations < max_iterations:
        dx = _solve(problem, ev, -gf, fixed)
        found = None if dx is None else _line_search(problem, X, ev, dx)
        iterations += 1
        if found is None:
            break
        step = float(np.abs(found[0] - X).max())
        X, ev = found
        gf, fixed, active = _free_gradient(problem, X, ev.gradient)
        residual = float(np.abs(gf).max())
        if step < 1e-13:
            break
    return SolveResult(
        X, ev.gradient, active, iterations, residual, residual <= tolerance_n, ev.stretch
    )
