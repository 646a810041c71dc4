"""`cableplug sim serve --config FILE`: the simulated world as its own process on the bus.

Runs the world of the configuration's ``[sim]`` (its clock, arm, gripper, cable, cameras at
their rates) and serves it on the bus of ``[bus]`` under ``cableplug/{robot}/`` (``sim.serve``):
the arm on `sim/arm/state` / `sim/arm/command` (the service's ``[arm] driver = "bus"``), the
cameras on `camera/{name}/frame` (``[cameras.<name>] driver = "bus"``), the truth on the
queryable `sim/truth`, and the token ``health/sim``. Real time only (``[clock] speed = 1``):
the processes compare stamps on the host's monotonic clock. ``[realtime]`` schedules its
threads as the service's. SIGTERM/SIGINT: the arm stops first, then the cameras, the world and
the bus; exit 0 (1 when the world could not be served, 2 on a bad configuration).
A helper of ``service.cli.sim`` (no ``register``: it is a subcommand of ``cableplug sim``).
"""

from __future__ import annotations

import argparse
import logging
import sys

from service.cli.common import add_config_arg, load_or_exit, run_then_exit, stop_on_signals

log = logging.getLogger("cableplug.sim.serve")


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser(
        "serve",
        help="serve the simulated world's arm, cameras and truth on the bus (until SIGTERM)",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawTextHelpFormatter,
    )
    add_config_arg(p)
    p.set_defaults(func=main)


async def run(cfg) -> int:
    from sim.serve import serve

    stop = stop_on_signals(log)
    try:
        await serve(cfg.sim, cfg.bus, cfg.robot, stop, cfg.realtime)
    except Exception as e:
        log.error("sim serve failed: %s: %s", type(e).__name__, e)
        return 1
    return 0


def main(args: argparse.Namespace) -> int:
    cfg = load_or_exit(args.config)
    if cfg.clock.speed != 1.0:
        print(
            f"cableplug sim serve: clock.speed = {cfg.clock.speed}: a served world runs in real "
            "time (speed = 1): the processes compare stamps on the host's clock",
            file=sys.stderr,
        )
        return 2
    run_then_exit(run(cfg))  # as `cableplug serve`: no wait on worker threads nor finalization
