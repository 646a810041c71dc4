"""`cableplug bench kill`: how fast the arm stops when the perception process dies mid-move.

The three-process deployment (``sim.harness.split``: `cableplug sim serve`; control + task;
perception + modelling), each a subprocess on loopback. Per kill: this process (a client on the
bus) sends a ``move_joints`` goal on `control/goal`, waits until the served arm moves, SIGKILLs
the perception process and times, on the host's monotonic clock (one clock for every process):

- **token seen lost**: this process's own Zenoh callback gets the ``health/perception`` (or
  ``health/modeling``) DELETE: what the kernel and Zenoh take, as control's session sees it;
- **zero command**: the stamp of the first zero `sim/arm/command` control sent after the kill
  (the bus arm stamps a command when it sends it): the above plus control's reaction;
- **arm at rest**: the stamp of the first `sim/arm/state` the world published after the kill
  with every joint below 1e-6 rad/s: the above plus the served arm applying it (the world steps
  at 200 Hz).

Then it starts the perception process again and waits for its tokens before the next kill.
``--stand-in``: instead of the real perception process, a small Python process holding the
``health/perception`` and ``health/modeling`` tokens (``--stand-in-mb``: with that much memory
touched, as the real one holds: the kernel frees a dead process's memory before it closes its
sockets), which restarts in a second where the real one takes most of a minute.
Figures: median and p99 over the kills, and the load average.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from service.cli.output import add_json_arg, progress, table, write_json

#: The served arm reads at rest below this joint speed [rad/s] (the world's arm is kinematic).
AT_REST_RADPS = 1e-6
#: The arm counts as moving above this joint speed [rad/s].
MOVING_RADPS = 0.05
STAND_IN = """
import os, sys, time, numpy as np
if int(sys.argv[5]) > 0:  # every thread after this one (Zenoh's) inherits the policy
    os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(int(sys.argv[5])))
from service.bus import Bus
from service.bus.loopback import loopback_config
from service.clock import MonotonicClock
ballast = np.ones(int(float(sys.argv[3]) * 2**20), dtype=np.uint8)  # touched: resident
bus = Bus.open(loopback_config(int(sys.argv[1]), [int(p) for p in sys.argv[2].split(",")]),
               robot=sys.argv[4], clock=MonotonicClock())
tokens = [bus.liveliness("perception"), bus.liveliness("modeling")]
while True:
    time.sleep(3600)
