"""The rod against physics: Euler-Bernoulli cantilevers, the elastica, Hooke's law, force and
moment balance, the wall, and its own energy's finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.cable import PROFILES, CableProfile
from sim.rod import Clamp, Rod

G = 9.81


def bare(length_m=1.0, ei_nm2=100.0, mass_per_m_kg=0.1, ea_n=1e5) -> CableProfile:
    """A uniform rod without a plug."""
    return CableProfile(
        name="bare",
        length_m=length_m,
        ei_nm2=ei_nm2,
        mass_per_m_kg=mass_per_m_kg,
        radius_m=0.003,
        plug_length_m=0.0,
        plug_mass_kg=0.0,
        plug_radius_m=0.0,
        axial_stiffness_n=ea_n,
    )


def horizontal_cantilever(profile: CableProfile, n_nodes: int, pitch_rad: float = 0.0) -> Rod:
    """Clamped at the origin at its far end (node n-1), extending along +x towards the tip."""
    rod = Rod(profile, n_nodes)
    d = np.array([math.cos(pitch_rad), 0.0, math.sin(pitch_rad)])
    rod.set_shape(np.array([d * rod.total_length_m, [0.0, 0.0, 0.0]]))
    rod.set_clamp("clamp", Clamp(n_nodes - 1, np.zeros(3), tangent=-d))
    return rod


def tip_drop_m(rod: Rod) -> float:
    assert rod.solve_static().converged
    return -float(rod.tip_position_m[2])


# ----- small deflection: Euler-Bernoulli --------------------------------------------------------
def test_uniform_load_tip_deflection_is_w_l4_over_8_ei():
    p = bare()
    w = p.mass_per_m_kg * G
    expected = w * p.length_m**4 / (8 * p.ei_nm2)
    assert tip_drop_m(horizontal_cantilever(p, 41)) == pytest.approx(expected, rel=0.05)


def test_tip_point_load_deflection_is_p_l3_over_3_ei():
    p = bare()
    rod = horizontal_cantilever(p, 41)
    own = tip_drop_m(rod)
    rod.add_point_mass("load", 0, 0.2)
    expected = 0.2 * G * p.length_m**3 / (3 * p.ei_nm2)
    assert tip_drop_m(rod) - own == pytest.approx(expected, rel=0.05)


def test_error_against_euler_bernoulli_decreases_with_nodes():
    p = bare()
    expected = p.mass_per_m_kg * G / (8 * p.ei_nm2)
    errors = [abs(tip_drop_m(horizontal_cantilever(p, n)) / expected - 1) for n in (6, 11, 21, 41)]
    assert all(a > b for a, b in zip(errors, errors[1:], strict=False)), errors
    assert errors[-1] < 0.01
    assert errors[0] / errors[-1] > 20  # second order: h^2 gives 8^2 = 64


def test_rigid_plug_and_tip_mass_follow_the_superposed_cantilever():
    """A clamp, 0.5 m of cable, a 5 cm plug of 30 g at its middle and a 40 g mass at the plug's
    tip: the textbook cases superposed (the plug is rigid and turns with the beam's end)."""
    a, c, ei, w_kg = 0.5, 0.05, 200.0, 0.1
    p = bare(length_m=a, ei_nm2=ei, mass_per_m_kg=w_kg).with_changes(
        plug_length_m=c, plug_mass_kg=0.03, plug_radius_m=0.01
    )
    rod = horizontal_cantilever(p, 42)
    rod.add_point_mass("tip", 0, 0.04)
    w, F = w_kg * G, (0.03 + 0.04) * G
    M = 0.03 * G * c / 2 + 0.04 * G * c
    delta = w * a**4 / (8 * ei) + F * a**3 / (3 * ei) + M * a**2 / (2 * ei)
    theta = w * a**3 / (6 * ei) + F * a**2 / (2 * ei) + M * a / ei
    assert tip_drop_m(rod) == pytest.approx(delta + theta * c, rel=0.02)
    axis = rod.tip_axis
    assert -math.atan2(axis[2], axis[0]) == pytest.approx(theta, rel=0.02)
    assert np.linalg.norm(rod.positions_m[0] - rod.positions_m[1]) == pytest.approx(c, rel=1e-4)


# ----- large deflection ---------------------------------------------------------------------------
def elastica_tip(length_m: float, ei_nm2: float, w_npm: float, steps: int = 400):
    """Tip (x, z) of a heavy cantilever clamped horizontally, by shooting on the inextensible
    elastica EI theta'' = w (L - s) cos(theta), theta(0) = 0, theta'(L) = 0 (RK4)."""
    h = length_m / steps

    def shoot(kappa0):
        th, k, x, z = 0.0, kappa0, 0.0, 0.0
        for i in range(steps):
            s = i * h

            def f(s, th, k):
                return k, w_npm * (length_m - s) * math.cos(th) / ei_nm2, math.cos(th), math.sin(th)

            a = f(s, th, k)
            b = f(s + h / 2, th + h / 2 * a[0], k + h / 2 * a[1])
            c = f(s + h / 2, th + h / 2 * b[0], k + h / 2 * b[1])
            d = f(s + h, th + h * c[0], k + h * c[1])
            th += h / 6 * (a[0] + 2 * b[0] + 2 * c[0] + d[0])
            k += h / 6 * (a[1] + 2 * b[1] + 2 * c[1] + d[1])
            x += h / 6 * (a[2] + 2 * b[2] + 2 * c[2] + d[2])
            z += h / 6 * (a[3] + 2 * b[3] + 2 * c[3] + d[3])
        return k, x, z

    lo, hi = -w_npm * length_m**2 / ei_nm2, 0.0  # the root lies between: bisection
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if shoot(mid)[0] > 0:
            hi = mid
        else:
            lo = mid
    _, x, z = shoot(0.5 * (lo + hi))
    return x, z


@pytest.mark.parametrize("ei_nm2", [0.05, 0.01])
def test_large_deflection_matches_the_elastica(ei_nm2):
    p = bare(length_m=0.6, ei_nm2=ei_nm2, mass_per_m_kg=0.075)
    rod = horizontal_cantilever(p, 61)
    assert rod.solve_static().converged
    x, z = elastica_tip(0.6, ei_nm2, 0.075 * G)
    assert z < -0.1  # large: not a small deflection
    assert np.linalg.norm(rod.tip_position_m[[0, 2]] - [x, z]) < 0.01 * 0.6


def test_long_heavy_rod_from_a_horizontal_clamp_hangs_nearly_vertically():
    rod = horizontal_cantilever(PROFILES["hdmi"], 41)
    assert rod.solve_static().converged
    axis = rod.tip_axis
    assert math.degrees(math.atan2(axis[2], abs(axis[0]))) < -80
    assert rod.tip_position_m[2] < -0.7 * rod.total_length_m


# ----- axial: inextensibility, Hooke --------------------------------------------------------------
@pytest.mark.parametrize("name", ["power", "hdmi"])
def test_inextensible_within_1_percent_under_a_20_n_pull(name):
    p = PROFILES[name]
    rod = Rod(p, 41, gravity_mps2=(0.0, 0.0, 0.0))
    rod.set_clamp("tip", Clamp(0, np.zeros(3)))
    rod.set_clamp("far", Clamp(rod.n_nodes - 1, [rod.total_length_m, 0.0, 0.0]))
    assert rod.solve_static().converged
    for stretch_m in np.linspace(0.0, 2e-3, 41):  # pull until 20 N
        rod.set_clamp("far", Clamp(rod.n_nodes - 1, [rod.total_length_m + stretch_m, 0, 0]))
        assert rod.update().converged
        pull_n = rod.reaction_force_n("far")[0]
        if pull_n >= 20.0:
            break
    assert pull_n >= 20.0
    assert rod.max_strain < 0.01
    # Hooke: strain F / EA
    cable = np.linalg.norm(np.diff(rod.positions_m, axis=0), axis=1) / rod.rest_lengths_m
    assert cable - 1 == pytest.approx(np.full(cable.size, pull_n / p.axial_stiffness_n), rel=1e-3)
    assert rod.reaction_force_n("tip") == pytest.approx([-pull_n, 0, 0], abs=1e-6)


# ----- reactions, balance ----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["power", "hdmi"])
def test_clamp_reaction_of_a_hanging_rod_is_its_weight(name):
    p = PROFILES[name]
    rod = Rod(p, 41)
    rod.set_shape(np.array([[0, 0, -rod.total_length_m], [0, 0, 0]]))
    rod.set_clamp("hook", Clamp(rod.n_nodes - 1, np.zeros(3)))
    rod.add_point_mass("weight", 0, 0.05)
    assert rod.solve_static().converged
    weight_n = (p.mass_per_m_kg * p.length_m + p.plug_mass_kg + 0.05) * G
    assert rod.reaction_force_n("hook") == pytest.approx([0, 0, weight_n], rel=1e-6, abs=1e-9)
    assert rod.tip_position_m == pytest.approx([0, 0, -rod.total_length_m], abs=1e-3)


def test_cantilever_clamp_torque_balances_the_weight_moment():
    p = bare()
    rod = horizontal_cantilever(p, 41)
    assert rod.solve_static().converged
    w = p.mass_per_m_kg * G
    assert rod.reaction_force_n("clamp") == pytest.approx(
        [0, 0, w * p.length_m], rel=1e-6, abs=1e-8
    )
    torque = rod.reaction_torque_nm("clamp")
    assert torque == pytest.approx([0, -w * p.length_m**2 / 2, 0], rel=1e-3, abs=1e-6)


def test_wall_is_respected_and_its_force_balances():
    """A rod clamped 0.3 m in front of the wall, pointing at it: it must bend along the wall;
    clamp + wall + weight sum to zero."""
    p = PROFILES["power"]
    rod = Rod(p, 41)
    wall_y = -0.5
    rod.set_shape(np.array([[0, -0.49, -0.45], [0, -0.49, 0.3], [0, -0.2, 0.3]]))
    rod.set_wall(wall_y)
    rod.set_clamp("clamp", Clamp(rod.n_nodes - 1, [0, -0.2, 0.3], tangent=[0, 1, 0]))
    assert rod.solve_static().converged
    X = rod.positions_m
    assert np.all(X[:, 1] >= wall_y - 1e-9)
    assert rod.wall_contact_nodes.size > 0
    assert rod.wall_contact_force_n > 0
    weight = (p.mass_per_m_kg * p.length_m + p.plug_mass_kg) * G
    total = rod.reaction_force_n("clamp") + [0, rod.wall_contact_force_n, 0] + [0, 0, -weight]
    assert total == pytest.approx(np.zeros(3), abs=1e-6)
    assert rod.max_strain < 0.01


def test_exempt_node_may_pass_the_wall_and_geometry_queries():
    """The plug tip entering a socket's hole is exempt; distances to a straight rod are exact."""
    rod = Rod(bare(ei_nm2=1e4), 11)  # a stiff 1 m rod clamped 0.95 m from the wall
    rod.set_shape(np.array([[0.0, -0.05, 0.0], [0.0, 0.95, 0.0]]))
    rod.set_wall(0.0, exempt_nodes=(0,))
    rod.set_clamp("clamp", Clamp(10, [0.0, 0.95, 0.0], tangent=[0.0, 1.0, 0.0]))
    assert rod.solve_static().converged
    assert rod.tip_position_m[1] == pytest.approx(-0.05, abs=1e-4)
    assert rod.wall_contact_nodes.size == 0 and rod.wall_contact_force_n == 0.0
    straight = horizontal_cantilever(bare(ei_nm2=1e6), 11)
    straight.solve_static()
    assert straight.distance_m([0.55, 0.0, 0.03]) == pytest.approx(0.03, abs=1e-6)
    assert straight.nearest_node([0.52, 0.2, 0.0]) == 10 - 5  # nodes run tip (x=1) to clamp
    assert straight.segment_tension_n == pytest.approx(np.zeros(10), abs=1e-6)


# ----- clamps ---------------------------------------------------------------------------------
def socket_gripper_anchor(n_nodes: int) -> tuple[Rod, int, np.ndarray, np.ndarray]:
    rod = Rod(PROFILES["power"], n_nodes)
    face, axis = np.array([0.1, -0.59, 0.35]), np.array([0.0, 1.0, 0.0])
    rod.set_shape(np.array([face, face + [0, 0.3, -0.1], [0.3, -0.3, -0.2], [0.35, -0.4, 0.02]]))
    rod.set_clamp("socket", Clamp(0, face, tangent=axis))
    rod.set_clamp("anchor", Clamp(rod.n_nodes - 1, [0.35, -0.4, 0.02]))
    k = int(np.argmin(np.abs(rod.arc_length_m - 0.32)))
    t_grip = np.array([0.0, 0.8, -0.6])
    rod.set_clamp("gripper", Clamp(k, [0.12, -0.35, 0.30], tangent=t_grip))
    assert rod.solve_static().converged
    return rod, k, face, t_grip


def test_socket_holds_the_plug_and_the_gripper_the_cable_direction():
    rod, k, face, t_grip = socket_gripper_anchor(41)
    assert rod.tip_position_m == pytest.approx(face, abs=1e-9)
    assert rod.tip_axis == pytest.approx([0, -1, 0], abs=1e-9)
    assert rod.positions_m[k] == pytest.approx([0.12, -0.35, 0.30], abs=1e-9)

    def angles_deg(rod, k):
        """Of the two segments beside the gripper, from the gripper's direction."""
        e = np.diff(rod.positions_m[k - 1 : k + 2], axis=0)
        e /= np.linalg.norm(e, axis=1)[:, None]
        return np.degrees(np.arccos(np.clip(e @ t_grip, -1, 1)))

    # the jaws hold the direction at the node; a segment beside them, whose direction is the
    # cable's at its middle h/2 away, differs by about curvature x h/2: first order in h
    fine, k_fine, _, _ = socket_gripper_anchor(81)
    assert np.all(angles_deg(rod, k) > 1.6 * angles_deg(fine, k_fine))
    with pytest.raises(ValueError, match="overlaps"):
        rod.set_clamp("other", Clamp(1, face))  # node 1 is held by the socket (rigid plug)


def test_moved_clamps_warm_updates_reach_the_static_equilibrium():
    p = PROFILES["hdmi"]
    rod = Rod(p, 41)
    rod.set_shape(np.array([[0, 0, 0], [0, 0.3, -0.2], [0.2, 0.5, -0.3]]))
    rod.set_clamp("anchor", Clamp(rod.n_nodes - 1, rod.positions_m[-1]))
    k = 12
    start = rod.positions_m[k]
    rod.set_clamp("gripper", Clamp(k, start, tangent=[0, 1, 0]))
    assert rod.solve_static().converged
    iterations = []
    for i in range(1, 101):  # 0.1 m/s, 1 deg/step turns, 200 Hz
        a = math.radians(0.3 * i)
        rod.set_clamp(
            "gripper", Clamp(k, start + [0, 0.0005 * i, 0], tangent=[math.sin(a), math.cos(a), 0])
        )
        status = rod.update()
        assert status.converged
        iterations.append(status.iterations)
    assert np.median(iterations) <= 3
    fresh = Rod(p, 41)
    fresh.set_shape(rod.positions_m + [0.0, 0.0, 0.02])  # from elsewhere
    for name, clamp in rod.clamps.items():
        fresh.set_clamp(name, clamp)
    assert fresh.solve_static().converged
    assert np.abs(fresh.positions_m - rod.positions_m).max() < 1e-5


def test_point_mass_added_then_removed_restores_the_shape():
    rod = horizontal_cantilever(PROFILES["power"].with_changes(length_m=0.3), 31)
    rod.solve_static()
    before = rod.positions_m
    rod.add_point_mass("exp3", 0, 0.1)
    rod.solve_static()
    assert rod.tip_position_m[2] < before[0, 2] - 0.01
    rod.remove_point_mass("exp3")
    rod.solve_static()
    assert np.abs(rod.positions_m - before).max() < 1e-6


def test_same_inputs_same_rod():
    def run():
        rod = Rod(PROFILES["hdmi"], 33)
        rod.set_clamp("far", Clamp(32, [1.0, 0.0, 0.0]))
        rod.set_clamp("tip", Clamp(0, [0.0, 0.0, 0.0], tangent=[1, 0, 0]))
        rod.set_wall(-0.01)
        rod.solve_static()
        for i in range(20):
            rod.set_clamp("tip", Clamp(0, [0.0, 0.002 * i, 0.001 * i], tangent=[1, 0.01 * i, 0]))
            rod.update()
        return rod.positions_m

    assert np.array_equal(run(), run())


# ----- the energy's gradient -------------------------------------------------------------------
def test_energy_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    rod = Rod(PROFILES["power"], 12)
    rod.set_shape(np.array([[0, 0, 0], [0.4, 0.3, -0.2], [0.9, 0.2, 0.1]]))
    rod.set_clamp("g", Clamp(5, [0.3, 0.25, -0.1], tangent=[1, 1, 0]))
    problem = rod._build_problem()
    X = rod.positions_m + rng.normal(0, 2e-3, (12, 3))

    def energy(X):
        return problem.evaluate(X).energy_j + float(np.sum(problem.gravity_gradient * X))

    g = problem.evaluate(X).gradient
    h = 1e-7
    fd = np.zeros_like(X)
    for i in range(12):
        for c in range(3):
            d = np.zeros_like(X)
            d[i, c] = h
            fd[i, c] = (energy(X + d) - energy(X - d)) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-4, abs=1e-3 * np.abs(fd).max() * 1e-3)


