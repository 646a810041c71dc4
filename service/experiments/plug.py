"""`cableplug bench plug`: the DRC Plug Task over N seeded scenes (paper IV, Table II timing).

Trial i runs scenario seed S + i (``sim.scenario.Scenario.from_seed``: socket positions, cable
shape, camera noise all follow from the seed) through the whole service (``trials.run_trial``:
Zenoh, the four coroutines, the phase machine, the sim drivers) on the scaled clock. The
initial cable state is ``--initial``: ``random`` (default: the bend's side offset drawn from the
whole range by the seed), ``cycle`` (left, middle, right in turn: the paper's three states), or
one fixed state.

Figures: success by the service's verdict and by the simulator's truth (plug seated in the
target socket), false successes (service success, truth failure), completion time min / max /
mean over the successful trials (simulated s), per-phase means, retries, limit violations (the
simulated arm's velocity and position limit hits, truth counters), wall time and the speed.
The paper, on hardware: 20 trials, 29.38 s min, 33.97 s max, 31.53 s mean.

Speed: ``--speed auto`` (default, ``meta.SpeedPolicy``) adapts the factor trial by trial to what
the machine keeps up with: measured on the 2-core machine shared with other work, the whole
service costs about 0.5-0.8 CPU-s per simulated second (two cameras rendered and perceived at
30 Hz, the rod at 200 Hz, the 100 Hz loop), so a fixed factor either wastes time or starves the
100 Hz loop (missed periods make stale commands: zero velocity, slower goals). Every trial
records the factor used and its keep-up; the summary gives both.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from service.bench.meta import add_common_args, base_config, finish, metadata
from service.cli.output import add_json_arg, progress, table, write_json
from service.experiments.paper import PLUG_TASK
from service.experiments.runs import INITIALS, PHASES, run_trials
from sim.harness.trials import Trial


def _stats(xs: list[float]) -> dict[str, float | None]:
    if not xs:
        return {"min": None, "max": None, "mean": None, "p50": None}
    a = np.asarray(xs, dtype=float)
    return {
        "min": float(a.min()),
        "max": float(a.max()),
        "mean": float(a.mean()),
        "p50": float(np.median(a)),
    }


def summarize(trials: Sequence[Trial | dict[str, Any]]) -> dict[str, Any]:
    """The experiment's figures from per-trial records (Trial or its dict)."""
    rows = [t.to_dict() if isinstance(t, Trial) else t for t in trials]
    ok = [r for r in rows if r["success"]]
    n = len(rows)
    completion = _stats([r["total_s"] for r in ok])
    phases = {
        p: _stats([r["phase_durations_s"][p] for r in ok if p in r["phase_durations_s"]])
        for p in PHASES
    }
    retries: dict[str, int] = {}
    for r in rows:
        for k, v in r["retries"].items():
            retries[k] = retries.get(k, 0) + int(v)
    failures: dict[str, int] = {}
    for r in rows:
        if not r["success"]:
            key = r["failed_phase"] or r["final_phase"]
            failures[key] = failures.get(key, 0) + 1
    return {
        "trials": n,
        "successes": len(ok),
        "truth_successes": sum(1 for r in rows if r["truth_success"]),
        "false_successes": sum(1 for r in rows if r["success"] and r["truth_success"] is False),
        "missed_successes": sum(1 for r in rows if not r["success"] and r["truth_success"]),
        "success_rate": len(ok) / n if n else 0.0,
        "completion_s": completion,
        "phase_mean_s": {p: s["mean"] for p, s in phases.items()},
        "retries": retries,
        "trials_with_retries": sum(1 for r in rows if any(r["retries"].values())),
        "failures_by_phase": failures,
        "velocity_limit_hits": sum(r["velocity_limit_hits"] for r in rows),
        "position_limit_hits": sum(r["position_limit_hits"] for r in rows),
        "limit_violations": sum(r["velocity_limit_hits"] + r["position_limit_hits"] for r in rows),
        "stale_steps": sum(r["stale_steps"] for r in rows),
        "stall_limit_steps": sum(r.get("stall_limit_steps", 0) for r in rows),
        "wall_per_trial_s": _stats([r["wall_s"] for r in rows]),
        "speed": _stats([r["speed"] for r in rows]),
        "keep_up": _stats([r["keep_up"] for r in rows if r.get("keep_up") is not None]),
        "cpu_s_per_sim_s": _stats(
            [
                r["timing"]["cpu_ms"] / 1000 / r["total_s"]
                for r in rows
                if "cpu_ms" in r["timing"] and r["total_s"] > 0
            ]
        ),
        "starved_reruns": sum(len(r["extra"].get("starved_attempts", [])) for r in rows),
    }


def paper_table(s: dict[str, Any]) -> str:
    """The figures beside the paper's (hardware) ones."""
    c = s["completion_s"]

    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.2f}"

    return table(
        ["", "this run (simulator)", "paper (hardware)"],
        [
            ["trials", s["trials"], PLUG_TASK["trials"]],
            ["success (service)", f"{s['successes']}/{s['trials']}", "20/20"],
            ["success (truth)", f"{s['truth_successes']}/{s['trials']}", "-"],
            ["false successes", s["false_successes"], "-"],
            ["completion min [s]", f(c["min"]), f(PLUG_TASK["completion_min_s"])],
            ["completion max [s]", f(c["max"]), f(PLUG_TASK["completion_max_s"])],
            ["completion mean [s]", f(c["mean"]), f(PLUG_TASK["completion_mean_s"])],
            ["limit violations", s["limit_violations"], "-"],
            ["joint at a stop by contact [steps]", s["stall_limit_steps"], "-"],
            ["re-run (machine starved)", s["starved_reruns"], "-"],
        ],
    )