"""


def stand_in(dep: Any, megabytes: float, priority: int = 0) -> subprocess.Popen[bytes]:
    """A process holding the perception and modelling nodes' tokens only (``priority`` > 0:
    all its threads SCHED_RR at that priority)."""
    ports = dep.ports
    connect = f"{ports['sim']},{ports['control']}"
    return subprocess.Popen(
        [sys.executable, "-c", STAND_IN, str(ports["perception"]), connect, str(megabytes)]
        + [dep.robot, str(priority)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


class _Watch:
    """What this process sees after a kill: the token's loss (in Zenoh's thread), the first
    zero command and the first state at rest after ``killed_ns``."""

    def __init__(self, bus: Any) -> None:
        from schemas.served import ArmCommand, ServedArmState

        self.health = bus.health()
        self.health.on_lost_now.append(self._lost)
        self.commands = bus.subscribe("sim/arm/command", ArmCommand, maxsize=10_000)
        self.states = bus.subscribe("sim/arm/state", ServedArmState, maxsize=10_000)
        self.killed_ns = 0
        self.lost_ns: int | None = None

    def _lost(self, node: str) -> None:
        if node in ("perception", "modeling") and self.lost_ns is None and self.killed_ns:
            self.lost_ns = time.monotonic_ns()

    def drain(self) -> None:
        while self.commands.get_nowait() is not None:
            pass
        while self.states.get_nowait() is not None:
            pass

    async def until_moving(self) -> None:
        while True:
            st = await self.states.recv()
            if float(np.max(np.abs(st.velocity_radps))) > MOVING_RADPS:
                return

    async def after_kill(self) -> dict[str, float | None]:
        zero_ns = rest_ns = None
        while rest_ns is None:
            st = await self.states.recv()
            if st.header.stamp_ns > self.killed_ns and np.all(
                np.abs(st.velocity_radps) < AT_REST_RADPS
            ):
                rest_ns = st.header.stamp_ns
        await asyncio.sleep(0.3)  # the commands come from another process than the states
        while (cmd := self.commands.get_nowait()) is not None:
            stamp = cmd.header.stamp_ns
            if zero_ns is None and stamp > self.killed_ns and not np.any(cmd.qdot_radps):
                zero_ns = stamp

        def ms(t: int | None) -> float | None:
            return None if t is None else (t - self.killed_ns) * 1e-6

        return {"token_lost_ms": ms(self.lost_ns), "zero_command_ms": ms(zero_ns)} | {
            "at_rest_ms": ms(rest_ns)
        }


async def _wait_alive(bus: Any, nodes: tuple[str, ...], timeout_s: float) -> None:
    health = bus.health()
    try:
        for node in nodes:
            if not await health.wait_alive(node, timeout_s):
                raise RuntimeError(f"bench kill: no {node} node within {timeout_s:g} s")
    finally:
        health.close()


async def measure(
    kills: int, use_stand_in: bool, megabytes: float, priority: int = 0
) -> dict[str, Any]:
    from schemas.base import Header
    from schemas.messages import ControlGoal, GoalKind
    from service.bus import Bus
    from service.bus.loopback import loopback_config
    from service.clock import MonotonicClock
    from service.config import ServiceConfig
    from service.kinematics.jaco import HOME_RAD
    from sim.harness.split import (
        NODES,
        START_TIMEOUT_S,
        deployment_files,
        start_processes,
        stop_processes,
    )

    with tempfile.TemporaryDirectory(prefix="cableplug-bench-kill-") as tmp:
        folder = Path(tmp)
        dep = deployment_files(ServiceConfig(), folder)
        start_processes(dep, folder, only=("sim", "control") if use_stand_in else None)
        if use_stand_in:
            dep.procs["perception"] = stand_in(dep, megabytes, priority)
        rows: list[dict[str, float | None]] = []
        bus_cfg = loopback_config(connect_ports=list(dep.ports.values()))
        try:
            with Bus.open(bus_cfg, robot=dep.robot, clock=MonotonicClock()) as bus:
                goals = bus.publisher("control/goal", ControlGoal)
                watch = _Watch(bus)
                for k in range(kills):
                    await _wait_alive(bus, ("sim", *NODES["control"]), START_TIMEOUT_S)
                    await _wait_alive(bus, tuple(NODES["perception"]), START_TIMEOUT_S)
                    await asyncio.sleep(0.5)  # control sees the tokens too
                    q = HOME_RAD + np.array([0.4 if k % 2 == 0 else -0.4, 0, 0, 0, 0, 0])
                    watch.drain()
                    goals.put(
                        ControlGoal.of(
                            Header(stamp_ns=bus.clock.now_ns()),
                            10_000 + k,
                            GoalKind.MOVE_JOINTS,
                            joints_rad=tuple(float(v) for v in q),
                        )
                    )
                    async with asyncio.timeout(60):  # a deadlock guard, not a speed
                        await watch.until_moving()
                    watch.lost_ns = None
                    watch.killed_ns = time.monotonic_ns()
                    dep.procs["perception"].kill()
                    async with asyncio.timeout(60):
                        row = await watch.after_kill()
                    await asyncio.to_thread(dep.procs["perception"].wait)
                    rows.append(row)
                    progress(
                        f"kill {k + 1}/{kills}: token seen lost {_fmt(row['token_lost_ms'])}, "
                        f"zero command {_fmt(row['zero_command_ms'])}, arm at rest "
                        f"{_fmt(row['at_rest_ms'])} ms after the kill"
                    )
                    watch.killed_ns = 0
                    if use_stand_in:
                        dep.procs["perception"] = stand_in(dep, megabytes, priority)
                    else:
                        start_processes(dep, folder, only=("perception",))
        finally:
            await asyncio.to_thread(stop_processes, dep)
    return {
        "kills": rows,
        "stand_in": use_stand_in,
        "stand_in_mb": megabytes if use_stand_in else None,
        "stand_in_priority": priority if use_stand_in else None,
        "load_average_1m": os.getloadavg()[0],
        "summary": {key: _stats([r[key] for r in rows]) for key in rows[0]} if rows else {},
    }


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}"


def _stats(xs: list[float | None]) -> dict[str, float | None]:
    a = np.asarray([x for x in xs if x is not None], dtype=float)
    if a.size == 0:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    return {
        "p50": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "n": int(a.size),
    }


def run(args: argparse.Namespace) -> int:
    if args.kills < 1:
        raise SystemExit(f"cableplug bench kill: --kills must be >= 1, got {args.kills}")
    what = (
        f"a stand-in of {args.stand_in_mb:g} MB"
        + (f" at SCHED_RR {args.stand_in_priority}" if args.stand_in_priority else "")
        if args.stand_in
        else "the perception process"
    )
    progress(f"bench kill: {args.kills} kills of {what} while the arm moves")
    r = asyncio.run(measure(args.kills, args.stand_in, args.stand_in_mb, args.stand_in_priority))
    s = r["summary"]
    print(
        f"the arm's stop after a SIGKILL of {what} (three processes on loopback, "
        f"{len(r['kills'])} kills, load average {r['load_average_1m']:.2f}), ms after the kill:"
    )
    print(
        table(
            ["", "p50", "p99", "max", "n"],
            [
                [name, _fmt(s[key]["p50"]), _fmt(s[key]["p99"]), _fmt(s[key]["max"]), s[key]["n"]]
                for name, key in (
                    ("token seen lost (this process's Zenoh callback)", "token_lost_ms"),
                    ("zero command sent (control's stamp)", "zero_command_ms"),
                    ("arm at rest (the served world's stamp)", "at_rest_ms"),
                )
            ],
        )
    )
    write_json(args.json, r)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "kill", help="the arm's stop when the perception process is killed mid-move"
    )
    p.add_argument("--kills", type=int, default=5, help="number of kills (default 5)")
    p.add_argument(
        "--stand-in",
        action="store_true",
        help="kill a small process holding perception's and modelling's tokens instead of the "
        "real perception process (restarts in a second)",
    )
    p.add_argument(
        "--stand-in-mb",
        type=float,
        default=0.0,
        help="memory the stand-in holds, touched [MB] (default 0)",
    )
    p.add_argument(
        "--stand-in-priority",
        type=int,
        default=0,
        help="the stand-in's threads at SCHED_RR of this priority (0: normal scheduling): "
        "a killed process runs its own exit, sockets closed last, when it gets a CPU",
    )
    add_json_arg(p)
    p.set_defaults(func=run)
