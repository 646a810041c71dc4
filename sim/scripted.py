"""Scripted motions on the world's truth, for tests and benchmarks only (never the service).

A test of the world's mechanics needs an arm that goes where it is told without the service:
place it by IK at a grasp pose on the true cable, and drive the end effector with a Cartesian
velocity, the command renewed every 10 ms control period as the service's control loop does:

    q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ [v; ω]        (damped least squares, λ = 0.01)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from sim.reach import grasp_pose, solve_ik
from sim.world import World

CONTROL_PERIOD_S = 0.01


def qdot_for_twist(
    world: World, v_mps: np.ndarray, w_radps: np.ndarray | None = None
) -> np.ndarray:
    """Joint velocities [rad/s] giving the end effector the world twist (v, ω)."""
    J = world.arm.model.jacobian_world(world.arm.q_rad)
    twist = np.concatenate(
        [np.asarray(v_mps, float), np.zeros(3) if w_radps is None else np.asarray(w_radps, float)]
    )
    return J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), twist)


def place_at_grasp(world: World, arc_m: float, offset_m: ArrayLike = (0.0, 0.0, 0.0)) -> bool:
    """Place the arm (at rest, by IK) so that the jaws' centre is at the cable node nearest
    ``arc_m`` from the tip, plus ``offset_m`` (world), in the grasp pose of ARCHITECTURE.md.
    Returns whether IK converged."""
    node = int(np.argmin(np.abs(world.rod.arc_length_m - arc_m)))
    point = world.rod.positions_m[node] + np.asarray(offset_m, float)
    T = grasp_pose(point, -world.rod.tangent(node))
    q, ok = solve_ik(world.arm.model, T, world.arm.q_rad)
    if ok:
        world.place_arm(q)
    return ok


def run_for(
    world: World,
    duration_s: float,
    twist: Callable[[World], np.ndarray] | None = None,
    dt_s: float = 0.005,
    on_step: Callable[[World], bool | None] | None = None,
) -> int:
    """Step the world for ``duration_s``; when ``twist(world) -> (6,)`` is given, a new command
    from it every control period. ``on_step(world)`` returning True stops early. Returns the
    number of steps taken."""
    n = int(round(duration_s / dt_s))
    every = max(1, int(round(CONTROL_PERIOD_S / dt_s)))
    for k in range(n):
        if twist is not None and k % every == 0:
            t = np.asarray(twist(world), float)
            world.command_velocity(qdot_for_twist(world, t[:3], t[3:]), world.time_ns)
        world.step(dt_s)
        if on_step is not None and on_step(world):
            return k + 1
    return n


def constant(v_mps, w_radps=(0.0, 0.0, 0.0)) -> Callable[[World], np.ndarray]:
    """A twist function: the same world twist at every period."""
    t = np.concatenate([np.asarray(v_mps, float), np.asarray(w_radps, float)])
    return lambda world: t


def tip_servo(
    target_tip_m: np.ndarray,
    insert_dir: np.ndarray,
    gain_per_s: float = 3.0,
    max_speed_mps: float = 0.05,
    max_rate_radps: float = 0.5,
) -> Callable[[World], np.ndarray]:
    """A twist function driving the TRUE plug tip to ``target_tip_m`` with its insertion
    direction along ``insert_dir`` (a test stand-in for the service's alignment servo):

        ω = k (a × a*),   v_tip = k (p* - p_tip),   v_ee = v_tip - ω × (p_tip - p_ee)

    (the tip treated as rigidly held), both saturated."""
    goal_p = np.asarray(target_tip_m, float)
    goal_a = np.asarray(insert_dir, float) / np.linalg.norm(insert_dir)

    def twist(world: World) -> np.ndarray:
        tip, a = world.rod.tip_position_m, world.rod.tip_axis
        w = _saturate(gain_per_s * np.cross(a, goal_a), max_rate_radps)
        v_tip = _saturate(gain_per_s * (goal_p - tip), max_speed_mps)
        v = v_tip - np.cross(w, tip - world.T_world_ee[:3, 3])
        return np.concatenate([_saturate(v, 2 * max_speed_mps), w])

    return twist


def hold_pulled_out(world: World, arc_m: float, pull_m: float = 0.08) -> bool:
    """Grasp the cable ``arc_m`` from its tip, close the gripper until it holds, pull ``pull_m``
    straight out along +y at 8 cm/s and let it rest 0.2 s (where the task's pre_insert starts);
    whether the plug is then held out of its socket."""
    if not place_at_grasp(world, arc_m):
        return False
    world.command_gripper(True)
    run_for(world, 1.0, on_step=lambda w: w.gripper.holding and not w.gripper.moving)
    run_for(world, pull_m / 0.08, twist=constant([0.0, 0.08, 0.0]))
    run_for(world, 0.2)
    return world.truth().plug_state.value == "held"


def _saturate(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)