def test_exact_hessian_matches_finite_differences_of_the_gradient():
    from sim.rod_energy import KD

    rng = np.random.default_rng(4)
    rod = Rod(PROFILES["hdmi"], 8)
    rod.set_shape(np.array([[0, 0, 0], [0.1, 0.05, -0.1], [0.3, 0.0, 0.05]]))
    rod.set_clamp("g", Clamp(3, rod.positions_m[3], tangent=[1, 0.2, 0]))
    problem = rod._build_problem()
    X = rod.positions_m + rng.normal(0, 3e-3, (8, 3))  # stretched and compressed segments
    ev = problem.evaluate(X)
    ab = problem.hessian.assemble(problem.ab_constant, ev.stretch, True, 0.0)
    H = np.zeros((24, 24))
    for d in range(KD + 1):
        for c in range(d, 24):
            H[c - d, c] = H[c, c - d] = ab[KD - d, c]
    fd = np.zeros((24, 24))
    h = 1e-7
    for d in range(24):
        dX = np.zeros(24)
        dX[d] = h
        dX = dX.reshape(8, 3)
        fd[:, d] = (
            (problem.evaluate(X + dX).gradient - problem.evaluate(X - dX).gradient) / (2 * h)
        ).ravel()
    assert np.abs(H - fd).max() < 1e-7 * np.abs(fd).max()
    V = rng.normal(size=(8, 3))
    assert problem.hessian_times(ev.stretch, True, V).ravel() == pytest.approx(H @ V.ravel())


