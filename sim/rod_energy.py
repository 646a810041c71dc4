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

Hessian: the stretch block per segment, in Gauss-Newton form (kept positive semidefinite),

    K_j = EA_j / L_j [ u u^T + max(0, 1 - L_j / |e_j|) (I - u u^T) ],   u = e_j / |e_j|,

and the bending D^T diag(k) D (x I_3), stored as an upper band of half-width 8 (node-major
dofs 3 i + c) for LAPACK's banded Cholesky (dpbsv).
"""

from __future__ import annotations

import numpy as np

#: Upper half-bandwidth of the Hessian in node-major dof order (bending couples nodes i, i+2).
KD = 8


class Bending:
    """The quadratic part: rows D (R, n), weights k (R,), targets tau (R, 3)."""

    def __init__(self, D: np.ndarray, k: np.ndarray, tau: np.ndarray) -> None:
        self.D, self.k, self.tau = D, k, tau
        self.DtK = D.T * k                       # (n, R)
        self.hessian_nodes = self.DtK @ D        # (n, n), same for x, y and z

    @classmethod
    def build(cls, rest_lengths_m: np.ndarray, ei_nm2: float, rigid_segments: set[int],
              tangent_clamps: dict[int, np.ndarray]) -> Bending:
        """Rows for every interior node and clamp tangent. ``rigid_segments``: segments that do
        not bend (the plug); the bending at a flexible/rigid junction uses the flexible half
        segment only. ``tangent_clamps``: node -> unit tangent held there."""
        L = np.asarray(rest_lengths_m, dtype=float)
        n = L.size + 1
        rows, weights, targets = [], [], []

        def row_t(j: int, sign: float, row: np.ndarray) -> None:
            row[j] -= sign / L[j]
            row[j + 1] += sign / L[j]

        for i in range(1, n - 1):
            if i in tangent_clamps:
                continue
            flexible = [j for j in (i - 1, i) if j not in rigid_segments]
            if not flexible:
                continue
            row = np.zeros(n)
            row_t(i, 1.0, row)
            row_t(i - 1, -1.0, row)
            lbar = sum(L[j] for j in flexible) / 2.0
            rows.append(row), weights.append(ei_nm2 / lbar), targets.append(np.zeros(3))
        for node, tau in tangent_clamps.items():
            for j in (node - 1, node):
                if 0 <= j < n - 1 and j not in rigid_segments:
                    row = np.zeros(n)
                    row_t(j, 1.0, row)
                    rows.append(row), weights.append(2.0 * ei_nm2 / L[j]), targets.append(tau)
        if not rows:
            return cls(np.zeros((0, n)), np.zeros(0), np.zeros((0, 3)))
        return cls(np.array(rows), np.array(weights), np.array(targets, dtype=float))

    def energy_j(self, X: np.ndarray) -> float:
        r = self.D @ X - self.tau
        return 0.5 * float(np.sum(self.k * np.einsum("ij,ij->i", r, r)))

    def gradient(self, X: np.ndarray) -> np.ndarray:
        return self.DtK @ (self.D @ X - self.tau)


class Stretch:
    """The axial springs: EA_j / L_j per segment."""

    def __init__(self, rest_lengths_m: np.ndarray, axial_stiffness_n: np.ndarray) -> None:
        self.L = np.asarray(rest_lengths_m, dtype=float)
        self.EA = np.asarray(axial_stiffness_n, dtype=float)
        self.k = self.EA / self.L

    def energy_j(self, X: np.ndarray) -> float:
        dl = np.linalg.norm(np.diff(X, axis=0), axis=1) - self.L
        return 0.5 * float(np.sum(self.k * dl * dl))

    def tension_n(self, X: np.ndarray) -> np.ndarray:
        """Axial force per segment, > 0 in tension [N]. Shape (n-1,)."""
        return self.k * (np.linalg.norm(np.diff(X, axis=0), axis=1) - self.L)

    def gradient_and_blocks(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dE/dX (n, 3) and the Gauss-Newton blocks K_j (n-1, 3, 3)."""
        e = np.diff(X, axis=0)
        length = np.linalg.norm(e, axis=1)
        u = e / length[:, None]
        f = (self.k * (length - self.L))[:, None] * u          # dE/de_j
        g = np.zeros_like(X)
        g[:-1] -= f
        g[1:] += f
        uu = u[:, :, None] * u[:, None, :]
        geo = np.maximum(0.0, 1.0 - self.L / length)
        K = self.k[:, None, None] * (uu + geo[:, None, None] * (np.eye(3) - uu))
        return g, K


class BandedHessian:
    """Index bookkeeping to assemble the (3n, 3n) Hessian into LAPACK upper band storage
    ab[KD + r - c, c] = H[r, c] (r <= c), with rows and columns of fixed dofs made identity."""

    def __init__(self, n_nodes: int) -> None:
        N = 3 * n_nodes
        self.N = N
        band_rows, cols = np.meshgrid(np.arange(KD + 1), np.arange(N), indexing="ij")
        self.row_of = np.clip(cols - KD + band_rows, 0, N - 1)   # H row of each ab entry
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

    def constant_part(self, hessian_nodes: np.ndarray) -> np.ndarray:
        """Band of kron(hessian_nodes, I_3): the bending."""
        H = np.kron(hessian_nodes, np.eye(3))
        ab = H[self.row_of, self.col_of]
        ab[self.outside] = 0.0
        return ab

    def assemble(self, ab_constant: np.ndarray, K: np.ndarray, fixed: np.ndarray,
                 regularization: float) -> np.ndarray:
        """Bending + stretch blocks; dofs with ``fixed`` True become identity rows/columns;
        ``regularization`` is added to the diagonal of the free dofs."""
        vals = (K[:, self.entry_a, self.entry_b] * self.sign).ravel()
        ab = ab_constant.ravel() + np.bincount(self.flat, weights=vals,
                                               minlength=ab_constant.size)
        ab = ab.reshape(ab_constant.shape)
        ab[KD] += regularization
        mask = fixed[self.row_of] | fixed[self.col_of]
        ab[mask] = 0.0
        ab[KD, fixed] = 1.0
        return ab
