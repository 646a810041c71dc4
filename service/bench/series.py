"""`cableplug bench series`: task after task on ONE service, as a user runs it again and again.

One world and one service (the code path of `cableplug serve`: Zenoh on loopback, the four
coroutines, the sim drivers) take ``--tasks`` `task/run` queries in a row, each an explicit
TaskRequest, nothing reset in between: after a success the plug sits in the other socket and
the arm where the task left it, so every task must find the plug (the source) and the empty hole
(the target) again from perception.

Each task is judged twice: by the service's verdict and by the simulator's truth read right
after the reply: the plug is seated, in the socket that was empty when the task began. A
*false success* is a service success the truth contradicts. After a failed task the next one
starts from wherever the failure left the plug (a dropped plug cannot be plugged: the series
goes on, and its truth is then a failure too).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import time
from typing import Any

from schemas.base import Header
from schemas.messages import TaskRequest, TaskResult
from service.bench.meta import add_common_args, base_config, finish, metadata
from service.cli.output import add_json_arg, progress, table, write_json
from service.config import ServiceConfig

SOCKETS = ("source", "target")


def series_truth(seated_before: str | None, seated_after: str | None) -> bool:
    """The truth of one task of a series: seated, in the other socket than at its start (the
    one that was empty). A plug in no socket at the start has no empty-hole target: any socket
    then counts."""
    if seated_after not in SOCKETS:
        return False
    return seated_before not in SOCKETS or seated_after != seated_before


async def run_series(
    cfg: ServiceConfig, tasks: int, timeout_s: float, on_task=None
) -> list[dict[str, Any]]:
    """``tasks`` tasks on one service; one record per task (never raises for a failing task)."""
    from service.app import Service
    from service.bus import QueryError

    rows: list[dict[str, Any]] = []
    async with Service(cfg) as svc:
        world = svc.world
        for i in range(tasks):
            before = world.truth()
            wall0 = time.perf_counter()
            control = svc.nodes.get("control")
            rates = [
                r
                for r in (getattr(world, "rate", None), getattr(control, "rate", None))
                if r is not None
            ]
            runs0 = [(r.stats.ticks, r.stats.overruns) for r in rates]
            request = TaskRequest(
                header=Header(stamp_ns=svc.clock.now_ns()),
                cable_profile=cfg.sim.cable_name,
                timeout_s=timeout_s,
            )
            try:
                r = await svc.bus.query("task/run", request, TaskResult, timeout_s=timeout_s + 10)
                result = r.model_dump(mode="json")
            except QueryError as e:
                result = {"success": False, "failed_phase": None, "failure_reason": str(e)}
                result.update(total_s=0.0, retries={}, phase_durations_s={})
            after = world.truth()
            truth = series_truth(before.seated_in, after.seated_in)
            c = after.counters
            row = {
                "task": i,
                "success": bool(result["success"]),
                "truth_success": truth,
                "false_success": bool(result["success"]) and not truth,
                "seated_before": before.seated_in,
                "seated_after": after.seated_in,
                "plug_state": str(after.plug_state.value),
                "failed_phase": result.get("failed_phase"),
                "failure_reason": result.get("failure_reason", ""),
                "total_s": float(result.get("total_s", 0.0)),
                "phase_durations_s": result.get("phase_durations_s", {}),
                "retries": result.get("retries", {}),
                "limit_violations": c.velocity_limit_hits + c.position_limit_hits,
                "wall_s": time.perf_counter() - wall0,
                "keep_up": _keep_up(rates, runs0),
            }
            rows.append(row)
            if on_task is not None:
                on_task(row)
    return rows


def _keep_up(rates, runs0) -> float | None:
    """The fraction of its periods the slower of the world and the control loop ran during
    the task (as ``Trial.keep_up``)."""
    fr = []
    for r, (t0, o0) in zip(rates, runs0, strict=True):
        ticks, over = r.stats.ticks - t0, r.stats.overruns - o0
        fr.append(ticks / max(1, ticks + over))
    return min(fr) if fr else None


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r["total_s"] for r in rows if r["success"]]
    return {
        "tasks": len(rows),
        "successes": sum(r["success"] for r in rows),
        "truth_successes": sum(r["truth_success"] for r in rows),
        "false_successes": sum(r["false_success"] for r in rows),
        "tasks_with_retries": sum(1 for r in rows if any(r["retries"].values())),
        "limit_violations": rows[-1]["limit_violations"] if rows else 0,  # cumulative counters
        "completion_mean_s": sum(ok) / len(ok) if ok else None,
        "completion_max_s": max(ok) if ok else None,
        "keep_up_min": min((r["keep_up"] for r in rows if r["keep_up"] is not None), default=None),
    }


def _line(n: int, r: dict[str, Any]) -> str:
    verdict = "ok" if r["success"] else f"FAILED in {r['failed_phase']}: {r['failure_reason']}"
    truth = "truth ok" if r["truth_success"] else "truth FAIL"
    return (
        f"task {r['task'] + 1}/{n}: {verdict}, {truth} (plug {r['seated_before']} -> "
        f"{r['seated_after'] or r['plug_state']}), {r['total_s']:.1f} s sim, "
        f"{r['wall_s']:.1f} s wall, keep-up {r['keep_up'] or 0:.2f}, retries {r['retries'] or '-'}"
    )


def run(args: argparse.Namespace) -> int:
    cfg = base_config(args)
    if args.tasks < 1:
        raise SystemExit(f"cableplug bench series: --tasks must be >= 1, got {args.tasks}")
    speed = 1.0 if args.speed == "auto" else float(args.speed)  # one clock for the series
    from service.bus.loopback import loopback_config

    cfg = cfg.model_copy(
        update={
            "sim": cfg.sim.with_cable(args.cable).model_copy(
                update={"seed": args.seed, "initial": args.initial}
            ),
            "clock": cfg.clock.model_copy(update={"speed": speed}),
            "bus": loopback_config(),
        }
    )
    meta = metadata("series", cfg, args)
    wall0 = time.perf_counter()
    progress(
        f"bench series: {args.tasks} tasks on one service, cable {args.cable}, seed {args.seed}, "
        f"initial {args.initial}, clock x{speed:g}"
    )
    rows = asyncio.run(
        run_series(cfg, args.tasks, args.timeout, lambda r: progress(_line(args.tasks, r)))
    )
    s = summarize(rows)
    wall = time.perf_counter() - wall0
    print(
        f"{args.tasks} tasks in a row on one service, cable {args.cable}, seed {args.seed}, "
        f"wall {wall:.0f} s, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    )
    print(
        table(
            ["", "this run"],
            [
                ["success (service)", f"{s['successes']}/{s['tasks']}"],
                ["success (truth)", f"{s['truth_successes']}/{s['tasks']}"],
                ["false successes", s["false_successes"]],
                ["tasks with retries", s["tasks_with_retries"]],
                ["limit violations", s["limit_violations"]],
                [
                    "completion mean / max [s]",
                    "-"
                    if s["completion_mean_s"] is None
                    else f"{s['completion_mean_s']:.2f} / {s['completion_max_s']:.2f}",
                ],
            ],
        )
    )
    write_json(args.json, {**finish(meta, wall), "summary": s, "tasks": rows})
    return 0 if s["truth_successes"] == s["tasks"] and s["false_successes"] == 0 else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "series", help="task after task on one service (the plug goes back and forth)"
    )
    p.add_argument("--tasks", type=int, default=10, help="tasks in a row (default 10)")
    p.add_argument("--cable", choices=["power", "hdmi"], default="power")
    p.add_argument(
        "--initial",
        choices=["random", "left", "middle", "right"],
        default="random",
        help="the first task's initial cable state (default random)",
    )
    # the task's own default (TaskRequest, `cableplug trigger`): the series is what a user runs
    add_common_args(p, timeout_s=TaskRequest.model_fields["timeout_s"].default)
    add_json_arg(p)
    p.set_defaults(func=run)
