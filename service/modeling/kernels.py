"""Compiled per-point passes of the fit (numba, ``cache=True``).

numpy spends the least-squares sums of a fit of 5,000 points mostly on its per-call overhead
and on temporaries: a (7, N) design matrix, multiplied twice (whole cloud, tip window), the
squares summed again, ~20 calls for what is one pass. Here it is one loop over the points with
the same arithmetic, so the sums agree with the numpy form to rounding (the order of the
additions differs); the residual sums of squares are a second pass over the residuals
themselves. :func:`fit_pass` runs both, solves the small systems and returns every number of
the fit in one call; :func:`sample_pass` gives the samples and tangents (`cableplug bench
model` times the whole fit).

Compilation: numba compiles each kernel on its first call for an argument type and, with
``cache=True``, writes it to ``__pycache__`` (or ``$NUMBA_CACHE_DIR``: the systemd unit points it
at its CacheDirectory, the installed modules are read-only there): compiling takes seconds,
loading from the cache a fraction of one. :func:`warm_up` compiles (or loads) every kernel for
the types the service passes: the modeling node runs it off the event loop before its first
cloud, so no compilation ever lands on the 100 Hz loop's path.
"""

from __future__ import annotations

import numba
import numpy as np

# The sums may be reordered and multiply-adds fused, nothing else (no finite-math assumption):
# numba then vectorises the per-point loops (SIMD lanes, each its own partial sum), ~3x faster.
# The order of the additions already differed from numpy's; the sums agree to ~1e-14 relative.
_REORDER = {"reassoc", "contract"}


@numba.njit(cache=True, nogil=True, fastmath=_REORDER)
def power_sums(xyz: np.ndarray, center_m: float, scale_m: float, h: float) -> np.ndarray:
    """The sums of the two-plane least squares (``polyfit.fit_two_planes``) in one pass, with
    u = (y - center_m) / scale_m, as one (25,) array:

    [0:7] Σu^k (k = 0..6); [7:11] Σu^k x, [11:15] Σu^k z (k = 0..3); [15], [16] Σx², Σz²;
    over the points with u <= h - 1 (the tip's window, h = window / scale_m; h <= 0: none), in
    the tip's own variable v = (u + 1) / h: [17:22] Σv^k (k = 0..4), [22:25] Σv^k x,
    [25:28] Σv^k z (k = 0..2), [28] how many they are.
    Scalar accumulators: numba keeps them in registers (a (4, 7) array accumulated in the loop
    ran 4x slower)."""
    inv = 1.0 / scale_m
    u_tip = h - 1.0 if h > 0.0 else -np.inf
    inv_h = 1.0 / h if h > 0.0 else 0.0
    s1 = s2 = s3 = s4 = s5 = s6 = 0.0
    x0 = x1 = x2 = x3 = z0 = z1 = z2 = z3 = xx = zz = 0.0
    t0 = t1 = t2 = t3 = t4 = tx0 = tx1 = tx2 = tz0 = tz1 = tz2 = 0.0
    n = xyz.shape[1]
    for i in range(n):
        x, z = xyz[0, i], xyz[2, i]
        u = (xyz[1, i] - center_m) * inv
        u2 = u * u
        u3 = u2 * u
        s1 += u
        s2 += u2
        s3 += u3
        s4 += u2 * u2
        s5 += u2 * u3
        s6 += u3 * u3
        x0 += x
        x1 += u * x
        x2 += u2 * x
        x3 += u3 * x
        z0 += z
        z1 += u * z
        z2 += u2 * z
        z3 += u3 * z
        xx += x * x
        zz += z * z
        if u <= u_tip:
            v = (u + 1.0) * inv_h
            v2 = v * v
            t0 += 1.0
            t1 += v
            t2 += v2
            t3 += v2 * v
            t4 += v2 * v2
            tx0 += x
            tx1 += v * x
            tx2 += v2 * x
            tz0 += z
            tz1 += v * z
            tz2 += v2 * z
    out = np.empty(29)
    vals = (float(n), s1, s2, s3, s4, s5, s6, x0, x1, x2, x3, z0, z1, z2, z3, xx, zz)
    for k in range(17):
        out[k] = vals[k]
    tips = (t0, t1, t2, t3, t4, tx0, tx1, tx2, tz0, tz1, tz2)
    for k in range(11):
        out[17 + k] = tips[k]
    out[28] = t0
    return out


