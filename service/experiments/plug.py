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
from typing import Any

import numpy as np

from service.bench.meta import SpeedPolicy, add_common_args, base_config, finish, metadata
from service.cli.output import add_json_arg, progress, table, write_json
from sim.harness.trials import Trial, run_trial, trial_config

PAPER = {
    "trials": 20,
    "success_rate": 1.0,
    "completion_min_s": 29.38,
    "completion_max_s": 33.97,
    "completion_mean_s": 31.53,
}
INITIALS = ("left", "middle", "right")
PHASES = ("initialize", "grasp", "unplug", "pre_insert", "insert")


def initial_for(policy: str, i: int) -> str:
    """The initial state of trial i: ``cycle`` goes left, middle, right; else the policy."""
    return INITIALS[i % 3] if policy == "cycle" else policy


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


def summarize(trials: list[Trial | dict[str, Any]]) -> dict[str, Any]:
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
            ["trials", s["trials"], PAPER["trials"]],
            ["success (service)", f"{s['successes']}/{s['trials']}", "20/20"],
            ["success (truth)", f"{s['truth_successes']}/{s['trials']}", "-"],
            ["false successes", s["false_successes"], "-"],
            ["completion min [s]", f(c["min"]), f(PAPER["completion_min_s"])],
            ["completion max [s]", f(c["max"]), f(PAPER["completion_max_s"])],
            ["completion mean [s]", f(c["mean"]), f(PAPER["completion_mean_s"])],
            ["limit violations", s["limit_violations"], "-"],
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


def progress_line(i: int, n: int, t: Trial) -> str:
    verdict = "ok" if t.success else f"FAILED in {t.failed_phase or t.final_phase}"
    truth = {True: "truth ok", False: "truth FAIL", None: "no truth"}[t.truth_success]
    extra = f": {t.failure_reason}" if not t.success else ""
    keep = "-" if t.keep_up is None else f"{t.keep_up:.2f}"
    weight = f" +{t.tip_mass_kg * 1000:g} g" if t.tip_mass_kg > 0 else ""
    return (
        f"trial {i + 1}/{n} seed {t.seed} {t.cable} {t.initial}{weight}: {verdict}, {truth}, "
        f"{t.total_s:.1f} s sim, {t.wall_s:.1f} s wall at x{t.speed:g} (keep-up {keep}), "
        f"plug {t.plug_state}{extra}"
    )


async def run_trials(
    args: argparse.Namespace,
    cfg,
    cable: str,
    n: int,
    stop_after=None,
    on_phase=None,
    initial: str | None = None,
    tip_mass_kg=None,
) -> list[Trial]:
    """n trials (seed + i), one after the other, with a progress line each."""
    out = []
    speed = getattr(args, "speed_policy", None) or SpeedPolicy(str(args.speed))
    args.speed_policy = speed  # experiments run one after the other share the adaptation
    for i in range(n):
        state = initial or initial_for(args.initial, i)
        c = trial_config(cfg, args.seed + i, cable, state, speed.speed, tip_mass_kg)
        record = recording_path(args, i, args.seed + i, cable)
        t = await run_trial(c, args.timeout, stop_after, on_phase, record)
        speed.update(t.keep_up)
        if speed.starved(t.keep_up):
            progress(
                f"trial {i + 1}/{n} seed {t.seed}: the loops ran {t.keep_up:.0%} of their "
                f"periods at x{t.speed:g} (a loaded machine): once more at x{speed.speed:g}"
            )
            first = {
                k: getattr(t, k)
                for k in (
                    "speed",
                    "keep_up",
                    "success",
                    "truth_success",
                    "failure_reason",
                    "total_s",
                    "wall_s",
                )
            }
            c = trial_config(cfg, args.seed + i, cable, state, speed.speed, tip_mass_kg)
            t = await run_trial(c, args.timeout, stop_after, on_phase, record)
            t.extra["starved_attempts"] = [first]
            speed.update(t.keep_up)
        out.append(t)
        progress(progress_line(i, n, t))
    return out


def recording_path(args: argparse.Namespace, i: int, seed: int, cable: str) -> str | None:
    """Trial i's MCAP file under ``--record DIR`` (None without it)."""
    folder = getattr(args, "record", None)
    if not folder:
        return None
    os.makedirs(folder, exist_ok=True)
    return os.path.join(folder, f"trial-{i + 1:03d}-{cable}-seed{seed}.mcap")


def cable_label(cfg) -> str:
    """The cable's name, with its values when ``[sim.cable]`` customises the preset."""
    c = cfg.sim.cable_config
    if not c.customised:
        return c.preset
    keys = c.model_dump(exclude_none=True, exclude={"preset"})
    return f"{c.preset} with " + ", ".join(f"{k} {v}" for k, v in keys.items())


def run(args: argparse.Namespace) -> int:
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
        f"DRC plug task, cable {cable_label(cfg)}, {cfg.sim.scene} scene, wrist camera "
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
        "cable": args.cable,
        "cable_label": cable_label(cfg),
        "scene": cfg.sim.scene,
        "wrist_mount": cfg.sim.wrist.mount,
        "seed": args.seed,
        "initial_policy": args.initial,
        "summary": s,
        "paper": PAPER,
        "trials": [t.to_dict() for t in trials],
    }
    write_json(args.json, data)
    if args.report:
        from service.experiments.report import write_plug_report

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
    p.set_defaults(func=run)