# ----- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "make",
    [
        lambda: Clamp(0, [np.nan, 0, 0]),
        lambda: Clamp(0, [0, 0]),
        lambda: Clamp(0, [0, 0, 0], tangent=[0, 0, 0]),
        lambda: Rod(PROFILES["power"], 2),
        lambda: Rod(PROFILES["power"]).set_clamp("x", Clamp(41, [0, 0, 0])),
        lambda: Rod(PROFILES["power"]).add_point_mass("x", 0, -1.0),
        lambda: Rod(PROFILES["power"]).set_shape(np.zeros((1, 3))),
        lambda: PROFILES["power"].with_changes(ei_nm2=-1.0),
        lambda: Rod(PROFILES["power"]).reaction_force_n("nobody"),
    ],
)
def test_bad_input_is_a_clear_value_error(make):
    with pytest.raises(ValueError, match="expected|no clamp"):
        make()


# ----- fuzz: invariants over seeded random manipulation ------------------------------------------
def random_run(rng, p, steps, step_m, turn_rad, jump_m, slack=True):
    """The plug seated at the wall, the far end hanging from an anchor (slack, as in the world;
    or ``slack=False``: hanging straight from the anchor, taut below a grasp); grasp, unplug,
    random moves and turns, tip loads, releases. Yields (rod, status, k, anchor, wall_y)."""
    wall_y = -0.6
    rod = Rod(p, 25)
    anchor = np.array([0.3, -0.35, 0.0])
    rod.set_shape(np.array([[0.0, wall_y + 0.01, 0.3], [0.1, -0.45, 0.1], anchor]))
    rod.set_wall(wall_y)
    rod.set_clamp("anchor", Clamp(24, anchor, tangent=[0, 0, -1] if slack else None))
    if slack:
        rod.set_clamp("socket", Clamp(0, [0.0, wall_y + 0.01, 0.3], tangent=[0, 1, 0]))
    assert rod.solve_static().converged
    k = int(rng.integers(5, 15))
    grip, tangent = rod.positions_m[k], rod.tangent(k)
    rod.set_clamp("gripper", Clamp(k, grip, tangent=tangent))
    rod.remove_clamp("socket")
    reach = 0.9 * (rod.arc_length_m[24] - rod.arc_length_m[k]) if slack else 0.0
    since_event = 0
    for _ in range(steps):
        event = rng.random()
        since_event = 0 if event < 0.06 or event > 0.97 else since_event + 1
        if event < 0.03:
            rod.remove_clamp("gripper")
        elif event < 0.06:
            rod.add_point_mass("w", 0, float(rng.choice([0.0, 0.02, 0.05, 0.1])))
        else:
            grip = grip + rng.normal(0, jump_m if event > 0.97 else step_m, 3)
            grip[1] = max(grip[1], wall_y + 0.02)
            if reach and np.linalg.norm(grip - anchor) > reach:
                grip = anchor + (grip - anchor) * reach / np.linalg.norm(grip - anchor)
            tangent = tangent + rng.normal(0, turn_rad, 3)
            rod.set_clamp("gripper", Clamp(k, grip, tangent=tangent))
        yield rod, rod.update(), since_event, (k, anchor, wall_y)