def phase_table(s: dict[str, Any]) -> str:
    rows = [
        [
            p,
            "-" if s["phase_mean_s"][p] is None else f"{s['phase_mean_s'][p]:.2f}",
            s["retries"].get(p, 0),
            s["failures_by_phase"].get(p, 0),
        ]
        for p in PHASES
    ]
    return table(["phase", "mean [s]", "retries", "failed in"], rows)


def speed_text(s: dict[str, Any]) -> str:
    sp, ku = s["speed"], s["keep_up"]
    text = f"x{sp['min']:g}" if sp["min"] == sp["max"] else f"x{sp['min']:g}..x{sp['max']:g}"
    if ku["mean"] is None:
        return text
    return f"{text} (keep-up mean {ku['mean']:.2f}, min {ku['min']:.2f})"


def cable_label(cfg) -> str:
    """The cable's name, with its values when ``[sim.cable]`` customises the preset."""
    c = cfg.sim.cable_config
    if not c.customised:
        return c.preset
    keys = c.model_dump(exclude_none=True, exclude={"preset"})
    return f"{c.preset} with " + ", ".join(f"{k} {v}" for k, v in keys.items())


def run(args: argparse.Namespace) -> int:
    args.split = getattr(args, "split", False)
    if args.split:
        if args.speed not in ("auto", "1", "1.0") or args.record:
            raise SystemExit(
                "cableplug bench plug --split: the served world runs in real time (--speed 1) "
                "and --record is not available across processes"
            )
        args.speed = "1"
    cfg = base_config(args)
    if args.trials < 1:
        raise SystemExit(f"cableplug bench plug: --trials must be >= 1, got {args.trials}")
    meta = metadata("plug", cfg, args)
    wall0 = time.perf_counter()
    progress(
        f"bench plug: {args.trials} trials, cable {args.cable}, seeds {args.seed}.."
        f"{args.seed + args.trials - 1}, initial {args.initial}, clock {args.speed}"
    )
    trials = asyncio.run(run_trials(args, cfg, args.cable, args.trials))
    s = summarize(trials)
    wall = time.perf_counter() - wall0
    print(
        f"DRC plug task{' (three processes)' if args.split else ''}, cable {cable_label(cfg)}, "
        f"{cfg.sim.scene} scene, wrist camera "
        f"mount {cfg.sim.wrist.mount}, {args.trials} trials, clock {speed_text(s)}, "
        f"wall {wall:.0f} s"
    )
    print(paper_table(s))
    print()
    print(phase_table(s))
    cpu = s["cpu_s_per_sim_s"]["p50"]
    if cpu is not None:
        print(
            f"CPU: {cpu:.2f} s of process time per simulated second (median over trials; "
            f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)"
        )
    if s["keep_up"]["min"] is not None and s["keep_up"]["min"] < 0.9:
        print(
            f"note: the world and the 100 Hz loop ran {s['keep_up']['min']:.0%} of their "
            "periods in the worst trial (a loaded machine): missed periods are stale commands "
            "(zero velocity), so times are those of a slower computer; see keep_up per trial"
        )
    for t in trials:
        if not t.success and "recording" in t.extra:
            print(f"recording of failed trial seed {t.seed}: {t.extra['recording']}")
    data = {
        **finish(meta, wall),
        "speed": args.speed,
        "split": args.split,
        "cable": args.cable,
        "cable_label": cable_label(cfg),
        "scene": cfg.sim.scene,
        "wrist_mount": cfg.sim.wrist.mount,
        "seed": args.seed,
        "initial_policy": args.initial,
        "summary": s,
        "paper": PLUG_TASK,
        "trials": [t.to_dict() for t in trials],
    }
    write_json(args.json, data)
    if args.report:
        from service.experiments.report_build import write_plug_report

        write_plug_report(args.report, data)
    return 0 if s["successes"] == s["trials"] and s["false_successes"] == 0 else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("plug", help="the whole plug task over N seeded scenes (paper IV)")
    p.add_argument("--trials", type=int, default=20, help="number of trials (default 20)")
    p.add_argument(
        "--cable",
        choices=["power", "hdmi"],
        default=None,
        help="cable preset (default: the configuration's [sim] cable / [sim.cable], power)",
    )
    p.add_argument(
        "--initial",
        choices=["random", "cycle", *INITIALS],
        default="random",
        help="initial cable state per trial (default random; cycle: left/middle/right)",
    )
    add_common_args(p, timeout_s=45.0)
    add_json_arg(p)
    p.add_argument("--report", metavar="DIR", help="also write report.md, report.html, figures")
    p.add_argument(
        "--record",
        metavar="DIR",
        help="keep each trial's bus (camera frames included) as DIR/trial-NNN-CABLE-seedS.mcap",
    )
    p.add_argument(
        "--split",
        action="store_true",
        help="each trial on the three-process deployment (deploy/examples/split/: `cableplug "
        "sim serve`, control + task, perception + modelling, each a subprocess on loopback), "
        "the clock real time (x1), judged by sim/truth",
    )
    p.set_defaults(func=run)
