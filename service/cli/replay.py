"""`cableplug replay FILE.mcap`: a recording back on the bus with its original timing.

The lossless channels (`cableplug-msgpack`) are published on their keys, paced by the file's
log times / ``--speed``, so a service (or another tool) sees the recorded run again.
``--rerun`` runs perception and modelling in this process on the replayed camera frames
(recorded with `[record] camera_frames = true`) instead of replaying their outputs, and compares
the models they make with the recorded ones (prints the differences as JSON).
"""

from __future__ import annotations

import argparse
import asyncio
import sys

from service.cli.common import add_client_args, client_bus_config, load_or_exit, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("replay", help="put a recording (MCAP) back on the bus")
    p.add_argument("file", metavar="FILE.mcap")
    add_client_args(p)
    p.add_argument("--keys", metavar="GLOB", help="comma-separated key expressions (default all)")
    p.add_argument("--speed", type=float, default=1.0, help="pace factor (default 1: as recorded)")
    p.add_argument(
        "--rerun",
        action="store_true",
        help="run perception and modelling here on the recorded frames; compare the models",
    )
    p.set_defaults(func=main)


async def _replay(args: argparse.Namespace) -> dict:
    from service.bus import Bus
    from service.record.keys import parse_keys
    from service.record.replay import recorded_keys, replay

    recorded_keys(args.file)  # a file that is not a recording: say so before connecting
    bus_cfg, robot = client_bus_config(args)
    with Bus.open(bus_cfg, robot=robot) as bus:
        if args.rerun:
            from service.record.rerun import compare_models, recorded_models, rerun

            cfg = load_or_exit(args.config)
            stats, models, _ = await rerun(bus, cfg, args.file, speed=args.speed)
            diff = compare_models(recorded_models(args.file), models)
            return {"published": dict(stats.published), "models": diff.to_dict()}
        stats = await replay(bus, args.file, parse_keys(args.keys), speed=args.speed)
        return {
            "published": dict(stats.published),
            "failed": stats.failed,
            "duration_s": stats.duration_s,
        }


def main(args: argparse.Namespace) -> int:
    if not args.speed > 0:
        print("cableplug replay: --speed must be > 0", file=sys.stderr)
        return 2
    from service.record.replay import RecordingError

    try:
        out = asyncio.run(_replay(args))
    except (RecordingError, ValueError) as e:
        print(f"cableplug replay: {e}", file=sys.stderr)
        return 2
    print_json(out)
    return 0
