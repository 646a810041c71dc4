"""The report's sections in Markdown, from the experiments' figures (dicts as in the JSON)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from service.experiments.paper import ALIGN_MEAN_S, PLUG_TASK, TABLE_I
from service.experiments.report_markdown import md_table
from service.experiments.runs import PHASES


def _align_end(t: dict[str, Any]) -> str:
    """For a trial that failed in pre_insert: where its last ALIGN goal ended, by the
    controller's estimate and by the truth."""
    if (
        t.get("failed_phase") or t.get("final_phase")
    ) != "pre_insert" and "pre_insert" not in t.get("failure_reason", ""):
        return ""
    if not t["align_trace"]:
        return " (no ALIGN feedback at all: no usable cable model in pre_insert)"
    est = t["align_trace"][-1]
    text = f" (last ALIGN estimate {est[2] * 1e3:.0f} mm / {est[3]:.3f} rad"
    if t["truth_trace"]:
        tr = t["truth_trace"][-1]
        text += f"; truth {tr[1] * 1e3:.0f} mm / {tr[2]:.3f} rad"
    return text + "; the paper's thresholds 10 mm / 0.02 rad)"


def _f(v: float | None, scale: float = 1.0, fmt: str = "{:.2f}") -> str:
    return "-" if v is None else fmt.format(v * scale)


def plug_section(data: dict[str, Any], fig: str | None) -> str:

    s, c = data["summary"], data["summary"]["completion_s"]
    out = [
        "## DRC Plug Task",
        "",
        f"`{data['command']}`",
        "",
        f"{s['trials']} trials, cable {data['cable']}, seeds {data['seed']}..."
        f"{data['seed'] + s['trials'] - 1}, initial states {data['initial_policy']}, clock "
        f"x{s['speed']['min']:g}..x{s['speed']['max']:g} (keep-up mean "
        f"{_f(s['keep_up']['mean'])}, min {_f(s['keep_up']['min'])}), "
        f"{data['wall_s']:.0f} s wall; the process used "
        f"{_f(s.get('cpu_s_per_sim_s', {}).get('p50'))} CPU-s per simulated second "
        "(median; start-up included).",
        "",
        md_table(
            ["", "this run (simulator)", "paper (hardware)"],
            [
                ["success (service's verdict)", f"{s['successes']}/{s['trials']}", "20/20"],
                ["success (simulator truth)", f"{s['truth_successes']}/{s['trials']}", "-"],
                ["false successes (service yes, truth no)", s["false_successes"], "-"],
                ["missed successes (service no, truth yes)", s.get("missed_successes", 0), "-"],
                ["completion min [s]", _f(c["min"]), PLUG_TASK["completion_min_s"]],
                ["completion max [s]", _f(c["max"]), PLUG_TASK["completion_max_s"]],
                ["completion mean [s]", _f(c["mean"]), PLUG_TASK["completion_mean_s"]],
                ["limit violations (velocity + position)", s["limit_violations"], "-"],
                ["trials with retries", s["trials_with_retries"], "-"],
                ["trials re-run (the machine starved the loops)", s.get("starved_reruns", 0), "-"],
            ],
        ),
        "",
        md_table(
            ["phase", "mean [s] (successes)", "retries", "trials failed in it"],
            [
                [
                    p,
                    _f(s["phase_mean_s"][p]),
                    s["retries"].get(p, 0),
                    s["failures_by_phase"].get(p, 0),
                ]
                for p in PHASES
            ],
        ),
        "",
    ]
    fails = [t for t in data["trials"] if not t["success"]]
    if fails:
        out += ["Failures (the service's reason):", ""]
        out += [
            f"- seed {t['seed']} ({t['initial']}): {t['failure_reason']}{_align_end(t)}"
            f"{_recording_link(t)}"
            for t in fails
        ]
        out.append("")
    if fig:
        out += [f"![completion times]({fig})", ""]
    return "\n".join(out)


def _recording_link(trial: dict[str, Any]) -> str:
    """` (recording: [FILE](FILE))` when the trial was recorded (`bench plug --record`)."""
    path = trial.get("extra", {}).get("recording")
    return f" (recording: [{Path(path).name}]({path}))" if path else ""


def grasp_section(res: dict[str, Any], fig: str | None = None) -> str:

    rows = res["rows"]
    t1 = []
    for r in rows:
        co = r["coefficients"]
        t1.append([f"{r['initial']} (seed {r['seed']})", *(co if co else ["-"] * 6)])
        t1.append([f"{r['initial']} (paper)", *TABLE_I[r["initial"]]])
    return "\n".join(
        [
            "## Experiment 1: grasp from three initial states",
            "",
            md_table(
                ["state", "seed", "grasped (service)", "holding (truth)", "grasp [s]"],
                [
                    [r["initial"], r["seed"], r["success"], r["truth_success"], r["grasp_s"]]
                    for r in rows
                ],
            ),
            "",
            "Table I form, the model at Initialize: x = a0 + a1 y + a2 y², z = b0 + b1 y + b2 y² "
            "(m, world = the JACO base; the paper's origin differs, so compare signs and trends):",
            "",
            md_table(
                ["state", "a0", "a1", "a2", "b0", "b1", "b2"],
                [[r[0], *[f"{v:.3f}" if isinstance(v, float) else v for v in r[1:]]] for r in t1],
            ),
            "",
            f"![models at the grasp]({fig})" if fig else "",
            "",
        ]
    )