def check_invariants(rod, status, k, anchor, wall_y):
    X = rod.positions_m
    assert np.all(np.isfinite(X)) and math.isfinite(status.residual_n)
    assert np.all(X[:, 1] >= wall_y - 1e-9)
    assert X[24] == pytest.approx(anchor, abs=1e-12)
    if "gripper" in rod.clamps:
        assert X[k] == pytest.approx(rod.clamps["gripper"].position_m, abs=1e-12)
        assert np.all(np.isfinite(rod.reaction_force_n("gripper")))


def test_seeded_task_like_manipulation_converges_and_keeps_the_invariants():
    """Moves of ~1 mm and turns of ~0.01 rad a step (the arm's 0.3 m/s, 0.6 rad/s at 200 Hz),
    a 1 cm jump now and then, within the cable's reach."""
    rng = np.random.default_rng(11)
    steady = []
    for trial in range(4):
        p = PROFILES["power" if trial % 2 else "hdmi"]
        for i, (rod, status, since_event, where) in enumerate(
            random_run(rng, p, 50, 0.001, 0.01, 0.01)
        ):
            check_invariants(rod, status, *where)
            assert status.max_strain < 0.01
            if i >= 10 and since_event >= 8:  # not settling after an unplug, jump, load
                steady.append(status.converged)
    assert len(steady) > 50 and np.mean(steady) > 0.95


def test_seeded_abuse_never_raises_nor_breaks_the_invariants():
    """Random directions every step, 5 cm jumps, pulls beyond the cable's length."""
    rng = np.random.default_rng(12)
    for trial in range(2):
        p = PROFILES["power" if trial % 2 else "hdmi"]
        for rod, status, _, where in random_run(rng, p, 30, 0.01, 1.0, 0.05, slack=False):
            check_invariants(rod, status, *where)
