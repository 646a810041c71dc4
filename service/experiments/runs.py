"""Running an experiment's trials one after the other: the seeds, the initial states, the clock
speed kept by the machine's pace, the recordings, a progress line per trial."""

from __future__ import annotations

import argparse
import os

from service.bench.meta import SpeedPolicy
from service.cli.output import progress
from sim.harness.trials import Trial, run_trial, trial_config

INITIALS = ("left", "middle", "right")
PHASES = ("initialize", "grasp", "unplug", "pre_insert", "insert")


def initial_for(policy: str, i: int) -> str:
    """The initial state of trial i: ``cycle`` goes left, middle, right; else the policy."""
    return INITIALS[i % 3] if policy == "cycle" else policy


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
        if getattr(args, "split", False):
            from sim.harness.split import run_split_trial

            t = await run_split_trial(c, args.timeout, stop_after)
            out.append(t)
            progress(progress_line(i, n, t) + split_line(t))
            continue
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


def split_line(t: Trial) -> str:
    """A three-process trial's start-up time and each process's exit after SIGTERM."""
    exits = ", ".join(
        f"{name} {e['exit']} in {e['exit_s']:g} s" for name, e in t.extra.get("exits", {}).items()
    )
    return f"; start-up {t.extra.get('start_s', '-')} s wall; exits: {exits}"


def recording_path(args: argparse.Namespace, i: int, seed: int, cable: str) -> str | None:
    """Trial i's MCAP file under ``--record DIR`` (None without it)."""
    folder = getattr(args, "record", None)
    if not folder:
        return None
    os.makedirs(folder, exist_ok=True)
    return os.path.join(folder, f"trial-{i + 1:03d}-{cable}-seed{seed}.mcap")
