"""`cableplug run`: the plug task in the simulator, once.

This checkout does not have the plug-task runner yet; this command says so and runs the most
complete thing there is instead: the bus benchmark between two processes
(`cableplug bench bus`), which exercises the messages, the codec and the Zenoh bus end to end.
"""

from __future__ import annotations

import argparse

from service.cli.output import add_json_arg, progress


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("run", help="the plug task in the simulator (not available yet)")
    p.add_argument("--config", metavar="FILE", help="TOML configuration (unused for now)")
    p.add_argument("--seconds", type=float, default=10.0, help="duration of the bus benchmark")
    p.add_argument("--points", type=int, default=20_000, help="CableCloud points")
    add_json_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from service.bench.bus import run as bench_bus

    progress(
        "the plug task runner is not available in this checkout yet; running the most complete "
        "thing there is instead: the bus benchmark (cableplug bench bus)"
    )
    return bench_bus(args)
