"""`cableplug bench model`: speed and accuracy of the cable model (paper III-C, III-D).

Three parts, each with the figures in a table and, with ``--json FILE``, as JSON:

- speed: ``fit_cable`` on a 5,000-point synthetic cloud (a sagging cable, 1.5 mm noise), median
  and p99 over ``--repeats`` fits (target: median <= 0.5 ms);
- sim: seeded simulator scenes (both cables, the paper's left / middle / right initial states),
  the wrist camera's frame through perception's cable cloud (``model_sim``), errors of the
  ``cable_tip`` frame against the truth (targets: <= 5 mm and <= 3 deg p95), TrackDLO's symmetric
  mean point-to-polyline distance, and the paper's Table I (median a0..b2 per initial state);
- departure: synthetic clouds whose centerline adds an S of growing amplitude to a single bend:
  how the distance grows and when the validity checks reject the model.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from service.cli.output import add_json_arg, progress, table, write_json
from service.modeling.config import ModelingConfig
from service.modeling.model import fit_cable


def _synthetic_cloud(
    n: int, seed: int, s_amplitude_m: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(points (n, 3) float32, true centerline (400, 3)): a 40 cm single bend in front of the
    wall, plus a full-period S of ``s_amplitude_m`` along x."""
    y = np.linspace(-0.55, -0.15, 400)
    t = (y - y[0]) / (y[-1] - y[0])
    x = 0.05 + 0.10 * y + 0.20 * y * y + s_amplitude_m * np.sin(2 * np.pi * t)
    z = 0.10 - 0.60 * y - 0.80 * y * y
    line = np.stack([x, y, z], axis=1)
    rng = np.random.default_rng(seed)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    u = rng.uniform(0.0, s[-1], n)
    pts = np.stack([np.interp(u, s, line[:, k]) for k in range(3)], axis=1)
    return (pts + rng.normal(0.0, 0.0015, pts.shape)).astype(np.float32), line


def _percentiles(values: list[float]) -> dict:
    v = np.asarray([x for x in values if np.isfinite(x)])
    if v.size == 0:
        return {"n": 0, "median": float("nan"), "p95": float("nan"), "max": float("nan")}
    return {
        "n": int(v.size),
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
    }


def bench_speed(cfg: ModelingConfig, repeats: int, points: int) -> dict:
    cloud, _ = _synthetic_cloud(points, seed=0)
    for _ in range(20):
        fit_cable(cloud, cfg)
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        fit_cable(cloud, cfg)
        cpu.append((time.thread_time_ns() - c0) / 1e6)
        wall.append((time.perf_counter_ns() - t0) / 1e6)
    t, c = np.asarray(wall), np.asarray(cpu)
    return {
        "points": points,
        "fitted_points": min(points, cfg.max_fit_points or points),
        "repeats": repeats,
        "median_ms": float(np.median(t)),
        "p99_ms": float(np.percentile(t, 99)),
        "min_ms": float(t.min()),
        "cpu_median_ms": float(np.median(c)),
        "cpu_p99_ms": float(np.percentile(c, 99)),
        "load_average_1min": os.getloadavg()[0],
    }


def bench_sim(cfg: ModelingConfig, seeds: int) -> dict:
    """Seated (the initial states, Table I) and held (after grasp and unplug) scenes."""
    from sim.harness.model_sim import run_case

    cases = []
    for held in (False, True):
        for cable in ("power", "hdmi"):
            for initial in ("left", "middle", "right"):
                cases += [run_case(cable, initial, seed, cfg, held) for seed in range(seeds)]
                progress(f"bench model: sim {'held' if held else 'seated'} {cable} {initial}")
    summary = {}
    for held in (False, True):
        for cable in ("power", "hdmi"):
            mine = [c for c in cases if c.cable == cable and c.held == held]
            entry = {
                "valid_fraction": float(np.mean([c.valid for c in mine])),
                "tip_position_error_mm": _percentiles([c.tip_position_error_m * 1e3 for c in mine]),
                "tip_direction_error_deg": _percentiles([c.tip_direction_error_deg for c in mine]),
                "centerline_distance_mm": _percentiles(
                    [c.centerline_distance_m * 1e3 for c in mine]
                ),
            }
            if not held:
                entry["table_I"] = {k: _table_row(mine, k) for k in ("left", "middle", "right")}
            summary[f"{cable} {'held' if held else 'seated'}"] = entry
    return {"summary": summary, "cases": [c.__dict__ for c in cases]}


