"""Least-squares polynomials of world y on the two projection planes (paper III-C).

The fit runs on y centred and scaled to about [-1, 1] (u = (y - center) / scale), so the normal
equations of a quadratic or a cubic stay well conditioned (condition number < 1e3); the
coefficients are reported in the paper's form (powers of y itself) by :func:`paper_coefficients`.
The normal equations are solved from power sums: five times faster than ``numpy.linalg.lstsq`` on
5,000 points and as accurate at this conditioning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from service.modeling import kernels as K
from service.modeling.kernels import fit_pass, sample_pass


@dataclass(frozen=True)
class TwoPlaneFit:
    """Quadratics x(u), z(u) on u = (y - center_m) / scale_m, and the cubic comparison.

    coef_x / coef_z: (3,) coefficients of 1, u, u². rms_x_m / rms_z_m: quadratic residual RMS of
    each projection; cubic_rms_x_m / cubic_rms_z_m: the same for cubics; inflection_x_u /
    inflection_z_u: where each cubic's curvature changes sign (in u; inf if it never does).
    tip_local: ((x, dx/dy), (z, dz/dy)) at the smallest y from the quadratics refitted near the
    tip (``service.modeling.tip``), None when not asked for or too few points there.
    """

    center_m: float
    scale_m: float
    coef_x: np.ndarray
    coef_z: np.ndarray
    rms_x_m: float
    rms_z_m: float
    cubic_rms_x_m: float
    cubic_rms_z_m: float
    inflection_x_u: float
    inflection_z_u: float
    tip_local: tuple | None = None

    @property
    def residual_rms_m(self) -> float:
        """RMS of the 2-D residual (x and z at equal y)."""
        return math.sqrt(self.rms_x_m**2 + self.rms_z_m**2)

    def evaluate(self, y_m: np.ndarray) -> np.ndarray:
        """(M, 3) model points at the given y [m]."""
        y_m = np.asarray(y_m, dtype=float)
        u = (y_m - self.center_m) / self.scale_m
        x = self.coef_x[0] + u * (self.coef_x[1] + u * self.coef_x[2])
        z = self.coef_z[0] + u * (self.coef_z[1] + u * self.coef_z[2])
        return np.stack([x, y_m, z], axis=1)

    def samples_and_tangents(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """((count, 3) model points at ``count`` y spaced uniformly over the fitted extent, from
        its smallest y; (count, 3) unit tangents there pointing towards smaller y). Compiled
        (``kernels.sample_pass``): numpy's per-call overhead dominates at ten samples."""
        return sample_pass(  # contiguous float64: the one type warm_up compiles
            np.ascontiguousarray(self.coef_x, dtype=np.float64),
            np.ascontiguousarray(self.coef_z, dtype=np.float64),
            float(self.center_m),
            float(self.scale_m),
            int(count),
        )

    def derivative(self, y_m: np.ndarray) -> np.ndarray:
        """(M, 3) dr/dy = (dx/dy, 1, dz/dy) of the model curve r(y) = (x(y), y, z(y))."""
        y_m = np.asarray(y_m, dtype=float)
        u = (y_m - self.center_m) / self.scale_m
        dx = (self.coef_x[1] + 2.0 * self.coef_x[2] * u) / self.scale_m
        dz = (self.coef_z[1] + 2.0 * self.coef_z[2] * u) / self.scale_m
        return np.stack([dx, np.ones_like(y_m), dz], axis=1)

    def curvature_per_m(self, y_m: np.ndarray) -> np.ndarray:
        """(M,) curvature κ = |r' × r''| / |r'|³ of r(y) = (x(y), y, z(y)) [1/m]."""
        d1 = self.derivative(y_m)
        return self._bend_norm() / np.linalg.norm(d1, axis=1) ** 3

    def _coefficients(self) -> tuple[list[float], list[float]]:
        """coef_x, coef_z as plain floats (numpy scalars are slow in scalar arithmetic)."""
        cx = np.asarray(self.coef_x, dtype=float).tolist()
        return cx, np.asarray(self.coef_z, dtype=float).tolist()

    def _bend_norm(self) -> float:
        """|r' × r''|: with r' = (x', 1, z'), r'' = (x'', 0, z''), the cross product is
        (z'', z' x'' - x' z'', -x''), and z' x'' - x' z'' is constant on a quadratic."""
        (_, cx1, cx2), (_, cz1, cz2) = self._coefficients()
        s, s2 = float(self.scale_m), float(self.scale_m) ** 2
        ddx, ddz = 2.0 * cx2 / s2, 2.0 * cz2 / s2
        mixed = 2.0 * (cz1 * cx2 - cx1 * cz2) / (s * s2)
        return math.sqrt(ddx * ddx + ddz * ddz + mixed * mixed)

    def max_curvature_per_m(self, y_lo_m: float, y_hi_m: float) -> float:
        """The largest κ over [y_lo_m, y_hi_m]: κ's numerator is constant on a quadratic, so the
        maximum is where |r'|² = (x')² + 1 + (z')², a quadratic in y, is smallest."""
        (cx, cz), s = self._coefficients(), float(self.scale_m)
        # in u: x' = (cx1 + 2 cx2 u) / s, and |r'|² is smallest at
        # u* = -(cx1 cx2 + cz1 cz2) / (2 (cx2² + cz2²))
        den = 2.0 * (cx[2] ** 2 + cz[2] ** 2)
        u_star = -(cx[1] * cx[2] + cz[1] * cz[2]) / den if den > 0.0 else 0.0
        u_lo, u_hi = (y_lo_m - self.center_m) / s, (y_hi_m - self.center_m) / s
        u = min(max(u_star, u_lo), u_hi)
        dx, dz = (cx[1] + 2.0 * cx[2] * u) / s, (cz[1] + 2.0 * cz[2] * u) / s
        return self._bend_norm() / (dx * dx + 1.0 + dz * dz) ** 1.5

    def paper_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(a, b): x = a0 + a1 y + a2 y², z = b0 + b1 y + b2 y² (paper eqs. 2, 3)."""
        return (
            paper_coefficients(self.coef_x, self.center_m, self.scale_m),
            paper_coefficients(self.coef_z, self.center_m, self.scale_m),
        )


def paper_coefficients(coef_u: np.ndarray, center_m: float, scale_m: float) -> np.ndarray:
    """Coefficients of 1, y, y² from those of 1, u, u² with u = (y - c) / s."""
    c0, c1, c2 = np.asarray(coef_u, dtype=float).tolist()  # plain floats: numpy scalars are slow
    c, s = float(center_m), float(scale_m)
    return np.array([c0 - c1 * c / s + c2 * c * c / s**2, c1 / s - 2.0 * c2 * c / s**2, c2 / s**2])


def fit_two_planes(
    xyz_m: np.ndarray, tip_window_m: float = 0.0, tip_min_points: int = 8
) -> TwoPlaneFit:
    """Fit x = a0 + a1 y + a2 y² and z = b0 + b1 y + b2 y² by least squares (paper eqs. 2, 3),
    cubics in y for the S-shape test, and the same quadratics on the points within
    ``tip_window_m`` of the smallest y (the tip's refit, ``service.modeling.tip``; 0: none).

    xyz_m: (3, N) finite world points as rows x, y, z, with at least 4 distinct y (the caller
    checks). Minimises Σ (x_i - x(y_i))² and Σ (z_i - z(y_i))² separately: the projections onto
    the y-x and y-z planes. One compiled call (``kernels.fit_pass``): one pass over the points
    gives every sum the normal equations need, Σu^k (k = 0..6, Hankel), Σu^k x, Σu^k z; the
    3x3 and 4x4 systems are solved there by Gaussian elimination with partial pivoting; a second
    pass sums the squared residuals of the four curves. The tip's sums come from the same pass
    over its points, moved to the tip's own variable v = (y - y_min) / tip_window_m (well
    conditioned whatever the cloud's extent). A singular system (points at too few distinct y)
    gives NaN coefficients (``validity.check_fit`` rejects them), or no tip refit.
    """
    xyz_m = np.ascontiguousarray(xyz_m, dtype=np.float64)  # the kernel's one compiled type
    out = fit_pass(xyz_m, float(tip_window_m), int(tip_min_points))
    v = out.tolist()  # plain floats from here: numpy scalars are slower
    tip = ((v[K.TIP], v[K.TIP + 1]), (v[K.TIP + 2], v[K.TIP + 3])) if v[K.TIP_OK] else None
    return TwoPlaneFit(
        center_m=v[K.CENTER],
        scale_m=v[K.SCALE],
        coef_x=out[K.COEF_X : K.COEF_X + 3],
        coef_z=out[K.COEF_Z : K.COEF_Z + 3],
        rms_x_m=v[K.RMS],
        rms_z_m=v[K.RMS + 1],
        cubic_rms_x_m=v[K.RMS + 2],
        cubic_rms_z_m=v[K.RMS + 3],
        inflection_x_u=v[K.INFLECTION],
        inflection_z_u=v[K.INFLECTION + 1],
        tip_local=tip,
    )
