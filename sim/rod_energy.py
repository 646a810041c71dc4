"""Potential energy of the discrete rod: value, analytic gradient, banded Gauss-Newton Hessian.

Nodes x_0..x_{n-1} (positions X, shape (n, 3) [m]); segment j joins x_j and x_{j+1}:
e_j = x_{j+1} - x_j, rest length L_j, rest-scaled tangent t_j = e_j / L_j (a unit vector when
the segment has its rest length). The energy [J] is

    E(X) = sum_j EA_j / (2 L_j) (|e_j| - L_j)^2               stretch
         + sum_r k_r / 2 |(D X)_r - tau_r|^2                  bending and clamp tangents
         - sum_i m_i g . x_i                                  gravity

Bending: a row r of D is t_i - t_{i-1} at an interior node i, with k_r = EI / lbar_i, lbar_i
the node's share of arc length. For unit tangents |t_i - t_{i-1}|^2 = 2 (1 - cos phi_i), phi_i
the turning angle, so the term is EI phi^2 / (2 lbar) + O(phi^4): the discrete form of
integral EI kappa^2 / 2 ds with kappa = phi / lbar. The bending part is quadratic in X (a
constant Hessian, assembled once per clamp change); only the stretch is nonlinear.

Clamp tangents: a clamp holding the rod's direction tau at node k replaces the node's bending row
by rows t_j - tau (target tau) for each flexible segment j at k, with k_r = 2 EI / L_j: the
clamp's jaws are a rigid piece, and the half segment beside the node bends between them.

Hessian: the stretch block per segment is

    K_j = EA_j / L_j [ u u^T + (1 - L_j / |e_j|) (I - u u^T) ],   u = e_j / |e_j|;

its geometric term is negative for a compressed segment: the exact Hessian is used while it is
positive definite (quadratic convergence, which matters for the soft modes of a cantilever whose
weight compresses it), the Gauss-Newton one (the term clamped at 0) when it is not;

and the bending D^T diag(k) D (x I_3), stored as an upper band of half-width 8 (node-major
dofs 3 i + c) for LAPACK's banded Cholesky (dpbsv).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Upper half-bandwidth of the Hessian in node-major dof order (bending couples nodes i, i+2).
KD = 8


class Bending:
    """The quadratic part: rows D (R, n), weights k (R,), targets tau (R, 3). The rows of clamp
    tangents are ``clamp_rows[node]``; their targets change with ``set_tangents`` without a
    rebuild (the Hessian does not depend on them)."""

    def __init__(
        self, D: np.ndarray, k: np.ndarray, tau: np.ndarray, clamp_rows: dict[int, list[int]]
    ) -> None:
        self.D, self.k, self.tau, self.clamp_rows = D, k, tau, clamp_rows
        self.DtK = np.ascontiguousarray(D.T * k)  # (n, R)
        self.hessian_nodes = self.DtK @ D  # (n, n), same for x, y and z

    @classmethod
    def build(
        cls,
        rest_lengths_m: np.ndarray,
        ei_nm2: float,
        rigid_segments: set[int],
        tangent_clamps: dict[int, np.ndarray],
    ) -> Bending:
        """Rows for every interior node and clamp tangent. ``rigid_segments``: segments that do
        not bend (the plug); the bending at a flexible/rigid junction uses the flexible half
        segment only. ``tangent_clamps``: node -> unit tangent held there."""
        L = np.asarray(rest_lengths_m, dtype=float)
        n = L.size + 1
        rows: list[dict[int, float]] = []
        weights: list[float] = []
        for i in range(1, n - 1):
            flexible = [j for j in (i - 1, i) if j not in rigid_segments]
            if i in tangent_clamps or not flexible:
                continue
            rows.append({i - 1: 1 / L[i - 1], i: -1 / L[i - 1] - 1 / L[i], i + 1: 1 / L[i]})
            weights.append(ei_nm2 / (sum(L[j] for j in flexible) / 2.0))
        clamp_rows: dict[int, list[int]] = {}
        for node in tangent_clamps:
            for j in (node - 1, node):
                if 0 <= j < n - 1 and j not in rigid_segments:
                    clamp_rows.setdefault(node, []).append(len(rows))
                    rows.append({j: -1 / L[j], j + 1: 1 / L[j]})
                    weights.append(2.0 * ei_nm2 / L[j])
        D = np.zeros((len(rows), n))
        for r, row in enumerate(rows):
            D[r, list(row)] = list(row.values())
        bending = cls(D, np.array(weights, dtype=float), np.zeros((len(rows), 3)), clamp_rows)
        bending.set_tangents(tangent_clamps)
        return bending

    def set_tangents(self, tangent_clamps: dict[int, np.ndarray]) -> None:
        """New directions for the clamps this operator was built with (same nodes)."""
        for node, tau in tangent_clamps.items():
            rows = self.clamp_rows.get(node)
            if rows:
                self.tau[rows] = tau

    def energy_and_gradient(self, X: np.ndarray) -> tuple[float, np.ndarray]:
        r = self.D @ X - self.tau
        return 0.5 * float(self.k @ np.einsum("ij,ij->i", r, r)), self.DtK @ r


class Stretch:
    """The axial springs: EA_j / L_j per segment."""

    def __init__(self, rest_lengths_m: np.ndarray, axial_stiffness_n: np.ndarray) -> None:
        self.L = np.asarray(rest_lengths_m, dtype=float)
        self.EA = np.asarray(axial_stiffness_n, dtype=float)
        self.k = self.EA / self.L

    def tension_n(self, X: np.ndarray) -> np.ndarray:
        """Axial force per segment, > 0 in tension [N]. Shape (n-1,)."""
        e = X[1:] - X[:-1]
        return self.k * (np.sqrt(np.einsum("ij,ij->i", e, e)) - self.L)

    def evaluate(self, X: np.ndarray) -> StretchEval:
        """Energy, dE/dX and the Gauss-Newton blocks K_j = a_j u u^T + b_j I."""
        e = X[1:] - X[:-1]
        length = np.maximum(np.sqrt(np.einsum("ij,ij->i", e, e)), 1e-12)  # coincident nodes
        dl = length - self.L
        f = (self.k * dl / length)[:, None] * e  # dE/de_j
        g = np.empty_like(X)
        g[0] = -f[0]
        g[1:-1] = f[:-1] - f[1:]
        g[-1] = f[-1]
        u = e / length[:, None]
        return StretchEval(0.5 * float(self.k @ (dl * dl)), g, self.k, 1.0 - self.L / length, u)


@dataclass(frozen=True)
class StretchEval:
    energy_j: float
    gradient: np.ndarray  # (n, 3)
    k: np.ndarray  # (n-1,) EA / L
    geometric: np.ndarray  # (n-1,) 1 - L / |e|, < 0 in compression
    u: np.ndarray  # (n-1, 3) unit segment directions

    def block_coefficients(self, exact: bool) -> tuple[np.ndarray, np.ndarray]:
        """(a, b) with K_j = a_j u u^T + b_j I: the exact Hessian, or the Gauss-Newton one whose
        compressive (negative) geometric term is dropped, positive semidefinite always."""
        geo = self.geometric if exact else np.maximum(self.geometric, 0.0)
        return self.k * (1.0 - geo), self.k * geo


class BandedHessian:
    """Index bookkeeping to assemble the (3n, 3n) Hessian into LAPACK upper band storage
    ab[KD + r - c, c] = H[r, c] (r <= c), with rows and columns of fixed dofs made identity."""

    def __init__(self, n_nodes: int) -> None:
        N = 3 * n_nodes
        self.N = N
        band_rows, cols = np.meshgrid(np.arange(KD + 1), np.arange(N), indexing="ij")
        self.row_of = np.clip(cols - KD + band_rows, 0, N - 1)  # H row of each ab entry
        self.col_of = cols
        self.outside = (cols - KD + band_rows) < 0
        # Stretch contributions: per segment 6 + 6 upper entries of the two diagonal blocks and
        # the 9 entries of the upper off-diagonal block (with a minus sign).
        a_up, b_up = np.triu_indices(3)
        a_all, b_all = np.divmod(np.arange(9), 3)
        seg = np.arange(n_nodes - 1)[:, None]
        r = np.hstack([3 * seg + a_up, 3 * seg + 3 + a_up, 3 * seg + a_all])
        c = np.hstack([3 * seg + b_up, 3 * seg + 3 + b_up, 3 * seg + 3 + b_all])
        self.flat = ((KD + r - c) * N + c).ravel()
        self.entry_a = np.concatenate([a_up, a_up, a_all])
        self.entry_b = np.concatenate([b_up, b_up, b_all])
        self.sign = np.concatenate([np.ones(12), -np.ones(9)])
        self.entry_delta = (self.entry_a == self.entry_b).astype(float)
        self._mask_fixed: np.ndarray | None = None
        self._mask = np.zeros_like(self.outside)

    def constant_part(self, hessian_nodes: np.ndarray) -> np.ndarray:
        """Band of kron(hessian_nodes, I_3): the bending."""
        H = np.kron(hessian_nodes, np.eye(3))
        ab = H[self.row_of, self.col_of]
        ab[self.outside] = 0.0
        return ab

    def assemble(
        self, ab_constant: np.ndarray, stretch: StretchEval, exact: bool, regularization: float
    ) -> np.ndarray:
        """Bending + stretch blocks (exact or Gauss-Newton, see ``StretchEval``) +
        ``regularization`` on the diagonal, in band storage."""
        u = stretch.u
        a, b = stretch.block_coefficients(exact)
        vals = (
            a[:, None] * u[:, self.entry_a] * u[:, self.entry_b] + b[:, None] * self.entry_delta
        ) * self.sign
        ab = ab_constant.ravel() + np.bincount(
            self.flat, weights=vals.ravel(), minlength=ab_constant.size
        )
        ab = ab.reshape(ab_constant.shape)
        ab[KD] += regularization
        return ab

    def hold(self, ab: np.ndarray, fixed: np.ndarray) -> np.ndarray:
        """Rows and columns of the ``fixed`` dofs made identity, in place."""
        if self._mask_fixed is None or not np.array_equal(fixed, self._mask_fixed):
            self._mask_fixed = fixed.copy()
            self._mask = fixed[self.row_of] | fixed[self.col_of]
        ab[self._mask] = 0.0
        ab[KD, fixed] = 1.0
        return ab

    @staticmethod
    def multiply(ab: np.ndarray, x: np.ndarray) -> np.ndarray:
        """H @ x for the symmetric band matrix ``ab``."""
        y = ab[KD] * x
        for d in range(1, KD + 1):
            band = ab[KD - d, d:]
            y[:-d] += band * x[d:]
            y[d:] += band * x[:-d]
        return y
