"""`cableplug serve`: the service as a daemon, until SIGTERM or SIGINT.

Under systemd (``$NOTIFY_SOCKET`` set) it sends READY=1 when it can take a task, WATCHDOG=1
while its loops are healthy (not when the control loop stalls) and STOPPING=1 at shutdown.
Shutdown: zero velocity first, then the drivers, then the Zenoh session. Exit 0 on a signal,
1 when start-up failed (the reason is logged), 2 on a bad configuration.

Once that ordered shutdown is over (logs flushed), the process ends with ``os._exit``
(``common.run_then_exit``): the interpreter's own finalization would only tear down modules and
the native thread pools of Open3D (TBB) and Zenoh's runtime, nothing of ours, and took 0.4-4.4 s
here after the service had stopped in 14-77 ms (a SIGTERM during a task,
``tests/task/test_serve_process.py``); and ``asyncio.run`` would first wait, without a limit,
for the worker threads' jobs still running (perception's kernels compiling at start-up on a
loaded host kept a stopped process alive). systemd's stop job, and an operator waiting on it,
should not pay for that.
"""

from __future__ import annotations

import argparse
import logging

from service.cli.common import add_config_arg, load_or_exit, run_then_exit, stop_on_signals

log = logging.getLogger("cableplug.serve")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "serve", help="run the service until SIGTERM/SIGINT (systemd Type=notify)"
    )
    add_config_arg(p)
    p.set_defaults(func=main)


async def serve(cfg) -> int:
    from service.app import Service
    from service.systemd import Notifier

    service = Service(cfg, notifier=Notifier())
    stop = stop_on_signals(log)
    try:
        await service.run(stop)
    except Exception as e:
        log.error("service failed: %s: %s", type(e).__name__, e)
        return 1
    finally:
        service.notifier.close()
    return 0


def main(args: argparse.Namespace) -> int:
    cfg = load_or_exit(args.config)
    run_then_exit(serve(cfg))
