"""`cableplug record`: the bus into an MCAP file, from another process (or host).

Every message put on the bus (or the ``--keys`` chosen) goes into ``--out`` as it travelled,
plus Foxglove's well-known schemas for the topics a person looks at (``service.record``), until
``--duration`` seconds have passed or SIGINT/SIGTERM. Camera frames are on the bus only when the
service runs with `[record] camera_frames = true`. The summary (messages per key, dropped)
goes to stdout.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys

from service.cli.common import add_client_args, client_bus_config, load_or_exit, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("record", help="record the bus into an MCAP file (Foxglove)")
    add_client_args(p)
    p.add_argument(
        "--out",
        metavar="FILE.mcap",
        help="the file (default: [record] path, 'recordings/cableplug-{time}.mcap')",
    )
    p.add_argument(
        "--keys",
        metavar="GLOB",
        help="comma-separated key expressions, e.g. 'perception/**,model/cable' (default: all)",
    )
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--viewer",
        action="store_true",
        help="also serve the channels live on Foxglove's WebSocket ([viewer] host, port)",
    )
    p.set_defaults(func=main)


async def record(args: argparse.Namespace) -> dict:
    from service.bus import Bus
    from service.record.keys import parse_keys
    from service.record.recorder import Recorder, resolve_path

    cfg = load_or_exit(args.config)
    bus_cfg, robot = client_bus_config(args)
    keys = parse_keys(args.keys) if args.keys else cfg.record.keys
    path = resolve_path(args.out or cfg.record.path)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    with Bus.open(bus_cfg, robot=robot) as bus:
        rec = Recorder(
            bus,
            bus.clock,
            keys,
            path=path,
            options=cfg.record,
            viewer=cfg.viewer if args.viewer else None,
            metadata={"source": "cableplug record"},
        ).start()
        print(f"cableplug record: {path}, keys {','.join(keys)}", file=sys.stderr, flush=True)
        try:
            await asyncio.wait_for(stop.wait(), args.duration)
        except TimeoutError:
            pass
        return rec.close()


def main(args: argparse.Namespace) -> int:
    if args.duration is not None and not args.duration > 0:
        print("cableplug record: --duration must be > 0", file=sys.stderr)
        return 2
    try:
        stats = asyncio.run(record(args))
    except (ValueError, RuntimeError, OSError) as e:
        print(f"cableplug record: {e}", file=sys.stderr)
        return 2
    print_json(stats)
    return 0
