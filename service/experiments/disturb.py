"""`cableplug bench disturb`: Experiment 3 of the paper (IV), weights added at the cable's tip
while the pose alignment runs; and the alignment experiment (Experiment 2) through the service.

Each trial runs the whole service with ``stop_after="pre_insert"`` (``--stop-after insert``:
the whole task, the weight staying on through the insertion and the verdict). When the task's status
first says ``pre_insert``, the bench adds the weight to the simulated plug
(``World.set_tip_mass``): the cable sags further under the servo, which must see it through the
camera and the model, and converge again. Figures per weight: converged or not (the service's
verdict: the ALIGN goal ended done within the paper's thresholds, 1 cm and 0.02 rad), the truth
(the true tip within the target socket's capture radius and angle), the alignment time (the
pre_insert phase's duration, all attempts), and the final true errors. The paper shows the
controller converging with 20, 50 and 100 g (no times given).

:func:`alignment_rows` (0 g) is Experiment 2 as the service runs it, from the real perception
and model, unlike `cableplug bench align` (the control engineer's: the controller alone on a
truth-fed model). Paper: 5.59 s power, 12.26 s HDMI (mean, 10 trials each).
"""

from __future__ import annotations

import argparse
import asyncio
import time
from typing import Any

import numpy as np

from service.bench.meta import add_common_args, base_config, finish, metadata
from service.cli.output import add_json_arg, table, write_json
from service.experiments.paper import ALIGN_MEAN_S
from service.experiments.runs import run_trials
from sim.harness.trials import Trial

WEIGHTS_G = (20.0, 50.0, 100.0)


def add_weight_at(phase: str, mass_kg: float):
    """An ``on_phase`` hook setting the tip's added mass to ``mass_kg`` whenever ``phase``
    begins, in every trial it is used for (setting the same mass again changes nothing)."""

    def hook(p: str, world: Any) -> None:
        if p == phase:
            world.set_tip_mass(mass_kg)

    return hook


def align_row(t: Trial | dict[str, Any], weight_g: float) -> dict[str, Any]:
    r = t.to_dict() if isinstance(t, Trial) else t
    tt = r["truth_trace"]
    return {
        "seed": r["seed"],
        "cable": r["cable"],
        "weight_g": weight_g,
        "converged": r["success"],
        "truth_success": r["truth_success"],
        "false_success": r["false_success"],
        "align_s": r["phase_durations_s"].get("pre_insert"),
        "attempts": 1 + r["retries"].get("pre_insert", 0),
        "failed_phase": r["failed_phase"],
        "failure_reason": r["failure_reason"],
        "true_final_position_error_m": tt[-1][1] if tt else None,
        "true_final_rotation_error_rad": tt[-1][2] if tt else None,
        "true_tip_radial_m": r["true_tip_radial_m"],
        "tip_mass_kg": r["tip_mass_kg"],
        # the truth's tip mass at the end is the weight asked for (the hook ran)
        "weight_applied": abs(r["tip_mass_kg"] - weight_g / 1000.0) < 1e-9,
    }


