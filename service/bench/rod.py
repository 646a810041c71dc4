"""`cableplug bench rod`: the cable rod's update step in a task-like run, per profile.

The run, at the world's step (200 Hz of simulated time): the plug seated in a socket on the wall
(y = -0.60 m), the far end on an anchor; the gripper grasps the cable at d_s = 0.24 m, pulls
along +y at 0.1 m/s until the socket's pull exceeds the magnets' 8 N (the socket clamp is then
released, the plug drops), goes on to 0.12 m, then moves on an alignment-like path (a 6 cm
circle at 0.15 m/s while its direction turns at up to 0.3 rad/s) and halfway hangs a 50 g tip
mass on the plug (the paper's Experiment 3). Each step moves the gripper clamp and calls
``Rod.update()``.

Figures per phase: wall time and the thread's CPU time of one update [ms] (median, p99, max;
wall time is inflated when other processes share the cores, CPU time is the work), Newton
iterations, the share of updates that converged. "steady" is every step but the 20 after a
release or a new load, the quasi-static jumps that take a few updates to settle.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from service.cli.output import add_json_arg, progress, table, write_json
from sim.cable import PROFILES
from sim.rod import DEFAULT_NODES, Clamp, Rod

STEP_S = 0.005
MAGNET_N = 8.0
FACE_M = np.array([0.10, -0.59, 0.35])
ANCHOR_M = np.array([0.35, -0.40, 0.02])
BUDGET_MS = 1.0


def seated_rod(profile_name: str, n_nodes: int) -> Rod:
    p = PROFILES[profile_name]
    rod = Rod(p, n_nodes)
    rod.set_shape(
        np.array(
            [
                FACE_M,
                FACE_M + [0, p.plug_length_m, 0],
                FACE_M + [0.05, 0.2, -0.1],
                [0.3, -0.3, -0.2],
                ANCHOR_M,
            ]
        )
    )
    rod.set_clamp("socket", Clamp(0, FACE_M, tangent=np.array([0.0, 1.0, 0.0])))
    rod.set_clamp("anchor", Clamp(n_nodes - 1, ANCHOR_M))
    rod.set_wall(-0.60)
    return rod


def gripper_path(t_s: float, start_m: np.ndarray, tangent: np.ndarray, pull_end_s: float):
    """Gripper position and cable direction at time t: the pull, then the circle."""
    if t_s < pull_end_s:
        return start_m + [0.0, 0.1 * t_s, 0.0], tangent
    a = 2.5 * (t_s - pull_end_s)  # 0.15 m/s on a 6 cm radius
    centre = start_m + [0.0, 0.1 * pull_end_s, 0.0]
    turn = 0.12 * math.sin(a)  # <= 0.3 rad/s
    c, s = math.cos(turn), math.sin(turn)
    direction = np.array(
        [c * tangent[0] - s * tangent[1], s * tangent[0] + c * tangent[1], tangent[2]]
    )
    return centre + 0.06 * np.array([math.sin(a), 0.0, 1.0 - math.cos(a)]), direction


def run_profile(profile_name: str, n_nodes: int, steps: int) -> dict:
    rod = seated_rod(profile_name, n_nodes)
    t0 = time.perf_counter()
    initial = rod.solve_static()
    initial_ms = (time.perf_counter() - t0) * 1e3
    k = int(np.argmin(np.abs(rod.arc_length_m - 0.24)))
    start, tangent = rod.positions_m[k], rod.tangent(k)
    rod.set_clamp("gripper", Clamp(k, start, tangent=tangent))
    wall, cpu, iterations, converged, settling = [], [], [], [], []
    unplug_s, settle_until = None, -1
    for i in range(steps):
        t = i * STEP_S
        position, direction = gripper_path(t, start, tangent, 1.2)
        rod.set_clamp("gripper", Clamp(k, position, tangent=direction))
        if i == steps // 2:
            rod.add_point_mass("exp3", 0, 0.05)
            settle_until = i + 20
        w0, c0 = time.perf_counter(), time.thread_time()
        status = rod.update()
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - w0)
        iterations.append(status.iterations)
        converged.append(status.converged)
        settling.append(i <= settle_until)
        if unplug_s is None and -rod.reaction_force_n("socket")[1] > MAGNET_N:
            rod.remove_clamp("socket")
            unplug_s, settle_until = t, i + 20
    steady = ~np.array(settling)
    return {
        "profile": profile_name,
        "nodes": n_nodes,
        "steps": steps,
        "initial_solve": {
            "ms": initial_ms,
            "iterations": initial.iterations,
            "converged": initial.converged,
        },
        "unplugged_at_s": unplug_s,
        "max_strain": rod.max_strain,
        "all": _stats(wall, cpu, iterations, converged, np.ones(steps, bool)),
        "steady": _stats(wall, cpu, iterations, converged, steady),
        "settling": _stats(wall, cpu, iterations, converged, ~steady),
    }


def _stats(wall, cpu, iterations, converged, mask) -> dict:
    if not np.any(mask):
        return {}
    w, c = np.asarray(wall)[mask] * 1e3, np.asarray(cpu)[mask] * 1e3
    it = np.asarray(iterations)[mask]
    return {
        "wall_median_ms": float(np.median(w)),
        "wall_p99_ms": float(np.percentile(w, 99)),
        "wall_max_ms": float(w.max()),
        "cpu_median_ms": float(np.median(c)),
        "cpu_p99_ms": float(np.percentile(c, 99)),
        "iterations_median": float(np.median(it)),
        "iterations_max": int(it.max()),
        "converged_share": float(np.mean(np.asarray(converged)[mask])),
        "updates": int(mask.sum()),
    }


def run(args: argparse.Namespace) -> int:
    if args.steps < 400 or not 3 <= args.nodes <= 400:
        print(
            f"cableplug bench rod: expected --steps >= 400 and --nodes in [3, 400], got "
            f"{args.steps} and {args.nodes}",
            file=sys.stderr,
        )
        return 2
    results = []
    for name in args.profile or sorted(PROFILES):
        progress(f"rod: {name}, {args.nodes} nodes, {args.steps} steps")
        results.append(run_profile(name, args.nodes, args.steps))
    rows = []
    for r in results:
        for phase in ("steady", "settling", "all"):
            s = r[phase]
            if s:
                times = [
                    s[key]
                    for key in ("wall_median_ms", "wall_p99_ms", "cpu_median_ms", "cpu_p99_ms")
                ]
                rows.append(
                    [
                        f"{r['profile']} {phase}",
                        *(f"{t:.3f}" for t in times),
                        f"{s['iterations_median']:.0f}",
                        s["iterations_max"],
                        f"{100 * s['converged_share']:.1f} %",
                    ]
                )
    print(
        table(
            [
                "update [ms]",
                "wall med",
                "wall p99",
                "cpu med",
                "cpu p99",
                "iter med",
                "iter max",
                "converged",
            ],
            rows,
        )
    )
    for r in results:
        print(
            f"{r['profile']}: initial solve {r['initial_solve']['ms']:.1f} ms "
            f"({r['initial_solve']['iterations']} iterations), unplugged at "
            f"{r['unplugged_at_s']} s, max strain {r['max_strain']:.1e}"
        )
    load = os.getloadavg()[0]
    worst = max(r["steady"]["cpu_median_ms"] for r in results)
    print(
        f"steady update cpu median {worst:.3f} ms: "
        f"{'within' if worst <= BUDGET_MS else 'OVER'} the {BUDGET_MS:.0f} ms budget "
        f"(load average {load:.1f} on {os.cpu_count()} cores)"
    )
    write_json(args.json, {"results": results, "load_average": load, "budget_ms": BUDGET_MS})
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("rod", help="the cable rod's update step in a task-like run")
    p.add_argument(
        "--profile",
        action="append",
        choices=sorted(PROFILES),
        help="profile (repeatable; default: all)",
    )
    p.add_argument(
        "--nodes", type=int, default=DEFAULT_NODES, help=f"rod nodes (default {DEFAULT_NODES})"
    )
    p.add_argument("--steps", type=int, default=2000, help="world steps of 5 ms (default 2000)")
    add_json_arg(p)
    p.set_defaults(func=run)
