"""`cableplug trigger`: run the plug task on a running service (a `task/run` Zenoh query)."""

from __future__ import annotations

import argparse
import asyncio
import sys

from schemas.base import Header
from schemas.messages import TaskRequest, TaskResult
from service.cli.common import add_client_args, client_bus_config, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "trigger", help="run the plug task on a running service and print the result"
    )
    add_client_args(p)
    p.add_argument("--target", default="target", help="target socket name (default: target)")
    p.add_argument(
        "--cable",
        choices=["power", "hdmi"],
        required=True,
        help="the cable in the socket (its profile: plug length, grasp window); required, as a "
        "task moves the arm only on an explicit request",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="task timeout [s of service time] (default 120)",
    )
    p.add_argument(
        "--stop-after",
        choices=["initialize", "grasp", "unplug", "pre_insert", "insert"],
        help="run the phases up to this one only (commissioning)",
    )
    p.add_argument("--json", action="store_true", help="print the TaskResult as JSON")
    p.set_defaults(func=main)


async def trigger(args: argparse.Namespace) -> TaskResult:
    from service.bus import Bus

    bus_cfg, robot = client_bus_config(args)
    with Bus.open(bus_cfg, robot=robot) as bus:
        await asyncio.sleep(0.3)  # let the link to the service come up
        request = TaskRequest(
            header=Header(stamp_ns=0),
            target_socket=args.target,
            cable_profile=args.cable,
            timeout_s=args.timeout,
            stop_after=args.stop_after,
        )
        return await bus.query("task/run", request, TaskResult, timeout_s=args.timeout + 10.0)


def main(args: argparse.Namespace) -> int:
    from service.bus import QueryError

    if not args.timeout > 0:
        print("cableplug trigger: --timeout must be > 0", file=sys.stderr)
        return 2
    try:
        result = asyncio.run(trigger(args))
    except QueryError as e:
        print(f"cableplug trigger: {e}", file=sys.stderr)
        return 1
    if args.json:
        print_json(result.model_dump(mode="json"))
    else:
        print(format_result(result))
    return 0 if result.success else 1


def format_result(r: TaskResult) -> str:
    lines = [
        f"task {r.task_id}: {'SUCCESS' if r.success else 'FAILED'} in {r.total_s:.2f} s "
        f"(final phase {r.final_phase.value})"
    ]
    for phase, d in r.phase_durations_s.items():
        retries = r.retries.get(phase, 0)
        lines.append(f"  {phase:<11} {d:7.2f} s" + (f"  ({retries} retries)" if retries else ""))
    if not r.success:
        lines.append(
            f"  failed in {r.failed_phase.value if r.failed_phase else '-'}: {r.failure_reason}"
        )
    return "\n".join(lines)