def align_section(
    groups: dict[str, dict[str, Any]],
    fig: str | None,
    controller: dict[str, dict[str, Any]] | None = None,
) -> str:
    """Experiment 2: the service path per cable, and `bench align` (the controller alone on a
    truth-fed model) when its results are given."""

    ctl = controller or {}
    rows = []
    for cable in sorted(set(groups) | set(ctl)):
        g, c = groups.get(cable), ctl.get(cable)
        rows.append(
            [
                cable,
                f"{g['converged']}/{g['trials']}" if g else "-",
                g["truth_successes"] if g else "-",
                g["false_successes"] if g else "-",
                _f(g["align_mean_s"]) if g else "-",
                _f(g["align_max_s"]) if g else "-",
                f"{c['success_rate']:.0%} of {c['trials']}, {_f(c['time_mean_s'])}" if c else "-",
                ALIGN_MEAN_S[cable],
            ]
        )
    out = [
        "## Experiment 2: pose alignment",
        "",
        md_table(
            [
                "cable",
                "converged (service)",
                "truth ok",
                "false successes",
                "mean [s]",
                "max [s]",
                "controller alone: success, mean [s]",
                "paper mean [s]",
            ],
            rows,
        ),
        "",
        "Service path: perception + model + servo, the pre_insert phase's duration (all "
        "attempts), simulated s (`bench disturb --weights 0`). Controller alone: `cableplug "
        "bench align`, the servo on a model built from the simulator's truth (30 Hz, 30 ms "
        "late).",
        "",
    ]
    if fig:
        out += [f"![alignment errors]({fig})", ""]
    return "\n".join(out)


def disturb_section(res: dict[str, Any], fig: str | None = None) -> str:
    rows = [
        [
            f"{r['weight_g']:g}" + ("" if r.get("weight_applied", True) else " (NOT applied)"),
            r["seed"],
            r["converged"],
            r["truth_success"],
            r["align_s"],
            r["attempts"],
            _f(r["true_final_position_error_m"], 1e3, "{:.1f}"),
            "" if r["converged"] else r["failure_reason"][:80],
        ]
        for r in res["rows"]
    ]
    return "\n".join(
        [
            "## Experiment 3: weight at the tip during alignment",
            "",
            "The weight is added when the phase becomes pre_insert. "
            "Paper: converges with 20, 50 and "
            "100 g (no times given).",
            "",
            md_table(
                [
                    "weight [g]",
                    "seed",
                    "converged",
                    "truth ok",
                    "align [s]",
                    "attempts",
                    "true final pos err [mm]",
                    "why not",
                ],
                rows,
            ),
            "",
            f"![alignment with weights]({fig})" if fig else "",
            "",
        ]
    )


def perception_section(names: dict[str, str], snap: Any) -> str:
    m = snap.model
    lines = [
        "## Perception and model on one scene (offline, the nodes' own functions)",
        "",
        f"Seed {snap.seed}, {snap.cable}, {snap.initial}: cable cloud "
        f"{'found' if snap.cloud.found else 'not found'}, model "
        f"{'valid' if m.valid else 'invalid: ' + m.reason}, socket "
        f"{'found' if snap.socket.found else 'not found: ' + snap.socket.reason}.",
        "",
    ]
    lines += [f"![{k}]({v})" for k, v in names.items()]
    return "\n".join(lines) + "\n"


def header(meta: dict[str, Any]) -> str:
    v = meta["version"]
    return "\n".join(
        [
            "# cableplug: the paper's experiments in the simulator",
            "",
            f"cableplug {v['cableplug']} ({v['commit']}), "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
            f"{meta['machine']['cpus']} CPUs, "
            f"load average {meta['machine']['load_average_start']} at "
            f"the start (a shared machine). Times are simulated seconds unless named wall; "
            "everything ran through the whole service (Zenoh on loopback, "
            "the four coroutines, the "
            f"phase machine, the sim drivers) on the scaled clock.",
            "",
        ]
    )


def scene_kinds_section(by_scene: dict[str, dict[str, Any]]) -> str:
    """The plug task per scene kind (one `bench plug --json` file each)."""
    rows = []
    for label, data in by_scene.items():
        s = data["summary"]
        rows.append(
            [
                label,
                s["trials"],
                f"{s['successes']}/{s['trials']}",
                f"{s['truth_successes']}/{s['trials']}",
                s["false_successes"],
                s["limit_violations"],
                _f(s["completion_s"]["mean"]),
            ]
        )
    head = ["scene, cable", "trials", "service", "truth", "false successes", "limit violations"]
    return "\n".join(
        [
            "## The plug task per scene kind",
            "",
            md_table([*head, "completion mean [s]"], rows),
            "",
        ]
    )


def scenes_section(frames: str, cfg: Any) -> str:
    """A few rendered frames of each scene kind."""
    return "\n".join(
        [
            "## Scenes",
            "",
            "Both cameras' frames as the simulated sensors deliver them, three seeds of each "
            f"scene kind (cable {cfg.sim.cable_name}; the clean scene is the paper's, the "
            "cluttered one has furniture, a floor, wall boxes and plates, a second cable, a "
            "lamp-lit textured wall and per-scene exposure).",
            "",
            f"![clean and cluttered scenes]({frames})",
            "",
        ]
    )
