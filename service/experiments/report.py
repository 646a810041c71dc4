"""`cableplug bench report --trials N --dir DIR`: every experiment at small N, and the report.

Runs, through the whole service on the simulator: the plug task (``bench plug``, N trials,
power), Experiment 1 (``bench grasp``, one scene per initial state), Experiment 2 (alignment up
to pre_insert, N trials per cable, ``disturb.alignment_rows``) and Experiment 3 (``bench
disturb``, one scene per weight); renders one scene offline for the perception and model
figures; and writes ``DIR/report.md``, its HTML twin ``DIR/report.html``, the PNG figures and
``DIR/report.json`` (every figure, the configuration, the version).

``bench plug --report DIR`` writes the same report with the plug section and the figures only.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from service.bench.meta import add_common_args, base_config, finish, metadata
from service.cli.output import progress, write_json
from service.experiments.paper import PLUG_TASK
from service.experiments.report_build import build, load_results, write_report


def _experiments(args: argparse.Namespace, cfg: Any) -> dict[str, Any]:
    import asyncio

    from service.experiments import disturb, grasp, plug, runs

    progress(f"report: plug task, {args.trials} trials")
    trials = asyncio.run(runs.run_trials(args, cfg, args.cable, args.trials))
    out: dict[str, Any] = {
        "plug": {
            "summary": plug.summarize(trials),
            "paper": PLUG_TASK,
            "trials": [t.to_dict() for t in trials],
        }
    }
    progress("report: Experiment 1 (grasp), one scene per initial state")
    out["grasp"] = grasp.experiment(argparse.Namespace(**{**vars(args), "seeds": 1}), cfg)
    out["align"] = {}
    for cable in ("power", "hdmi"):
        progress(f"report: Experiment 2 (alignment), {cable}, {args.trials} trials")
        rows, tr = disturb.alignment_rows(args, cfg, cable, args.trials)
        out["align"][cable] = {
            "summary": disturb.group_summary(rows),
            "rows": rows,
            "trials": [t.to_dict() for t in tr],
        }
    progress("report: Experiment 3 (weights at the tip), one scene per weight")
    dargs = argparse.Namespace(
        **{**vars(args), "seeds": 1, "weights": list(disturb.WEIGHTS_G), "initial": "middle"}
    )
    out["disturb"] = disturb.experiment(dargs, cfg)
    return out


def run(args: argparse.Namespace) -> int:
    cfg = base_config(args)
    meta = metadata("report", cfg, args)
    wall0 = time.perf_counter()
    if args.inputs:
        res = load_results(args.inputs)
    else:
        res = _experiments(args, cfg)
        res["plug"].update(initial_policy=args.initial, wall_s=time.perf_counter() - wall0)
    d = Path(args.dir)
    meta = finish(meta, time.perf_counter() - wall0)
    write_report(d, meta, build(d, meta, cfg, res, args.seed, args.cable))
    write_json(str(d / "report.json"), {**meta, **res})
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("report", help="every experiment at small N, report.md + figures")
    p.add_argument("--trials", type=int, default=3, help="plug and alignment trials (default 3)")
    p.add_argument("--dir", required=True, metavar="DIR", help="where report.md goes")
    p.add_argument(
        "--cable",
        choices=["power", "hdmi"],
        default="power",
        help="cable of the plug task (alignment runs both)",
    )
    p.add_argument(
        "--initial",
        choices=["random", "cycle", "left", "middle", "right"],
        default="random",
        help="initial state of the plug trials",
    )
    p.add_argument(
        "--from",
        dest="inputs",
        nargs="+",
        metavar="FILE",
        help="build the report from saved --json files of bench plug, grasp, "
        "disturb (--weights 0: alignment) and align, instead of running them",
    )
    add_common_args(p, timeout_s=60.0)
    p.set_defaults(func=run)
