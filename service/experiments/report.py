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
from service.experiments import report_figures as figs
from service.experiments.report_markdown import md_to_html
from service.experiments.report_sections import (
    align_section,
    disturb_section,
    grasp_section,
    header,
    perception_section,
    plug_section,
    scene_kinds_section,
    scenes_section,
)


def write_report(out_dir: str | Path, meta: dict[str, Any], sections: list[str]) -> Path:
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    md = header(meta) + "\n" + "\n".join(sections)
    (d / "report.md").write_text(md)
    (d / "report.html").write_text(md_to_html(md))
    progress(f"wrote {d / 'report.md'} and report.html")
    return d / "report.md"


def scene_figures(d: Path, cfg: Any, seed: int, cable: str) -> str:
    snap = figs.scene_snapshot(seed, cable, "middle", cfg)
    names = {
        "wrist camera: detection and cloud (Fig. 5)": figs.fig_wrist(snap, d / "fig5_wrist.png"),
        "head camera: hole and socket frame (Fig. 6)": figs.fig_head(snap, d / "fig6_head.png"),
        "cable model over the cloud (Fig. 9)": figs.fig_model(snap, d / "fig9_model.png"),
    }
    frames = figs.fig_scene_frames(d / "scenes.png", cfg)
    return perception_section(names, snap) + "\n" + scenes_section(frames, cfg)


def write_plug_report(out_dir: str, data: dict[str, Any]) -> Path:
    """`bench plug --report DIR`: the plug section, the completion figure, the scene figures."""
    from service.config import ServiceConfig
    from service.experiments.plug import PAPER

    d = Path(out_dir)
    fig = figs.fig_completion(data, d / "completion.png", PAPER)
    cfg = ServiceConfig.model_validate(data["config"])
    sections = [plug_section(data, fig), scene_figures(d, cfg, data["seed"], data["cable"])]
    return write_report(d, data, sections)


def _experiments(args: argparse.Namespace, cfg: Any) -> dict[str, Any]:
    import asyncio

    from service.experiments import disturb, grasp, plug

    progress(f"report: plug task, {args.trials} trials")
    trials = asyncio.run(plug.run_trials(args, cfg, args.cable, args.trials))
    out: dict[str, Any] = {
        "plug": {
            "summary": plug.summarize(trials),
            "paper": plug.PAPER,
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


def _traced(trials: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The first converged trial with an alignment trace (else any with one)."""
    with_trace = [t for t in trials if t["align_trace"]]
    ok = [t for t in with_trace if t["success"]]
    return (ok or with_trace or [None])[0]


def _scene_of(data: dict[str, Any]) -> str:
    """A plug result's scene kind, with the wrist mount and cable when they are not the
    defaults (results before scene kinds existed are clean)."""
    label = data.get("scene", "clean")
    if data.get("wrist_mount", "world") != "world":
        label += ", eye-in-hand"
    return f"{label}, {data.get('cable_label', data.get('cable', 'power'))}"


def load_results(paths: list[str]) -> dict[str, Any]:
    """Saved results (`--json` files of bench plug, grasp, disturb, align) in the report's
    layout; a disturb file whose weights are all 0 is Experiment 2 for its cable."""
    import json

    res: dict[str, Any] = {"align": {}}
    for path in paths:
        data = json.loads(Path(path).read_text())
        kind = data.get("bench")
        if kind is None and data.get("model_source") == "truth":  # `bench align`'s JSON
            res.setdefault("align_controller", {})[data["cable"]] = data["summary"]
        elif kind == "disturb" and all(r["weight_g"] == 0 for r in data["rows"]):
            res["align"][data["cable"]] = {
                "summary": data["by_weight_g"]["0"],
                "rows": data["rows"],
                "trials": data["trials"],
            }
        elif kind == "plug":
            res.setdefault("plug_by_scene", {})[_scene_of(data)] = data
            res.setdefault("plug", data)
        elif kind in ("grasp", "disturb"):
            res[kind] = data
        else:
            raise SystemExit(
                f"cableplug bench report: {path}: expected the JSON of bench plug, "
                f"grasp or disturb, got bench = {kind!r}"
            )
    return res


def build(
    d: Path, meta: dict[str, Any], cfg: Any, res: dict[str, Any], seed: int, cable: str
) -> list[str]:
    """The report's sections (and their figures in ``d``) for the results present."""
    from service.experiments.plug import PAPER

    sections = []
    if "plug" in res:
        plug_data = {
            "command": meta["command"],
            "cable": cable,
            "seed": seed,
            "initial_policy": "random",
            "wall_s": meta.get("wall_s", 0.0),
            **res["plug"],
        }
        completion = figs.fig_completion(plug_data, d / "completion.png", PAPER)
        sections.append(plug_section(plug_data, completion))
    if len(res.get("plug_by_scene", {})) > 1:
        sections.append(scene_kinds_section(res["plug_by_scene"]))
    if "grasp" in res:
        fig = figs.fig_grasp_models(res["grasp"]["trials"], d / "fig8_grasp_models.png")
        sections.append(grasp_section(res["grasp"], fig))
    if res.get("align") or res.get("align_controller"):
        traced = {c: t for c, a in res["align"].items() if (t := _traced(a["trials"]))}
        fig = figs.fig_alignment(traced, d / "fig11_alignment.png") if traced else None
        sections.append(
            align_section(
                {c: a["summary"] for c, a in res["align"].items()}, fig, res.get("align_controller")
            )
        )
    if "disturb" in res:
        by_weight: dict[str, list] = {}
        for t in res["disturb"]["trials"]:
            by_weight.setdefault(f"{1000 * t['tip_mass_kg']:3.0f} g", []).append(t)
        traced = {w: t for w, ts in by_weight.items() if (t := _traced(ts))}
        fig = figs.fig_alignment(traced, d / "fig12_weights.png") if traced else None
        sections.append(disturb_section(res["disturb"], fig))
    sections.append(scene_figures(d, cfg, seed, cable))
    return sections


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
