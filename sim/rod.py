"""The simulated cable: a discrete 3-D elastic rod with a rigid plug, in quasi-static equilibrium.

API (all SI; positions in whatever frame the clamps are given in, the world frame in the sim)::

    rod = Rod(profile, n_nodes=41)            # node 0 = PLUG TIP, node n-1 = far end
    rod.set_shape(polyline_m)                 # initial guess: resampled at the rest arc lengths
    rod.set_clamp("anchor", Clamp(rod.n_nodes - 1, p, tangent=None))
    rod.set_clamp("socket", Clamp(0, p_face, tangent=axis))      # tangent: increasing index
    rod.set_clamp("gripper", Clamp(k, p_jaws, tangent=t_ee))
    rod.remove_clamp("socket")
    rod.set_wall(wall_y_m)                    # nodes stay at y >= wall_y (clamped nodes exempt)
    rod.add_point_mass("exp3", node=0, mass_kg=0.05); rod.remove_point_mass("exp3")
    status = rod.solve_static()               # to convergence (initial state, tests)
    status = rod.update()                     # every world step: a few warm-started iterations
    status.iterations, status.residual_n, status.converged, status.max_strain
    rod.positions_m (n, 3); rod.tip_position_m; rod.tip_axis (insertion direction: x1 -> x0)
    rod.tangent(i); rod.arc_length_m (n,) from the tip; rod.total_length_m; rod.max_strain
    rod.segment_tension_n (n-1,); rod.node_masses_kg (n,)
    rod.nearest_node(p); rod.distance_m(p); rod.radii_m (n-1,) per segment
    rod.reaction_force_n("socket")   # force the clamp exerts ON the rod [N]; torque likewise
    rod.wall_contact_force_n; rod.wall_contact_nodes

Model: nodes x_i with rest lengths L_j; segment 0 is the plug (rigid: it cannot bend, being one
segment; its axial stiffness is the cable's EA), the other n-2 segments share the cable's length.
Masses are lumped: half of each segment's mass at either end, point masses at their node. The
energy (stretch EA, bending EI, gravity) and its discretisation are in ``sim.rod_energy``; the
minimisation with clamps and the wall in ``sim.rod_solver``.

Clamps: ``Clamp(node, position_m, tangent)`` holds the node at the position; with a tangent it
also holds the rod's direction there (rigid jaws): a rigid neighbouring segment (the plug) is
held whole, a flexible one bends from the clamp's direction over its half segment. A clamp's
reaction is the force it exerts on the rod: at equilibrium the sum of dE/dx over the nodes it
holds. For the seated plug the pull on the socket along its axis a is -reaction . a.

Quasi-static: time does not enter; each update relaxes towards the equilibrium of the current
clamps (the world moves clamps a few mm per step: a linearised predictor plus 1-3 Newton
iterations reach it). After a release or a new load the rod settles over a few updates (each
capped at ``max_iterations``), which looks like a fast, overdamped fall. Setup raises
ValueError; ``update`` / ``solve_static`` never raise and return a status (keep the state when
an update would produce non-finite positions).

Validated (tests/sim/test_rod.py): Euler-Bernoulli cantilevers within 0.1 % at 41 nodes with
second-order convergence, the heavy elastica within 1 % of the length, Hooke's law, force and
moment balance with the clamps and the wall, finite differences of the energy.

Not modelled (limits): torsion (a round cable, the roll neglected as in the paper), friction on
the wall, self-contact, inertia. The quadratic bending form also resists stretching slightly (a
spurious axial force of order EI strain / L^2 at clamps, ~0.03 N in a 20 N pull). A cable pulled
taut between two clamps and then pushed slack must buckle sideways; that takes several updates.
"""

from __future__ import annotations

import numbers

import numpy as np

from sim.cable import CableProfile
from sim.rod_energy import BandedHessian, Bending, Stretch
from sim.rod_geometry import polyline_resample, segment_distances_m, unit
from sim.rod_solver import Problem, SolveResult, minimize
from sim.rod_types import Clamp, RodStatus

__all__ = ["DEFAULT_NODES", "Clamp", "Rod", "RodStatus"]

#: Default node count: 41 nodes, a 5 cm plug and 39 cable segments of 2.6 cm for a 1 m cable.
DEFAULT_NODES = 41
#: The plug's axial stiffness relative to the cable's EA: equal, so that under a pull the plug and
#: the cable stretch alike and the quadratic bending term at their junction sees no kink.
PLUG_AXIAL_FACTOR = 1.0


