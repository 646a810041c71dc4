"""`cableplug bench align`: the pose-alignment experiment (paper IV, Experiment 2) on the simulator.

Each trial starts at the Pre-insert phase (the plug unplugged and held: ``align_world``) and runs
the ControlNode with the sim arm driver, stepped synchronously with the world (simulated time),
the CableModel built from the world's truth at 30 Hz, 30 ms late (not from perception +
modelling: the output says so). Success: the controller reports done within the paper's
thresholds; the truth at the end is reported beside its own estimate. Worlds whose cable cannot
reach the target from the grasp (slack < -5 cm) are counted as infeasible and left out of the
statistics. Paper (hardware): 5.59 s power, 12.26 s HDMI mean; target here ≤ 3 s and ≤ 6 s.
"""

from __future__ import annotations

import argparse
import asyncio
import time
from dataclasses import asdict

import numpy as np

from service.bus import Bus
from service.bus.loopback import loopback_config
from service.cli.output import add_json_arg, progress, table, write_json
from service.control.config import ControlConfig
from sim.harness.align_world import AlignResult, run_sync_trial


async def _trials(args: argparse.Namespace) -> list[AlignResult]:
    cfg = ControlConfig()
    out: list[AlignResult] = []
    bus = Bus.open(loopback_config(), robot="bench-align")
    try:
        seed = args.seed
        while len([r for r in out if r.state != "infeasible"]) < args.trials:
            t = time.perf_counter()
            try:
                r = await run_sync_trial(
                    seed,
                    args.cable,
                    args.law,
                    cfg,
                    bus=bus,
                    tip_mass_kg=args.tip_mass_g / 1000.0,
                    timeout_s=args.timeout,
                    min_slack_m=-0.05,
                )
            except RuntimeError as e:  # set-up failed (grasp): not a control trial
                progress(f"seed {seed}: set-up failed: {e}")
                seed += 1
                continue
            out.append(r)
            progress(
                f"seed {seed}: {r.state} {r.time_s:.2f} s ({time.perf_counter() - t:.1f} s wall)"
            )
            seed += 1
    finally:
        bus.close()
    return out


def summarize(results: list[AlignResult]) -> dict:
    ran = [r for r in results if r.state != "infeasible"]
    ok = [r for r in ran if r.success]
    ts = np.array([r.time_s for r in ok]) if ok else np.array([np.nan])
    return {
        "trials": len(ran),
        "infeasible_skipped": len(results) - len(ran),
        "success_rate": len(ok) / max(1, len(ran)),
        "time_mean_s": float(np.mean(ts)),
        "time_p50_s": float(np.median(ts)),
        "time_max_s": float(np.max(ts)),
        "true_position_error_max_m": max((r.true_position_error_m for r in ok), default=None),
        "true_rotation_error_max_rad": max((r.true_rotation_error_rad for r in ok), default=None),
        "velocity_limit_hits": sum(r.velocity_limit_hits for r in ran),
        "position_limit_hits": sum(r.position_limit_hits for r in ran),
    }


def run(args: argparse.Namespace) -> int:
    results = asyncio.run(_trials(args))
    s = summarize(results)
    law = args.law or ControlConfig().align.law
    print(
        f"alignment, cable {args.cable}, law {law}, model from simulator truth "
        f"(30 Hz, 30 ms late), tip mass {args.tip_mass_g} g"
    )
    print(
        table(
            ["trials", "success", "mean s", "p50 s", "max s", "infeasible", "limit hits"],
            [
                [
                    s["trials"],
                    f"{s['success_rate']:.0%}",
                    f"{s['time_mean_s']:.2f}",
                    f"{s['time_p50_s']:.2f}",
                    f"{s['time_max_s']:.2f}",
                    s["infeasible_skipped"],
                    s["velocity_limit_hits"] + s["position_limit_hits"],
                ]
            ],
        )
    )
    write_json(
        args.json,
        {
            "cable": args.cable,
            "law": law,
            "model_source": "truth",
            "summary": s,
            "trials": [asdict(r) for r in results],
        },
    )
    return 0 if s["success_rate"] == 1.0 else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("align", help="pose-alignment convergence on the simulator")
    p.add_argument("--cable", choices=["power", "hdmi"], default="power")
    p.add_argument("--trials", type=int, default=10, help="feasible trials to run (default 10)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument(
        "--law",
        choices=["paper_pd", "tip_servo"],
        default="",
        help="alignment law (default: control.align.law)",
    )
    p.add_argument("--tip-mass-g", type=float, default=0.0, help="weight added at the tip")
    p.add_argument("--timeout", type=float, default=15.0, help="per-trial limit [sim s]")
    add_json_arg(p)
    p.set_defaults(func=run)