def group_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Converged count, false successes, mean / max alignment time of the converged."""
    ok = [r["align_s"] for r in rows if r["converged"] and r["align_s"] is not None]
    reached = [r for r in rows if r["failed_phase"] in (None, "pre_insert")]
    return {
        "trials": len(rows),
        "converged": sum(r["converged"] for r in rows),
        "reached_pre_insert": len(reached),
        "truth_successes": sum(bool(r["truth_success"]) for r in rows),
        "weight_not_applied": sum(not r.get("weight_applied", True) for r in rows),
        "false_successes": sum(r["false_success"] for r in rows),
        "align_mean_s": float(np.mean(ok)) if ok else None,
        "align_max_s": float(np.max(ok)) if ok else None,
    }


async def _weights(args, cfg, weights_g) -> list[tuple[float, Trial]]:
    out = []
    for w in weights_g:
        if not 0 <= w <= 500:
            raise SystemExit(f"cableplug bench disturb: weights must be in [0, 500] g, got {w}")
        hook = None if w == 0 else add_weight_at("pre_insert", w / 1000.0)
        stop_after = getattr(args, "stop_after", "pre_insert")
        for t in await run_trials(args, cfg, args.cable, args.seeds, stop_after, hook):
            out.append((w, t))
    return out


def alignment_rows(args, cfg, cable: str, n: int) -> tuple[list[dict], list[Trial]]:
    """Experiment 2 through the service: n trials of ``cable`` up to pre_insert, no weight."""
    a = argparse.Namespace(**{**vars(args), "cable": cable, "seeds": n})
    trials = [t for _, t in asyncio.run(_weights(a, cfg, (0.0,)))]
    args.speed_policy = a.speed_policy
    return [align_row(t, 0.0) for t in trials], trials


def weight_table(rows: list[dict[str, Any]]) -> str:
    def f(v, fmt):
        return "-" if v is None else fmt.format(v)

    return table(
        [
            "weight [g]",
            "seed",
            "converged",
            "truth",
            "align [s]",
            "attempts",
            "true pos err [mm]",
            "why not",
        ],
        [
            [
                f"{r['weight_g']:g}",
                r["seed"],
                "yes" if r["converged"] else "NO",
                {True: "ok", False: "FAIL", None: "-"}[r["truth_success"]],
                f(r["align_s"], "{:.2f}"),
                r["attempts"],
                f(
                    r["true_final_position_error_m"] and r["true_final_position_error_m"] * 1e3,
                    "{:.1f}",
                ),
                "" if r["converged"] else r["failure_reason"][:60],
            ]
            for r in rows
        ],
    )


def summary_table(by: dict[str, dict[str, Any]], cable: str) -> str:
    def f(v):
        return "-" if v is None else f"{v:.2f}"

    paper = ALIGN_MEAN_S[cable]
    return table(
        [
            "weight [g]",
            "converged",
            "truth ok",
            "false successes",
            "mean [s]",
            "max [s]",
            "paper mean [s]",
        ],
        [
            [
                w,
                f"{g['converged']}/{g['trials']}",
                g["truth_successes"],
                g["false_successes"],
                f(g["align_mean_s"]),
                f(g["align_max_s"]),
                f"{paper:.2f}" if w == "0" else "-",
            ]
            for w, g in by.items()
        ],
    )


def experiment(args, cfg) -> dict[str, Any]:
    weights = tuple(args.weights)
    pairs = asyncio.run(_weights(args, cfg, weights))
    rows = [align_row(t, w) for w, t in pairs]
    by = {f"{w:g}": group_summary([r for r in rows if r["weight_g"] == w]) for w in weights}
    return {
        "rows": rows,
        "by_weight_g": by,
        "limit_violations": sum(t.limit_violations for _, t in pairs),
        "trials": [t.to_dict() for _, t in pairs],
    }


def run(args: argparse.Namespace) -> int:
    cfg = base_config(args)
    meta = metadata("disturb", cfg, args)
    wall0 = time.perf_counter()
    res = experiment(args, cfg)
    print(
        f"Experiment 3: weight added at the tip when pre_insert begins, cable {args.cable}, "
        f"up to {args.stop_after}"
    )
    print(weight_table(res["rows"]))
    print()
    print(summary_table(res["by_weight_g"], args.cable))
    write_json(
        args.json,
        {
            **finish(meta, time.perf_counter() - wall0),
            "cable": args.cable,
            "seed": args.seed,
            **res,
        },
    )
    return 0 if all(r["converged"] and not r["false_success"] for r in res["rows"]) else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "disturb", help="Experiment 3: 20/50/100 g at the tip during alignment"
    )
    p.add_argument(
        "--cable",
        choices=["power", "hdmi"],
        default=None,
        help="cable preset (default: the configuration's [sim] cable / [sim.cable], power)",
    )
    p.add_argument("--seeds", type=int, default=2, help="scenes per weight (default 2)")
    p.add_argument(
        "--weights",
        type=float,
        nargs="+",
        default=list(WEIGHTS_G),
        metavar="G",
        help="weights to add [g] (default 20 50 100; 0 = Experiment 2 through the "
        "service, e.g. --weights 0 --seeds 10)",
    )
    p.add_argument(
        "--stop-after",
        choices=["pre_insert", "insert"],
        default="pre_insert",
        help="pre_insert (default): Experiment 3, the alignment under the weight, judged by the "
        "true tip in the capture zone; insert: the whole task with the weight on, judged by the "
        "plug seated in the target (a success the truth contradicts is a false success)",
    )
    p.add_argument(
        "--initial",
        default="middle",
        choices=["random", "cycle", "left", "middle", "right"],
        help="initial cable state (default middle)",
    )
    add_common_args(p, timeout_s=60.0)
    add_json_arg(p)
    p.set_defaults(func=run)