@numba.njit(cache=True, nogil=True, fastmath=_REORDER)
def residual_sums(
    xyz: np.ndarray, center_m: float, scale_m: float, quad: np.ndarray, cubic: np.ndarray
) -> np.ndarray:
    """(4,) Σ (x - q_x(u))², Σ (z - q_z(u))², Σ (x - c_x(u))², Σ (z - c_z(u))² with
    u = (y - center_m) / scale_m, ``quad`` (2, 3) and ``cubic`` (2, 4) the coefficients of
    1, u, u²(, u³) of x (row 0) and z (row 1): the residuals themselves, not |v - v̄|² less the
    explained part, which cancels to ~1e-12 m² in a sequential sum."""
    inv = 1.0 / scale_m
    qx, qz, cx, cz = 0.0, 0.0, 0.0, 0.0
    for i in range(xyz.shape[1]):
        u = (xyz[1, i] - center_m) * inv
        x, z = xyz[0, i], xyz[2, i]
        e = x - (quad[0, 0] + u * (quad[0, 1] + u * quad[0, 2]))
        qx += e * e
        e = z - (quad[1, 0] + u * (quad[1, 1] + u * quad[1, 2]))
        qz += e * e
        e = x - (cubic[0, 0] + u * (cubic[0, 1] + u * (cubic[0, 2] + u * cubic[0, 3])))
        cx += e * e
        e = z - (cubic[1, 0] + u * (cubic[1, 1] + u * (cubic[1, 2] + u * cubic[1, 3])))
        cz += e * e
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = qx, qz, cx, cz
    return out


# fit_pass's output layout
CENTER, SCALE, COEF_X, COEF_Z, RMS, INFLECTION = 0, 1, 2, 5, 8, 12
TIP_OK, TIP, FIT_SIZE = 14, 15, 19
SINGULAR_PIVOT = 1e-12  # a pivot below this times the largest |diagonal| entry: singular


@numba.njit(cache=True, nogil=True)
def solve_small(gram: np.ndarray, rhs: np.ndarray) -> bool:
    """Solve ``gram`` (m, m) X = ``rhs`` (m, k) in place (X into ``rhs``) by Gaussian
    elimination with partial pivoting, as LAPACK's dgesv does (m = 3, 4: numpy's batched solve
    spent ~15 us on its call overhead). False, ``rhs`` left undefined, when a pivot is at most
    ``SINGULAR_PIVOT`` times the largest |diagonal| entry: a normal-equation matrix that
    singular (its points at fewer distinct y than coefficients, to rounding) gives no curve."""
    m = gram.shape[0]
    tiny = 0.0
    for i in range(m):
        tiny = max(tiny, abs(gram[i, i]))
    tiny *= SINGULAR_PIVOT
    for c in range(m):
        p = c
        for r in range(c + 1, m):
            if abs(gram[r, c]) > abs(gram[p, c]):
                p = r
        if not abs(gram[p, c]) > tiny:  # also False for NaN
            return False
        if p != c:
            for j in range(m):
                gram[c, j], gram[p, j] = gram[p, j], gram[c, j]
            for j in range(rhs.shape[1]):
                rhs[c, j], rhs[p, j] = rhs[p, j], rhs[c, j]
        for r in range(c + 1, m):
            f = gram[r, c] / gram[c, c]
            for j in range(c + 1, m):
                gram[r, j] -= f * gram[c, j]
            for j in range(rhs.shape[1]):
                rhs[r, j] -= f * rhs[c, j]
    for c in range(m - 1, -1, -1):
        for j in range(rhs.shape[1]):
            acc = rhs[c, j]
            for k in range(c + 1, m):
                acc -= gram[c, k] * rhs[k, j]
            rhs[c, j] = acc / gram[c, c]
    return True


@numba.njit(cache=True, nogil=True)
def _hankel(sums: np.ndarray, first: int, m: int) -> np.ndarray:
    """(m, m) matrix with entries sums[first + i + j] (the normal equations of powers)."""
    g = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            g[i, j] = sums[first + i + j]
    return g


