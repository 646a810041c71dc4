"""`cableplug bench grasp`: Experiment 1 of the paper (IV), the three initial cable states.

For each of left, middle, right (``sim.scenario.INITIAL_DX_M``; left = +x as seen from the
robot) and each of ``--seeds`` scenes, the whole service runs the task with
``stop_after="grasp"``. Figures: grasp success by the service's verdict and by the truth
(``truth.gripper_holding``), and the model the service holds when the grasp phase starts (the
CableModel on ``model/cable``, fitted at Initialize), in the form of the paper's Table I:
x = a0 + a1 y + a2 y², z = b0 + b1 y + b2 y² (eqs. 2, 3), metres in the world frame.

The coefficients depend on the frame's origin (the paper's: its robot base; here: the JACO base,
the wall at y ≈ -0.6 m), so they are comparable in sign and trend, not in value.
"""

from __future__ import annotations

import argparse
import asyncio
import time
from typing import Any

from service.bench.meta import add_common_args, base_config, finish, metadata
from service.cli.output import add_json_arg, table, write_json
from service.experiments.paper import TABLE_I
from service.experiments.runs import INITIALS, run_trials
from sim.harness.trials import Trial


def model_row(t: Trial | dict[str, Any]) -> dict[str, Any]:
    """One trial's grasp verdicts and its model at the grasp phase's start."""
    r = t.to_dict() if isinstance(t, Trial) else t
    m = r["extra"].get("model_at_grasp")
    coeffs = None
    if m is not None and m.get("valid"):
        coeffs = [float(v) for v in (*m["a"], *m["b"])]
    return {
        "seed": r["seed"],
        "initial": r["initial"],
        "success": r["success"],
        "truth_success": r["truth_success"],
        "false_success": r["false_success"],
        "grasp_s": r["phase_durations_s"].get("grasp"),
        "retries": r["retries"].get("grasp", 0),
        "failure_reason": r["failure_reason"],
        "model_valid": coeffs is not None,
        "coefficients": coeffs,
        "grasp_arc_length_m": m.get("grasp_arc_length_m") if m else None,
    }


def table_i(rows: list[dict[str, Any]]) -> str:
    """Table I: one line per trial (this run) and the paper's line for its initial state."""
    out = []
    for r in rows:
        c = r["coefficients"]
        cells = [f"{v:.3f}" for v in c] if c else ["-"] * 6
        out.append([f"{r['initial']} seed {r['seed']}", *cells])
        out.append([f"{r['initial']} (paper)", *(f"{v:.3f}" for v in TABLE_I[r["initial"]])])
    return table(["state", "a0", "a1", "a2", "b0", "b1", "b2"], out)


def success_table(rows: list[dict[str, Any]]) -> str:
    def yn(v: bool | None) -> str:
        return {True: "yes", False: "NO", None: "-"}[v]

    return table(
        ["state", "seed", "grasped (service)", "holding (truth)", "grasp [s]", "retries"],
        [
            [
                r["initial"],
                r["seed"],
                yn(r["success"]),
                yn(r["truth_success"]),
                "-" if r["grasp_s"] is None else f"{r['grasp_s']:.2f}",
                r["retries"],
            ]
            for r in rows
        ],
    )


async def _all(args: argparse.Namespace, cfg) -> list[Trial]:
    out: list[Trial] = []
    for initial in INITIALS:
        out += await run_trials(args, cfg, args.cable, args.seeds, "grasp", initial=initial)
    return out


def experiment(args: argparse.Namespace, cfg) -> dict[str, Any]:
    """Run the experiment; the figures (no metadata)."""
    trials = asyncio.run(_all(args, cfg))
    rows = [model_row(t) for t in trials]
    return {
        "rows": rows,
        "paper_table_i": TABLE_I,
        "grasp_successes": sum(r["success"] for r in rows),
        "truth_successes": sum(bool(r["truth_success"]) for r in rows),
        "false_successes": sum(r["false_success"] for r in rows),
        "limit_violations": sum(t.limit_violations for t in trials),
        "trials": [t.to_dict() for t in trials],
    }


def run(args: argparse.Namespace) -> int:
    cfg = base_config(args)
    meta = metadata("grasp", cfg, args)
    wall0 = time.perf_counter()
    res = experiment(args, cfg)
    print(f"Experiment 1: grasp from three initial states, cable {args.cable}")
    print(success_table(res["rows"]))
    print()
    print("Table I: the model at Initialize (x = a0 + a1 y + a2 y^2, z = b0 + b1 y + b2 y^2)")
    print(table_i(res["rows"]))
    write_json(
        args.json,
        {
            **finish(meta, time.perf_counter() - wall0),
            "cable": args.cable,
            "seed": args.seed,
            **res,
        },
    )
    n = len(res["rows"])
    return 0 if res["grasp_successes"] == n and res["false_successes"] == 0 else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("grasp", help="Experiment 1: grasp from left/middle/right, Table I")
    p.add_argument(
        "--cable",
        choices=["power", "hdmi"],
        default=None,
        help="cable preset (default: the configuration's [sim] cable / [sim.cable], power)",
    )
    p.add_argument("--seeds", type=int, default=1, help="scenes per initial state (default 1)")
    p.add_argument("--initial", default="cycle", help=argparse.SUPPRESS)
    add_common_args(p, timeout_s=40.0)
    add_json_arg(p)
    p.set_defaults(func=run)