def _table_row(cases: list, initial: str) -> dict:
    """Median a0..b2 of the valid models of one initial state (NaN when none is valid)."""
    ok = [c for c in cases if c.initial == initial and c.valid]
    if not ok:
        return {"a": [float("nan")] * 3, "b": [float("nan")] * 3, "valid": 0}
    a, b = np.median([c.a for c in ok], axis=0), np.median([c.b for c in ok], axis=0)
    return {"a": a.tolist(), "b": b.tolist(), "valid": len(ok)}


def bench_departure(cfg: ModelingConfig, seeds: int) -> list[dict]:
    from service.modeling.polyfit import TwoPlaneFit
    from sim.harness.model_sim import symmetric_polyline_distance_m

    rows = []
    for amp_mm in (0, 2, 5, 10, 15, 20, 30, 50):
        dist, valid = [], []
        for seed in range(seeds):
            cloud, line = _synthetic_cloud(3000, seed, amp_mm / 1e3)
            fit = fit_cable(cloud, cfg)
            valid.append(fit.valid)
            # the quadratic the points give, valid or not, against the true centerline
            y = np.linspace(cloud[:, 1].min(), cloud[:, 1].max(), cfg.sample_count)
            curve = TwoPlaneFit(0.0, 1.0, fit.a, fit.b, 0, 0, 0, 0, 0, 0).evaluate(y)
            dist.append(symmetric_polyline_distance_m(curve, line) * 1e3)
        rows.append(
            {
                "s_amplitude_mm": amp_mm,
                "valid_fraction": float(np.mean(valid)),
                "centerline_distance_mm": float(np.median(dist)),
            }
        )
    return rows


def run(args: argparse.Namespace) -> int:
    cfg = ModelingConfig()
    if args.max_fit_points is not None:
        cfg = cfg.model_copy(update={"max_fit_points": args.max_fit_points})
    out: dict = {"speed": bench_speed(cfg, args.repeats, args.points)}
    s = out["speed"]
    print(
        f"fit of {s['points']} points ({s['fitted_points']} after thinning): wall median "
        f"{s['median_ms']:.3f} ms, p99 {s['p99_ms']:.3f} ms, min {s['min_ms']:.3f} ms; CPU median "
        f"{s['cpu_median_ms']:.3f} ms, p99 {s['cpu_p99_ms']:.3f} ms; {s['repeats']} fits, "
        f"load average {s['load_average_1min']:.1f}"
    )
    out["departure"] = bench_departure(cfg, args.seeds)
    print("\ndeparture from a single bend (synthetic, an S along x added):")
    print(
        table(
            ["S amplitude mm", "valid %", "distance mm"],
            [
                [r["s_amplitude_mm"], 100 * r["valid_fraction"], r["centerline_distance_mm"]]
                for r in out["departure"]
            ],
        )
    )
    if not args.no_sim:
        out["sim"] = bench_sim(cfg, args.seeds)
        _print_sim(out["sim"]["summary"])
    write_json(args.json, out)
    return 0


def _print_sim(summary: dict) -> None:
    rows = []
    for name, s in summary.items():
        p, d = s["tip_position_error_mm"], s["tip_direction_error_deg"]
        c = s["centerline_distance_mm"]
        rows.append(
            [
                name,
                100 * s["valid_fraction"],
                p["median"],
                p["p95"],
                d["median"],
                d["p95"],
                c["median"],
                c["p95"],
            ]
        )
    print("\nsimulator scenes (wrist camera -> perception -> model), errors vs truth:")
    print(
        table(
            [
                "cable, plug",
                "valid %",
                "tip mm p50",
                "p95",
                "dir deg p50",
                "p95",
                "dist mm p50",
                "p95",
            ],
            rows,
        )
    )
    for name, s in summary.items():
        if "table_I" not in s:
            continue
        print(f"\nTable I form ({name}, median over the valid models):")
        print(
            table(
                ["state", "a0", "a1", "a2", "b0", "b1", "b2"],
                [
                    [k, *(f"{v:.3f}" for v in t["a"]), *(f"{v:.3f}" for v in t["b"])]
                    for k, t in s["table_I"].items()
                ],
            )
        )


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("model", help="cable model: fit speed, accuracy vs simulator truth")
    p.add_argument("--repeats", type=int, default=2000, help="timed fits (default 2000)")
    p.add_argument("--points", type=int, default=5000, help="points per timed fit (default 5000)")
    p.add_argument("--seeds", type=int, default=10, help="scenes per cable and state (default 10)")
    p.add_argument("--no-sim", action="store_true", help="skip the simulator part")
    p.add_argument("--max-fit-points", type=int, help="override modeling.max_fit_points (0: all)")
    add_json_arg(p)
    p.set_defaults(func=run)
