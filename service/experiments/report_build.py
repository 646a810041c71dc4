"""The report from the experiments' figures: ``report.md``, its HTML twin and the PNG figures
(matplotlib), for `bench report` and `bench plug --report DIR`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from service.cli.output import progress
from service.experiments import report_figures as figs
from service.experiments.paper import PLUG_TASK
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

    d = Path(out_dir)
    fig = figs.fig_completion(data, d / "completion.png", PLUG_TASK)
    cfg = ServiceConfig.model_validate(data["config"])
    sections = [plug_section(data, fig), scene_figures(d, cfg, data["seed"], data["cable"])]
    return write_report(d, data, sections)


def _traced(trials: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The first converged trial with an alignment trace (else any with one)."""
    with_trace = [t for t in trials if t["align_trace"]]
    ok = [t for t in with_trace if t["success"]]
    return (ok or with_trace)[0] if with_trace else None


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
        completion = figs.fig_completion(plug_data, d / "completion.png", PLUG_TASK)
        sections.append(plug_section(plug_data, completion))
    if len(res.get("plug_by_scene", {})) > 1:
        sections.append(scene_kinds_section(res["plug_by_scene"]))
    if "grasp" in res:
        fig = figs.fig_grasp_models(res["grasp"]["trials"], d / "fig8_grasp_models.png")
        sections.append(grasp_section(res["grasp"], fig))
    if res.get("align") or res.get("align_controller"):
        traced = {c: t for c, a in res["align"].items() if (t := _traced(a["trials"]))}
        align_fig = figs.fig_alignment(traced, d / "fig11_alignment.png") if traced else None
        sections.append(
            align_section(
                {c: a["summary"] for c, a in res["align"].items()},
                align_fig,
                res.get("align_controller"),
            )
        )
    if "disturb" in res:
        by_weight: dict[str, list] = {}
        for t in res["disturb"]["trials"]:
            by_weight.setdefault(f"{1000 * t['tip_mass_kg']:3.0f} g", []).append(t)
        traced = {w: t for w, ts in by_weight.items() if (t := _traced(ts))}
        weights_fig = figs.fig_alignment(traced, d / "fig12_weights.png") if traced else None
        sections.append(disturb_section(res["disturb"], weights_fig))
    sections.append(scene_figures(d, cfg, seed, cable))
    return sections
