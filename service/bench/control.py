"""`cableplug bench control`: period jitter of the 100 Hz control loop at clock speed 1.

The ControlNode runs on the real clock (``MonotonicClock``) against the simulated world (stepped
by its own coroutine at 200 Hz) in one event loop, holding, then running a joint move, with the
bus publishing arm/state, control/twist and control/status. Perception and modelling are NOT in
the process unless ``--service``, which measures inside the whole service running a plug task.
Reported: |period − 10 ms| p50 / p99 / max and
overruns from ``service.clock.Rate``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib

from schemas.base import Header
from schemas.messages import ControlGoal, GoalKind
from service.bus import Bus
from service.bus.loopback import loopback_config
from service.cli.output import add_json_arg, table, write_json
from service.clock import MonotonicClock
from service.control.config import ControlConfig
from service.control.node import ControlNode
from service.kinematics.jaco import HOME_RAD
from sim.drivers import SimArm
from sim.scenario import Scenario, make_world


async def _measure(seconds: float) -> dict:
    clock = MonotonicClock()
    world = make_world(Scenario.from_seed(0), clock)
    bus = Bus.open(loopback_config(), robot="bench-control", clock=clock)
    try:
        async with SimArm(world) as arm:
            node = ControlNode(ControlConfig(), bus, clock, arm)
            tasks = [asyncio.create_task(world.run()), asyncio.create_task(node.run())]
            q = tuple(float(v) for v in HOME_RAD + 0.3)
            node.submit(
                ControlGoal.of(
                    Header(stamp_ns=clock.now_ns()), 1, GoalKind.MOVE_JOINTS, joints_rad=q
                )
            )
            await asyncio.sleep(seconds)
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(asyncio.CancelledError):
                    await t
            return node.rate.stats.summary()
    finally:
        bus.close()


async def _measure_service(seconds: float) -> dict:
    """The whole service in this process (cameras rendering, perception, modelling, control,
    task) at clock speed 1, running a plug task while the control loop's periods are recorded."""
    from schemas.messages import TaskRequest, TaskResult
    from service.app import Service
    from service.config import ServiceConfig

    cfg = ServiceConfig(bus=loopback_config())
    svc = Service(cfg)
    async with svc:
        req = TaskRequest(
            header=Header(stamp_ns=0), cable_profile=cfg.sim.cable_name, timeout_s=seconds + 60.0
        )
        task = asyncio.create_task(
            svc.bus.query("task/run", req, TaskResult, timeout_s=seconds + 70)
        )
        rate = svc.nodes["control"].rate
        rate.stats.jitter_s.clear()
        rate.stats.ticks = rate.stats.overruns = 0
        await asyncio.sleep(seconds)
        summary = rate.stats.summary()
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await task
    return summary


def run(args: argparse.Namespace) -> int:
    if args.service:
        s = asyncio.run(_measure_service(args.seconds))
        print(
            "control loop at 100 Hz, clock speed 1, inside the whole service running a plug "
            "task (sim cameras rendering, perception, modelling, task in the same process)"
        )
    else:
        s = asyncio.run(_measure(args.seconds))
        print(
            "control loop at 100 Hz, clock speed 1, with the simulated world; perception and "
            "modelling not in the process (--service: the whole service)"
        )
    print(
        table(
            ["ticks", "overruns", "p50 ms", "p99 ms", "max ms"],
            [
                [
                    s["ticks"],
                    s["overruns"],
                    f"{s['jitter_p50_s'] * 1e3:.3f}",
                    f"{s['jitter_p99_s'] * 1e3:.3f}",
                    f"{s['jitter_max_s'] * 1e3:.3f}",
                ]
            ],
        )
    )
    write_json(args.json, s)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("control", help="period jitter of the 100 Hz control loop")
    p.add_argument("--seconds", type=float, default=10.0, help="duration (default 10)")
    p.add_argument(
        "--service",
        action="store_true",
        help="measure inside the whole service (perception and modelling in the process)",
    )
    add_json_arg(p)
    p.set_defaults(func=run)
