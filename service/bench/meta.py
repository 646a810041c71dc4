"""What every experiment's JSON carries besides its figures: the version, the command, the
configuration used, the machine's load, and the common command-line options.

Figures are simulated seconds unless named ``wall``; the machine is shared, so the load average
at the start and the end is recorded next to every wall time.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from service.config import ServiceConfig

#: ``--speed auto``: the first trial's factor, the bounds, and the keep-up fraction aimed at.
#: ``auto`` never runs faster than real time: keep-up counts the world's and the control loop's
#: periods, not the cameras', and above x1 the rendered frames arrive too late in simulated time
#: for the 0.1 s control deadline (the alignment then fails on stale models).
AUTO_START, AUTO_MIN, AUTO_MAX, KEEP_UP_TARGET = 1.0, 0.5, 1.0, 0.9
#: ``--speed auto``: a trial whose keep-up fell below this is run once more at the new speed
#: (the first attempt is kept in the trial's ``extra["starved_attempts"]``).
STARVED_KEEP_UP = 0.5


class SpeedPolicy:
    """The clock speed of each trial. A number: that factor for every trial. ``auto``: start at
    ``AUTO_START`` and after each trial scale by keep_up / KEEP_UP_TARGET when the world or the
    control loop missed more than 10 % of their periods (a shared machine: the load of other
    work decides), else speed up by 25 %, within [AUTO_MIN, AUTO_MAX]. A trial whose loops did
    not keep up is still a trial of the same code, but its timing is that of a slower machine;
    the keep-up of every trial is in the JSON and summarised."""

    def __init__(self, text: str) -> None:
        self.auto = text == "auto"
        try:
            self.speed = AUTO_START if self.auto else float(text)
        except ValueError:
            raise SystemExit(
                f"cableplug bench: --speed expects a number or 'auto', got {text!r}"
            ) from None
        if not 0 < self.speed <= 100:
            raise SystemExit(f"cableplug bench: --speed must be in (0, 100], got {text}")

    def starved(self, keep_up: float | None) -> bool:
        return self.auto and keep_up is not None and keep_up < STARVED_KEEP_UP

    def update(self, keep_up: float | None) -> None:
        if not self.auto or keep_up is None:
            return
        factor = keep_up / KEEP_UP_TARGET if keep_up < KEEP_UP_TARGET else 1.25
        self.speed = float(min(AUTO_MAX, max(AUTO_MIN, round(self.speed * factor, 2))))


def version() -> dict[str, str]:
    """The package version and, when run from a git checkout, the commit (``+dirty`` if the
    work tree has changes)."""
    try:
        pkg = importlib.metadata.version("cableplug")
    except importlib.metadata.PackageNotFoundError:
        pkg = "unknown"
    root = Path(__file__).resolve().parents[2]
    commit = ""
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--", "."],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        commit += "+dirty" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        pass
    return {"cableplug": pkg, "commit": commit}


def load_average() -> list[float]:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return []


def metadata(bench: str, cfg: ServiceConfig, args: argparse.Namespace) -> dict[str, Any]:
    """The record of how a benchmark ran (the start: call :func:`finish` at the end)."""
    return {
        "bench": bench,
        "version": version(),
        "command": " ".join(["cableplug", *sys.argv[1:]]) if sys.argv else "",
        "options": {k: v for k, v in vars(args).items() if k not in ("func", "speed_policy")},
        "config": cfg.model_dump(mode="json"),
        "machine": {"cpus": os.cpu_count(), "load_average_start": load_average()},
    }


def finish(meta: dict[str, Any], wall_s: float) -> dict[str, Any]:
    meta["machine"]["load_average_end"] = load_average()
    meta["wall_s"] = wall_s
    return meta


def add_common_args(p: argparse.ArgumentParser, timeout_s: float) -> None:
    """--config, --scene, --wrist-mount, --seed, --speed, --timeout (the JSON option is added
    by each bench)."""
    from service.bench.render import add_scene_arg
    from service.cli.common import add_config_arg

    add_config_arg(p)
    add_scene_arg(p)
    p.add_argument(
        "--wrist-mount",
        choices=("world", "end_effector"),
        default=None,
        help="where the simulated wrist camera is mounted (default: the configuration's "
        "[sim.wrist] mount, world)",
    )
    p.add_argument("--seed", type=int, default=0, help="first scenario seed (trial i: seed + i)")
    p.add_argument(
        "--speed",
        default="auto",
        help="clock speed factor, simulated / wall time, or 'auto' (default: adapted "
        "per trial to what the machine keeps up with)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=timeout_s,
        metavar="S",
        help=f"per-trial task timeout [simulated s] (default {timeout_s:g})",
    )


def base_config(args: argparse.Namespace) -> ServiceConfig:
    """The configuration file (or the defaults), checked for the simulator and the speed."""
    from service.cli.common import load_or_exit

    cfg = load_or_exit(getattr(args, "config", None))
    if cfg.arm.driver != "sim":
        raise SystemExit(
            "cableplug bench: the experiments run on the simulator; "
            f"expected arm.driver = 'sim', got {cfg.arm.driver!r}"
        )
    SpeedPolicy(args.speed)  # checks the text
    return bench_scene(cfg, args)


def bench_scene(cfg: ServiceConfig, args: argparse.Namespace) -> ServiceConfig:
    """``cfg`` with the command line's scene, wrist mount and cable (``--cable``: a preset;
    without it, the configuration's ``[sim.cable]``, whose preset name then stands in
    ``args.cable``)."""
    from service.config import apply_cable_profile, apply_hand_camera

    sim = cfg.sim
    if getattr(args, "scene", None) is not None:
        sim = sim.model_copy(update={"scene": args.scene})
    if getattr(args, "wrist_mount", None) is not None:
        sim = sim.model_copy(
            update={"wrist": sim.wrist.model_copy(update={"mount": args.wrist_mount})}
        )
    if hasattr(args, "cable"):
        if args.cable is None:
            args.cable = sim.cable_name
        elif args.cable != sim.cable_name:
            sim = sim.with_cable(args.cable)
    cfg = cfg.model_copy(
        update={
            "sim": sim,
            "modeling": cfg.modeling.model_copy(deep=True),
            "task": cfg.task.model_copy(deep=True),
            "perception": cfg.perception.model_copy(deep=True),
        }
    )
    return apply_hand_camera(apply_cable_profile(cfg))
