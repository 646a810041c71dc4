"""`cableplug status`: follow the `task/status` stream of a running service."""

from __future__ import annotations

import argparse
import asyncio
import json

from schemas.messages import TaskStatus
from service.cli.common import add_client_args, client_bus_config


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("status", help="follow the task status stream of a running service")
    add_client_args(p)
    p.add_argument("--count", type=int, default=0, help="stop after N messages (default: follow)")
    p.add_argument(
        "--seconds", type=float, default=0.0, help="stop after S seconds (default: follow)"
    )
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--changes", action="store_true", help="print only when phase or retries change")
    p.set_defaults(func=main)


async def follow(args: argparse.Namespace) -> int:
    from service.bus import Bus

    bus_cfg, robot = client_bus_config(args)
    n, last = 0, None
    with Bus.open(bus_cfg, robot=robot) as bus:
        sub = bus.subscribe("task/status", TaskStatus, maxsize=64)
        async with asyncio.timeout(args.seconds or None):
            async for st in sub:
                key = (st.task_id, st.phase, tuple(sorted(st.retries.items())), st.last_error)
                if args.changes and key == last:
                    continue
                last = key
                if args.json:
                    print(json.dumps(st.model_dump(mode="json"), default=str), flush=True)
                else:
                    print(format_status(st), flush=True)
                n += 1
                if args.count and n >= args.count:
                    break
    return 0


def format_status(st: TaskStatus) -> str:
    retries = " ".join(f"{k}:{v}" for k, v in st.retries.items())
    running = "running" if st.running else "idle"
    s = f"task {st.task_id} {st.phase.value:<11} {running:<7} {st.elapsed_s:7.2f} s"
    if retries:
        s += f"  retries {retries}"
    if st.last_error:
        s += f"  last error: {st.last_error}"
    return s


def main(args: argparse.Namespace) -> int:
    try:
        return asyncio.run(follow(args))
    except TimeoutError:
        return 0
    except KeyboardInterrupt:
        return 130