@numba.njit(cache=True, nogil=True)
def fit_pass(xyz: np.ndarray, tip_window_m: float, tip_min_points: int) -> np.ndarray:
    """``polyfit.fit_two_planes``'s numbers in one call, (FIT_SIZE,) at the offsets above:
    center and scale of u = (y - center) / scale, the quadratics' coefficients of 1, u, u² in x
    and in z (NaN when their system is singular), the RMS of the quadratics' and the cubics'
    residuals (x, z, cubic x, cubic z), the cubics' inflections in u, and the tip's refit:
    TIP_OK (1.0 when made) and x, dx/dy, z, dz/dy at the smallest y. The sums come from
    :func:`power_sums` and :func:`residual_sums`; the systems (quadratic and cubic on the
    centred x and z, the tip's in v = (y - y_min) / tip_window_m) from :func:`solve_small`."""
    n = xyz.shape[1]
    lo, hi = np.inf, -np.inf
    for i in range(n):
        lo, hi = min(lo, xyz[1, i]), max(hi, xyz[1, i])
    center, scale = 0.5 * (lo + hi), max(0.5 * (hi - lo), 1e-9)
    h = tip_window_m / scale if tip_window_m > 0.0 else 0.0
    s = power_sums(xyz, center, scale, h)
    mx, mz = s[7] / s[0], s[11] / s[0]
    rhs = np.empty((4, 2))
    for k in range(4):  # Σu^k (v - v̄)
        rhs[k, 0], rhs[k, 1] = s[7 + k] - s[k] * mx, s[11 + k] - s[k] * mz
    quad, cubic = rhs[:3].copy(), rhs.copy()
    if not solve_small(_hankel(s, 0, 3), quad):
        quad[:] = np.nan
    if not solve_small(_hankel(s, 0, 4), cubic):
        cubic[:] = np.nan
    quad_c, cubic_c = quad.T.copy(), cubic.T.copy()  # (2, 3), (2, 4): rows x, z
    quad_c[0, 0] += mx
    quad_c[1, 0] += mz
    cubic_c[0, 0] += mx
    cubic_c[1, 0] += mz
    rss = residual_sums(xyz, center, scale, quad_c, cubic_c)
    out = np.full(FIT_SIZE, np.nan)
    out[CENTER], out[SCALE] = center, scale
    out[COEF_X : COEF_X + 3], out[COEF_Z : COEF_Z + 3] = quad_c[0], quad_c[1]
    for k in range(4):
        out[RMS + k] = np.sqrt(rss[k] / n)
    for r in range(2):
        c2, c3 = cubic_c[r, 2], cubic_c[r, 3]
        out[INFLECTION + r] = -c2 / (3.0 * c3) if c3 != 0.0 else np.inf
    out[TIP_OK] = 0.0
    if tip_window_m > 0.0 and s[28] >= tip_min_points:
        tip = np.empty((3, 2))
        for k in range(3):
            tip[k, 0], tip[k, 1] = s[22 + k], s[25 + k]
        if solve_small(_hankel(s, 17, 3), tip) and np.isfinite(tip).all():
            out[TIP_OK] = 1.0
            out[TIP], out[TIP + 1] = tip[0, 0], tip[1, 0] / tip_window_m
            out[TIP + 2], out[TIP + 3] = tip[0, 1], tip[1, 1] / tip_window_m
    return out


@numba.njit(cache=True, nogil=True)
def sample_pass(
    coef_x: np.ndarray, coef_z: np.ndarray, center_m: float, scale_m: float, count: int
) -> tuple[np.ndarray, np.ndarray]:
    """``polyfit.TwoPlaneFit.samples_and_tangents``: ((count, 3) points of the quadratics at
    u = -1 .. 1 in ``count`` equal steps, (count, 3) unit tangents -dr/du there). Compiled:
    numpy spent ~20 us on the calls for ten samples."""
    pts, back = np.empty((count, 3)), np.empty((count, 3))
    step = 2.0 / (count - 1) if count > 1 else 0.0
    for i in range(count):
        u = 1.0 if 0 < i == count - 1 else -1.0 + i * step  # as np.linspace(-1, 1, count)
        uu = u * u
        pts[i, 0] = coef_x[0] + coef_x[1] * u + coef_x[2] * uu
        pts[i, 1] = center_m + scale_m * u
        pts[i, 2] = coef_z[0] + coef_z[1] * u + coef_z[2] * uu
        dx, dz = -(coef_x[1] + coef_x[2] * (2.0 * u)), -(coef_z[1] + coef_z[2] * (2.0 * u))
        n = np.sqrt(dx * dx + scale_m * scale_m + dz * dz)  # -dr/du = -s dr/dy: towards -y
        back[i, 0], back[i, 1], back[i, 2] = dx / n, -scale_m / n, dz / n
    return pts, back


def warm_up() -> None:
    """Compile (or load from the cache) every kernel for the argument types the fit uses,
    those of ``prepare_kernels`` too."""
    from service.modeling import prepare_kernels  # it needs nothing of this module

    prepare_kernels.warm_up()
    power_sums(np.zeros((3, 4)), 0.0, 1.0, 0.0)
    residual_sums(np.zeros((3, 4)), 0.0, 1.0, np.zeros((2, 3)), np.zeros((2, 4)))
    fit_pass(np.zeros((3, 4)), 0.1, 8)
    sample_pass(np.zeros(3), np.zeros(3), 0.0, 1.0, 10)


def main() -> int:
    """Fill numba's cache (the bootstrap runs it, so the
    first test or service start loads the kernels instead of compiling them)."""
    import time

    t0 = time.perf_counter()
    warm_up()
    print(f"modeling kernels ready in {time.perf_counter() - t0:.1f} s (numba cache)")
    return 0