def discretize(
    profile: CableProfile, n_nodes: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, set[int]]:
    """Rest lengths and axial stiffnesses of the segments, lumped node masses (half of each
    segment at either end) and the rigid segments ({0}, the plug, when it has a length)."""
    has_plug = profile.plug_length_m > 0
    smallest = 3 if has_plug else 2
    if not isinstance(n_nodes, numbers.Integral) or not smallest <= n_nodes <= 2000:
        raise ValueError(f"rod: expected n_nodes an integer in [{smallest}, 2000], got {n_nodes!r}")
    n = int(n_nodes)
    L = np.full(n - 1, profile.length_m / (n - 1 - int(has_plug)))
    EA = np.full(n - 1, profile.axial_stiffness_n)
    if has_plug:
        L[0], EA[0] = profile.plug_length_m, PLUG_AXIAL_FACTOR * profile.axial_stiffness_n
    segment_kg = np.full(n - 1, profile.mass_per_m_kg) * L
    if has_plug:
        segment_kg[0] = profile.plug_mass_kg
    mass = np.zeros(n)
    mass[:-1] += 0.5 * segment_kg
    mass[1:] += 0.5 * segment_kg
    return L, EA, mass, ({0} if has_plug else set())


class Rod:
    """The cable as an elastic rod; see the module docstring."""

    def __init__(
        self,
        profile: CableProfile,
        n_nodes: int = DEFAULT_NODES,
        *,
        gravity_mps2: tuple[float, float, float] = (0.0, 0.0, -9.81),
    ) -> None:
        g = np.asarray(gravity_mps2, dtype=float).reshape(-1)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"rod: expected a finite (3,) gravity_mps2, got {gravity_mps2!r}")
        L, EA, mass, self._rigid = discretize(profile, n_nodes)
        self.profile, self.n_nodes, self._gravity = profile, int(n_nodes), g
        self._L, self._EA, self._base_mass = L, EA, mass
        self._arc = np.concatenate([[0.0], np.cumsum(L)])
        self._X = np.column_stack([self._arc, np.zeros(n_nodes), np.zeros(n_nodes)])
        self._clamps: dict[str, Clamp] = {}
        self._point_masses: dict[str, tuple[int, float]] = {}
        self._wall_y: float | None = None
        self._wall_exempt: frozenset[int] = frozenset()
        self._hessian = BandedHessian(n_nodes)
        self._problem: Problem | None = None
        self._last: SolveResult | None = None
        self._last_problem: Problem | None = None

    # ----- set-up -------------------------------------------------------------------------
    def set_shape(self, points_m: np.ndarray) -> None:
        """Place the nodes along a polyline (k >= 2 points, from the tip end) at their rest
        arc lengths; beyond its end the polyline is extended straight. Keep it in front of the
        wall: nodes behind it are moved onto it."""
        self._X = polyline_resample(points_m, self._arc)
        self._last = None

    def set_clamp(self, name: str, clamp: Clamp) -> None:
        """Add or replace the clamp ``name``. Raises if its nodes overlap another clamp's."""
        if not isinstance(clamp, Clamp) or not 0 <= clamp.node < self.n_nodes:
            raise ValueError(
                f"rod: expected a Clamp on a node in [0, {self.n_nodes - 1}], got {clamp!r}"
            )
        mine = set(self._held_nodes(clamp))
        for other_name, other in self._clamps.items():
            if other_name != name and mine & set(self._held_nodes(other)):
                raise ValueError(
                    f"rod: clamp {name!r} on node {clamp.node} overlaps clamp "
                    f"{other_name!r} on node {other.node}; remove one first"
                )
        old = self._clamps.get(name)
        self._clamps[name] = clamp
        same_kind = (
            old is not None
            and old.node == clamp.node
            and (old.tangent is None) == (clamp.tangent is None)
        )
        if same_kind and self._problem is not None:  # a moved clamp: new targets only
            if clamp.tangent is not None:
                self._problem.bending.set_tangents({clamp.node: clamp.tangent})
        else:
            self._problem = None

    def remove_clamp(self, name: str) -> None:
        """Release the clamp ``name`` (no error if absent: releasing twice is harmless)."""
        if self._clamps.pop(name, None) is not None:
            self._problem = None

    @property
    def clamps(self) -> dict[str, Clamp]:
        return dict(self._clamps)

    def set_wall(self, wall_y_m: float | None, exempt_nodes: tuple[int, ...] = ()) -> None:
        """Keep nodes at y >= wall_y_m (None: no wall). Clamped and ``exempt_nodes`` are free
        of it (e.g. the plug tip entering a socket's hole)."""
        if wall_y_m is not None and not np.isfinite(wall_y_m):
            raise ValueError(f"rod: expected a finite wall_y_m or None, got {wall_y_m!r}")
        self._wall_y = None if wall_y_m is None else float(wall_y_m)
        self._wall_exempt = frozenset(int(i) for i in exempt_nodes)
        self._problem = None

    def add_point_mass(self, name: str, node: int, mass_kg: float) -> None:
        """Attach (or replace) a point mass at a node (the paper's Experiment 3: tip weights)."""
        if not 0 <= node < self.n_nodes or not (np.isfinite(mass_kg) and mass_kg >= 0):
            raise ValueError(
                f"rod: expected node in [0, {self.n_nodes - 1}] and a finite "
                f"mass_kg >= 0, got node={node!r}, mass_kg={mass_kg!r}"
            )
        self._point_masses[name] = (int(node), float(mass_kg))
        self._problem = None

    def remove_point_mass(self, name: str) -> None:
        if self._point_masses.pop(name, None) is not None:
            self._problem = None

    # ----- solving ------------------------------------------------------------------------
    def solve_static(
        self, max_iterations: int = 2000, tolerance_n: float | None = None
    ) -> RodStatus:
        """Iterate to the static equilibrium of the current clamps, wall and loads. Default
        tolerance: 1e-7 of the rod's weight (or the stiff springs' rounding, if larger)."""
        return self.update(
            max_iterations, self._tolerance_n(1e-7) if tolerance_n is None else tolerance_n
        )

    def update(self, max_iterations: int = 8, tolerance_n: float | None = None) -> RodStatus:
        """A warm-started relaxation towards the equilibrium; call once per world step.
        Default tolerance: 1e-5 of the rod's weight."""
        problem = self._build_problem()
        tol = self._tolerance_n(1e-5) if tolerance_n is None else tolerance_n
        X = self._X.copy()
        for nodes, targets in self._held_positions():
            X[nodes] = targets
        warm = (
            self._last.stretch if self._last is not None and self._last_problem is problem else None
        )
        result = minimize(problem, self._X, X, max_iterations, tol, warm)
        self._last_problem = problem
        if np.all(np.isfinite(result.X)):
            self._X, self._last = result.X, result
        return RodStatus(result.iterations, result.residual_n, result.converged, self.max_strain)

    # ----- state --------------------------------------------------------------------------
    @property
    def positions_m(self) -> np.ndarray:
        return self._X.copy()

    @property
    def rest_lengths_m(self) -> np.ndarray:
        return self._L.copy()

    @property
    def arc_length_m(self) -> np.ndarray:
        """Rest arc length of each node from the plug tip [m], shape (n,)."""
        return self._arc.copy()

    @property
    def total_length_m(self) -> float:
        return float(self._arc[-1])

    @property
    def radii_m(self) -> np.ndarray:
        """Radius of each segment (the plug's on segment 0) [m], shape (n-1,)."""
        r = np.full(self.n_nodes - 1, self.profile.radius_m)
        if self._rigid:
            r[0] = self.profile.plug_radius_m
        return r

    @property
    def node_masses_kg(self) -> np.ndarray:
        m = self._base_mass.copy()
        for node, mass_kg in self._point_masses.values():
            m[node] += mass_kg
        return m

    @property
    def max_strain(self) -> float:
        return float(
            np.max(np.abs(np.linalg.norm(np.diff(self._X, axis=0), axis=1) / self._L - 1.0))
        )

    @property
    def segment_tension_n(self) -> np.ndarray:
        """Axial force of each segment, > 0 in tension [N], shape (n-1,)."""
        return Stretch(self._L, self._EA).tension_n(self._X)

    @property
    def tip_position_m(self) -> np.ndarray:
        return self._X[0].copy()

    @property
    def tip_axis(self) -> np.ndarray:
        """Unit plug axis out of the cable, from node 1 to node 0 (the insertion direction)."""
        return unit(self._X[0] - self._X[1], "plug axis")

    def tangent(self, node: int) -> np.ndarray:
        """Unit tangent at a node, towards increasing index (mean of the adjoining segments)."""
        if not 0 <= node < self.n_nodes:
            raise ValueError(f"rod: expected node in [0, {self.n_nodes - 1}], got {node!r}")
        e = np.diff(self._X, axis=0)
        e /= np.linalg.norm(e, axis=1)[:, None]
        return unit(e[max(node - 1, 0)] + e[min(node, self.n_nodes - 2)], "tangent")

    def nearest_node(self, point_m: np.ndarray) -> int:
        return int(np.argmin(np.linalg.norm(self._X - np.asarray(point_m, float), axis=1)))

    def distance_m(self, point_m: np.ndarray) -> float:
        """Distance from a point to the centreline polyline [m]."""
        return float(np.min(segment_distances_m(self._X, np.asarray(point_m, dtype=float))))

    def reaction_force_n(self, name: str) -> np.ndarray:
        """Force clamp ``name`` exerts on the rod at the last solve [N], shape (3,)."""
        nodes, _ = self._held(self._clamp(name))
        return self._gradient()[nodes].sum(axis=0)

    def reaction_torque_nm(self, name: str) -> np.ndarray:
        """Torque clamp ``name`` exerts on the rod about its position [N m], shape (3,)."""
        clamp = self._clamp(name)
        nodes, _ = self._held(clamp)
        g, X, p = self._gradient(), self._X, clamp.position_m
        torque = np.cross(X[nodes] - p, g[nodes]).sum(axis=0)
        if clamp.tangent is not None:  # the jaws' bending couple on the flexible neighbours
            for j in (clamp.node - 1, clamp.node):
                if 0 <= j < self.n_nodes - 1 and j not in self._rigid:
                    k = 2.0 * self.profile.ei_nm2 / self._L[j]
                    f = -k * ((X[j + 1] - X[j]) / self._L[j] - clamp.tangent) / self._L[j]
                    torque += np.cross(X[j + 1] - p, f) + np.cross(X[j] - p, -f)
        return torque

    @property
    def wall_contact_nodes(self) -> np.ndarray:
        return (
            np.array([], dtype=int)
            if self._last is None
            else np.flatnonzero(self._last.wall_active)
        )

    @property
    def wall_contact_force_n(self) -> float:
        """Total normal force of the wall on the rod, along +y [N] (0 without contact)."""
        nodes = self.wall_contact_nodes
        return float(self._gradient()[nodes, 1].sum()) if nodes.size else 0.0

    # ----- internals ----------------------------------------------------------------------
    def _clamp(self, name: str) -> Clamp:
        try:
            return self._clamps[name]
        except KeyError:
            raise ValueError(f"rod: no clamp {name!r}, clamps are {sorted(self._clamps)}") from None

    def _held(self, clamp: Clamp) -> tuple[list[int], np.ndarray]:
        """Nodes a clamp holds and where: its node, and the far end of a rigid neighbour."""
        nodes, targets = [clamp.node], [clamp.position_m]
        if clamp.tangent is not None:
            for j, other, sign in (
                (clamp.node - 1, clamp.node - 1, -1.0),
                (clamp.node, clamp.node + 1, 1.0),
            ):
                if j in self._rigid and 0 <= j < self.n_nodes - 1:
                    nodes.append(other)
                    targets.append(clamp.position_m + sign * self._L[j] * clamp.tangent)
        return nodes, np.array(targets)

    def _held_nodes(self, clamp: Clamp) -> list[int]:
        return self._held(clamp)[0]

    def _held_positions(self):
        return [self._held(c) for c in self._clamps.values()]

    def _gradient(self) -> np.ndarray:
        if self._last is None or self._problem is None:
            self.update(max_iterations=0)
        assert self._last is not None  # update() leaves the last solve
        return self._last.gradient

    def _tolerance_n(self, relative: float) -> float:
        """``relative`` x the weight, but not below the rounding of the stiffest spring's force
        (EA/L x the coordinates' last digit)."""
        weight_n = float(np.sum(self.node_masses_kg) * np.linalg.norm(self._gravity))
        rounding_n = 1e-15 * float(np.max(self._EA / self._L)) * (1.0 + np.abs(self._X).max())
        return max(relative * weight_n, rounding_n)

    def _build_problem(self) -> Problem:
        if self._problem is not None:
            return self._problem
        tangents = {c.node: c.tangent for c in self._clamps.values() if c.tangent is not None}
        bending = Bending.build(self._L, self.profile.ei_nm2, self._rigid, tangents)
        fixed = np.zeros((self.n_nodes, 3), dtype=bool)
        for nodes, _ in self._held_positions():
            fixed[nodes] = True
        wall_nodes = ~fixed[:, 0]
        wall_nodes[list(self._wall_exempt & set(range(self.n_nodes)))] = False
        self._problem = Problem(
            stretch=Stretch(self._L, self._EA),
            bending=bending,
            hessian=self._hessian,
            ab_constant=self._hessian.constant_part(bending.hessian_nodes),
            gravity_gradient=-self.node_masses_kg[:, None] * self._gravity[None, :],
            fixed=fixed.ravel(),
            wall_y_m=self._wall_y,
            wall_nodes=wall_nodes,
            max_step_m=0.5 * float(np.min(self._L)),
        )
        return self._problem


def warm_up() -> None:
    """Compile the rod's kernels into numba's cache (the bootstrap runs it, so that no test and
    no simulated world pays the compile in a step)."""
    from sim.cable import PROFILES

    rod = Rod(PROFILES["power"], 5)
    rod.set_clamp("anchor", Clamp(4, rod.positions_m[-1]))
    rod.set_clamp(
        "gripper", Clamp(2, rod.positions_m[2] + [0.0, 0.0, 0.01], tangent=np.array([1.0, 0, 0]))
    )
    rod.set_wall(-0.01)
    rod.update()
    rod.set_clamp(
        "gripper", Clamp(2, rod.positions_m[2] + [0.0, -0.02, 0.0], tangent=np.array([1.0, 0, 0]))
    )
    rod.update()
