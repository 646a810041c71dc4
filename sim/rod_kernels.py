"""The rod's minimisation (``sim.rod_solver``) compiled: the same projected Newton iteration,
the same energy, Hessian and line search, on arrays, in one numba call without the GIL.

The simulated world updates the rod every step (200 Hz) on its own thread. In numpy the update
is a hundred small array operations, each holding the GIL, about 1 ms per step: the 100 Hz
control loop, on another thread of the same process, waits for them. Compiled with
``nogil=True`` the whole update runs beside the loop.

``rod_solver.minimize`` calls :func:`minimize`; ``rod_solver.minimize_numpy`` is the reference
the tests compare it with. The banded Cholesky factorisation replaces LAPACK's ``dpbsv``
(upper band storage ``ab[KD + r - c, c] = H[r, c]``, the same layout).
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Upper half-bandwidth (as ``sim.rod_energy.KD``).
KD = 8
ENERGY_NOISE_J = 1e-12
ATTEMPTS = ((True, 1e-12), (False, 1e-12), (False, 1e-8), (False, 1e-5))


@numba.njit(cache=True, nogil=True)
def _stretch(X, L, k):
    """Energy, dE/dX (n, 3), geometric term 1 - L/|e| (n-1,), unit directions (n-1, 3)."""
    n = X.shape[0]
    g = np.zeros((n, 3))
    geo = np.empty(n - 1)
    u = np.empty((n - 1, 3))
    energy = 0.0
    for j in range(n - 1):
        e0 = X[j + 1, 0] - X[j, 0]
        e1 = X[j + 1, 1] - X[j, 1]
        e2 = X[j + 1, 2] - X[j, 2]
        length = max(math.sqrt(e0 * e0 + e1 * e1 + e2 * e2), 1e-12)
        dl = length - L[j]
        energy += k[j] * dl * dl
        s = k[j] * dl / length
        g[j, 0] -= s * e0
        g[j, 1] -= s * e1
        g[j, 2] -= s * e2
        g[j + 1, 0] += s * e0
        g[j + 1, 1] += s * e1
        g[j + 1, 2] += s * e2
        u[j, 0], u[j, 1], u[j, 2] = e0 / length, e1 / length, e2 / length
        geo[j] = 1.0 - L[j] / length
    return 0.5 * energy, g, geo, u


@numba.njit(cache=True, nogil=True)
def _evaluate(X, L, k, D, kb, tau, DtK, gravity_gradient):
    """(energy [J], gradient (n, 3) [N], geometric, u): stretch + bending + gravity."""
    energy, g, geo, u = _stretch(X, L, k)
    r = D @ X - tau
    e_bend = 0.0
    for i in range(r.shape[0]):
        e_bend += kb[i] * (r[i, 0] * r[i, 0] + r[i, 1] * r[i, 1] + r[i, 2] * r[i, 2])
    g += DtK @ r
    g += gravity_gradient
    return energy + 0.5 * e_bend, g, geo, u


@numba.njit(cache=True, nogil=True)
def _coefficients(k, geo, exact):
    m = k.shape[0]
    a, b = np.empty(m), np.empty(m)
    for j in range(m):
        gj = geo[j] if exact else max(geo[j], 0.0)
        a[j], b[j] = k[j] * (1.0 - gj), k[j] * gj
    return a, b


@numba.njit(cache=True, nogil=True)
def _assemble(ab_constant, u, a, b, flat, entry_a, entry_b, sign, entry_delta, regularization):
    ab = ab_constant.copy()
    flat_ab = ab.reshape(-1)  # a view of the C-contiguous copy
    per = entry_a.shape[0]
    for j in range(u.shape[0]):
        for e in range(per):
            v = (a[j] * u[j, entry_a[e]] * u[j, entry_b[e]] + b[j] * entry_delta[e]) * sign[e]
            flat_ab[flat[j * per + e]] += v
    for c in range(ab.shape[1]):
        ab[KD, c] += regularization
    return ab


@numba.njit(cache=True, nogil=True)
def _hold(ab, fixed):
    """Rows and columns of the fixed dofs made identity, in place."""
    N = ab.shape[1]
    for c in range(N):
        for d in range(KD + 1):
            r = c - KD + d
            if r >= 0 and (fixed[r] or fixed[c]):
                ab[d, c] = 0.0
        if fixed[c]:
            ab[KD, c] = 1.0


@numba.njit(cache=True, nogil=True)
def _band_solve(ab, rhs):
    """x with H x = rhs, H symmetric positive definite in upper band storage (factorised in
    place into U, H = U^T U); ok False when a pivot is not positive (as dpbsv's info > 0)."""
    N = ab.shape[1]
    for j in range(N):
        s = ab[KD, j]
        for q in range(max(0, j - KD), j):
            s -= ab[KD + q - j, j] * ab[KD + q - j, j]
        if not s > 0.0:
            return rhs, False
        ujj = math.sqrt(s)
        ab[KD, j] = ujj
        for i in range(j + 1, min(N, j + KD + 1)):
            s = ab[KD + j - i, i]
            for q in range(max(0, i - KD), j):
                s -= ab[KD + q - j, j] * ab[KD + q - i, i]
            ab[KD + j - i, i] = s / ujj
    y = np.empty(N)
    for i in range(N):
        s = rhs[i]
        for q in range(max(0, i - KD), i):
            s -= ab[KD + q - i, i] * y[q]
        y[i] = s / ab[KD, i]
    x = np.empty(N)
    for i in range(N - 1, -1, -1):
        s = y[i]
        for q in range(i + 1, min(N, i + KD + 1)):
            s -= ab[KD + i - q, q] * x[q]
        x[i] = s / ab[KD, i]
    return x, True


@numba.njit(cache=True, nogil=True)
def _hessian_times(u, a, b, hessian_nodes, V):
    y = hessian_nodes @ V
    for j in range(u.shape[0]):
        d0, d1, d2 = V[j + 1, 0] - V[j, 0], V[j + 1, 1] - V[j, 1], V[j + 1, 2] - V[j, 2]
        ud = u[j, 0] * d0 + u[j, 1] * d1 + u[j, 2] * d2
        f0 = a[j] * u[j, 0] * ud + b[j] * d0
        f1 = a[j] * u[j, 1] * ud + b[j] * d1
        f2 = a[j] * u[j, 2] * ud + b[j] * d2
        y[j, 0] -= f0
        y[j, 1] -= f1
        y[j, 2] -= f2
        y[j + 1, 0] += f0
        y[j + 1, 1] += f1
        y[j + 1, 2] += f2
    return y


@numba.njit(cache=True, nogil=True)
def _project(X, has_wall, wall_y, wall_nodes):
    if has_wall:
        for i in range(X.shape[0]):
            if wall_nodes[i] and X[i, 1] < wall_y:
                X[i, 1] = wall_y
    return X


@numba.njit(cache=True, nogil=True)
def _free_gradient(X, g, fixed, has_wall, wall_y, wall_nodes):
    n = X.shape[0]
    active = np.zeros(n, dtype=np.bool_)
    free_fixed = fixed.copy()
    if has_wall:
        for i in range(n):
            if wall_nodes[i] and X[i, 1] <= wall_y + 1e-12 and g[i, 1] > 0.0:
                active[i] = True
                free_fixed[3 * i + 1] = True
    gf = g.ravel().copy()
    for d in range(gf.shape[0]):
        if free_fixed[d]:
            gf[d] = 0.0
    return gf, free_fixed, active


@numba.njit(cache=True, nogil=True)
def _solve(P, H, geo, u, rhs, fixed, lift, has_lift):
    """dx (n, 3) with H dx = rhs on the free dofs (see ``rod_solver._solve``); ok False when
    no attempt gives a finite solution."""
    ab_constant, flat, entry_a, entry_b, sign, entry_delta, hessian_nodes = H
    k = P[1]
    n = u.shape[0] + 1
    scale = ab_constant[KD].max() + k.max()
    for exact, relative in ATTEMPTS:
        a, b = _coefficients(k, geo, exact)
        ab = _assemble(
            ab_constant, u, a, b, flat, entry_a, entry_b, sign, entry_delta, relative * scale
        )
        rhs_b = rhs.copy()
        if has_lift:
            rhs_b -= _hessian_times(u, a, b, hessian_nodes, lift).ravel()
            for d in range(rhs_b.shape[0]):
                if fixed[d]:
                    rhs_b[d] = 0.0
        _hold(ab, fixed)
        x, ok = _band_solve(ab, rhs_b)
        if ok and np.all(np.isfinite(x)):
            return x.reshape((n, 3)), True
    return np.zeros((n, 3)), False


@numba.njit(cache=True, nogil=True)
def _max_abs(a):
    m = 0.0
    for v in a.ravel():
        m = max(m, abs(v))
    return m


@numba.njit(cache=True, nogil=True)
def _sum_product(a, b):
    s = 0.0
    fa, fb = a.ravel(), b.ravel()
    for i in range(fa.shape[0]):
        s += fa[i] * fb[i]
    return s


@numba.njit(cache=True, nogil=True)
def minimize(
    X_old,
    X_held,
    max_iterations,
    tolerance_n,
    L,
    k,
    D,
    kb,
    tau,
    DtK,
    gravity_gradient,
    ab_constant,
    flat,
    entry_a,
    entry_b,
    sign,
    entry_delta,
    hessian_nodes,
    fixed,
    has_wall,
    wall_y,
    wall_nodes,
    max_step_m,
):
    """``rod_solver.minimize_numpy`` on arrays: (X, gradient, wall_active, iterations,
    residual, energy, geometric, u) at the result."""
    P = (L, k, D, kb, tau, DtK, gravity_gradient)
    H = (ab_constant, flat, entry_a, entry_b, sign, entry_delta, hessian_nodes)
    X = _project(X_held.copy(), has_wall, wall_y, wall_nodes)
    if max_iterations > 0:
        X = _predict(P, H, X_old, X, fixed, has_wall, wall_y, wall_nodes, max_step_m)
    energy, g, geo, u = _evaluate(X, L, k, D, kb, tau, DtK, gravity_gradient)
    gf, free_fixed, active = _free_gradient(X, g, fixed, has_wall, wall_y, wall_nodes)
    residual = _max_abs(gf)
    iterations = 0
    while residual > tolerance_n and iterations < max_iterations:
        dx, ok = _solve(P, H, geo, u, -gf, free_fixed, X, False)
        iterations += 1
        if not ok:
            break
        found, X_new, ev_new = _line_search(
            P, X, energy, g, dx, fixed, has_wall, wall_y, wall_nodes, max_step_m
        )
        if not found:
            break
        step = _max_abs(X_new - X)
        X = X_new
        energy, g, geo, u = ev_new
        gf, free_fixed, active = _free_gradient(X, g, fixed, has_wall, wall_y, wall_nodes)
        residual = _max_abs(gf)
        if step < 1e-13:
            break
    return X, g, active, iterations, residual, energy, geo, u


@numba.njit(cache=True, nogil=True)
def _predict(P, H, X_old, X_held, fixed, has_wall, wall_y, wall_nodes, max_step_m):
    lift = X_held - X_old
    moved = _max_abs(lift)
    if moved == 0.0:
        return X_held
    L, k, D, kb, tau, DtK, gravity_gradient = P
    _, g, geo, u = _evaluate(X_old, L, k, D, kb, tau, DtK, gravity_gradient)
    gf, free_fixed, _ = _free_gradient(X_old, g, fixed, has_wall, wall_y, wall_nodes)
    dx, ok = _solve(P, H, geo, u, -gf, free_fixed, lift, True)
    if not ok or not _max_abs(dx) <= 10.0 * moved + 0.4 * max_step_m:
        return X_held
    return _project(X_held + dx, has_wall, wall_y, wall_nodes)


@numba.njit(cache=True, nogil=True)
def _line_search(P, X, energy, g, dx, fixed, has_wall, wall_y, wall_nodes, max_step_m):
    L, k, D, kb, tau, DtK, gravity_gradient = P
    longest = 0.0
    for i in range(dx.shape[0]):
        longest = max(longest, dx[i, 0] ** 2 + dx[i, 1] ** 2 + dx[i, 2] ** 2)
    longest = math.sqrt(longest)
    if longest > max_step_m:
        dx = dx * (max_step_m / longest)
    alpha = 1.0
    residual = -1.0
    for _ in range(30):
        X_new = _project(X + alpha * dx, has_wall, wall_y, wall_nodes)
        ev = _evaluate(X_new, L, k, D, kb, tau, DtK, gravity_gradient)
        moved = X_new - X
        slope = _sum_product(g, moved)
        change = ev[0] - energy + _sum_product(gravity_gradient, moved)
        if change <= 1e-4 * slope:
            return True, X_new, ev
        if abs(change) < ENERGY_NOISE_J * (1.0 + abs(energy)):  # below rounding: the forces
            if residual < 0.0:
                residual = _max_abs(_free_gradient(X, g, fixed, has_wall, wall_y, wall_nodes)[0])
            gf_new = _free_gradient(X_new, ev[1], fixed, has_wall, wall_y, wall_nodes)[0]
            if _max_abs(gf_new) < residual:
                return True, X_new, ev
        alpha *= 0.5
    return False, X, (energy, g, g[:-1, 0].copy(), g[:-1].copy())
