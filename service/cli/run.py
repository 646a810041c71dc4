"""`cableplug run`: the whole service with simulator drivers in one process, one plug task.

What `make run` calls. It builds the simulated world from ``[sim]`` (``--seed``, ``--cable``,
``--initial`` override it), starts the service on the scaled clock (``--speed``), sends the task
through the service's own `task/run` queryable, prints a phase timeline while it runs and the
result at the end, and compares the service's verdict with the simulator's truth. Exit 0 only
when the service reports success.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys

from schemas.base import Header
from schemas.messages import TaskRequest, TaskResult, TaskStatus
from service.cli.common import add_config_arg, load_or_exit
from service.cli.status import format_status
from service.cli.trigger import format_result


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "run", help="run one plug task in the simulator (service + world in one process)"
    )
    add_config_arg(p)
    p.add_argument("--seed", type=int, help="scenario seed (default: [sim] seed)")
    p.add_argument(
        "--cable", choices=["power", "hdmi"], help="cable profile (default: [sim] cable)"
    )
    p.add_argument(
        "--initial", choices=["left", "middle", "right", "random"], help="initial cable state"
    )
    p.add_argument("--speed", type=float, help="clock speed factor (default: [clock] speed)")
    p.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="task timeout [s of simulated time]",
    )
    p.add_argument(
        "--json", metavar="FILE", help="write the result, the truth and the timeline as JSON"
    )
    p.add_argument("--quiet", action="store_true", help="print only the result")
    p.set_defaults(func=main)


def _config(args: argparse.Namespace):
    cfg = load_or_exit(args.config)
    sim = {
        k: v
        for k, v in (("seed", args.seed), ("cable", args.cable), ("initial", args.initial))
        if v is not None
    }
    if sim:
        cfg = cfg.model_copy(update={"sim": cfg.sim.model_copy(update=sim)})
    if args.speed is not None:
        if not 0 < args.speed <= 100:
            print("cableplug run: --speed must be in (0, 100]", file=sys.stderr)
            raise SystemExit(2)
        cfg = cfg.model_copy(update={"clock": cfg.clock.model_copy(update={"speed": args.speed})})
    if cfg.arm.driver != "sim":
        print(
            "cableplug run: runs the simulator only; use `cableplug serve` with hardware",
            file=sys.stderr,
        )
        raise SystemExit(2)
    return cfg


async def run_once(
    cfg, timeout_s: float, quiet: bool = False
) -> tuple[TaskResult, dict, list[str]]:
    """Start the service, run one task through `task/run`, stop. Returns the result, the
    simulator's truth at the end and the timeline lines."""
    from service.app import Service

    service = Service(cfg)
    timeline: list[str] = []
    async with service:
        bus = service.bus
        status = bus.subscribe("task/status", TaskStatus, maxsize=64)

        async def follow() -> None:
            last = None
            async for st in status:
                key = (st.phase, tuple(sorted(st.retries.items())))
                if key != last:
                    last = key
                    line = format_status(st)
                    timeline.append(line)
                    if not quiet:
                        print(line, flush=True)

        follower = asyncio.create_task(follow())
        request = TaskRequest(
            header=Header(stamp_ns=service.clock.now_ns()),
            cable_profile=cfg.sim.cable_name,
            timeout_s=timeout_s,
        )
        try:
            result = await bus.query("task/run", request, TaskResult, timeout_s=timeout_s + 10.0)
        finally:
            follower.cancel()
        truth = service.world.truth() if service.world is not None else None
    return result, _truth_summary(truth), timeline


def _truth_summary(truth) -> dict:
    if truth is None:
        return {}
    out = {}
    for name in ("plug_state", "limit_violations", "time_s"):
        if hasattr(truth, name):
            v = getattr(truth, name)
            out[name] = v.value if hasattr(v, "value") else v
    return out


def main(args: argparse.Namespace) -> int:
    cfg = _config(args)
    if not args.quiet:
        print(
            f"cableplug run: seed {cfg.sim.seed}, cable {cfg.sim.cable_name}, "
            f"initial {cfg.sim.initial}, "
            f"clock x{cfg.clock.speed:g}",
            flush=True,
        )
    from service.bus import QueryError

    try:
        result, truth, timeline = asyncio.run(run_once(cfg, args.timeout, args.quiet))
    except QueryError as e:
        print(f"cableplug run: {e}", file=sys.stderr)
        return 1
    print(format_result(result))
    if truth:
        print(f"simulator truth: {truth}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {"result": result.model_dump(mode="json"), "truth": truth, "timeline": timeline},
                f,
                indent=2,
                default=str,
            )
    return 0 if result.success else 1
