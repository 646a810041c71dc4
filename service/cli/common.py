"""Helpers shared by the task-facing commands: config loading, a client bus, output."""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import os
import signal
import sys
import traceback
from collections.abc import Coroutine
from typing import Any, NoReturn

from service.config import BusConfig, ConfigError, ServiceConfig, load_config


def add_config_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config", metavar="FILE", help="TOML configuration (default: built-in simulator defaults)"
    )


def load_or_exit(path: str | None) -> ServiceConfig:
    try:
        return load_config(path)
    except ConfigError as e:
        print(f"cableplug: configuration error:\n{e}", file=sys.stderr)
        raise SystemExit(2) from None


def add_client_args(p: argparse.ArgumentParser) -> None:
    add_config_arg(p)
    p.add_argument(
        "--connect",
        metavar="ENDPOINT",
        action="append",
        default=None,
        help="Zenoh endpoint of the service, e.g. tcp/127.0.0.1:7447 (repeatable); "
        "default: the [bus] section of --config",
    )
    p.add_argument("--robot", help="robot name of the key space (default: from --config, 'jaco')")


def client_bus_config(args: argparse.Namespace) -> tuple[BusConfig, str]:
    """A client-side BusConfig: the config file's [bus], with --connect replacing its endpoints
    (then no listener: a client connects, it does not accept)."""
    cfg = load_or_exit(getattr(args, "config", None))
    bus = cfg.bus.model_copy()
    if args.connect:
        bus = BusConfig(
            zenoh_config=None,
            mode="peer",
            listen=[],
            connect=list(args.connect),
            multicast_scouting=cfg.bus.multicast_scouting,
        )
    elif bus.listen and not bus.connect:
        # The service listens there: connect to it instead of listening on the same port.
        bus = bus.model_copy(update={"connect": list(bus.listen), "listen": []})
    return bus, args.robot or cfg.robot


def print_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2, sort_keys=True, default=str))


def stop_on_signals(log: logging.Logger) -> asyncio.Event:
    """An event set by SIGTERM or SIGINT (logged), for a daemon's main coroutine."""

    stop = asyncio.Event()

    def on_signal(signum: int) -> None:
        log.info("received %s: stopping", signal.Signals(signum).name)
        stop.set()

    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, on_signal, sig)
    return stop


def run_then_exit(main: Coroutine[Any, Any, int]) -> NoReturn:
    """Run a daemon's main coroutine (its own ordered shutdown included), flush the logs and
    end the process with ``os._exit(code)``.

    Not ``asyncio.run``: after the coroutine it joins the default executor's threads, without a
    time limit on Python 3.11, so a worker still inside a long job (a kernel compiled at start-up
    on a loaded host, a frame in flight) would hold the process after "service stopped" for as
    long as that job lasts; the job holds nothing the shutdown has not already closed. Nor the
    interpreter's finalization: it only tears down modules and native thread pools."""
    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    code = 1
    try:
        code = loop.run_until_complete(main)
    except BaseException:  # noqa: BLE001 - os._exit below would swallow it unsaid
        traceback.print_exc()
        code = 1
    finally:
        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
