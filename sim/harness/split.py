"""Trials of the plug task on the three-process deployment (``deploy/examples/split/``), judged
as the one-process trials (:mod:`sim.harness.trials`) are.

Each trial starts three `cableplug` subprocesses on loopback, with fresh ports and a robot name
of their own, from the trial's configuration (the same seed, cable, initial state, scene and
settings as a one-process trial, so the two compare trial by trial):

- the simulated world (`cableplug sim serve`): the arm, both cameras, the truth ``sim/truth``;
- control + task (`cableplug serve`, ``[arm] driver = "bus"``);
- perception + modelling (`cableplug serve`, ``[cameras.*] driver = "bus"``).

This process is a fourth client on the bus: it waits until every node's ``health/{node}`` token
is alive and the first valid cable model is out (the processes' start-up is not the task's),
asks for ``task/run``, follows ``task/status`` (the phases' start times) and ``arm/state`` (how
many of its 10 ms periods the control loop published: its keep-up), and reads the truth from
``sim/truth`` when the task has ended. Then it stops the processes with SIGTERM (control first:
the arm stops first) and records how long each took to exit. The world runs in real time (the
processes compare stamps on the host's monotonic clock), so the clock speed is 1.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from schemas.messages import ArmState, CableModel, TaskResult, TaskStatus
from service.bus.loopback import endpoint, free_port
from service.config import ServiceConfig
from sim.harness.trials import Trial, _failed_result, make_trial, run_task

log = logging.getLogger("cableplug.bench")

#: The processes of the deployment: name -> the `cableplug` command it runs.
PROCESSES = {"sim": ["sim", "serve"], "control": ["serve"], "perception": ["serve"]}
#: The nodes each `cableplug serve` process runs.
NODES = {"control": ["control", "task"], "perception": ["perception", "modeling"]}
#: The sections of the trial's configuration every process gets (the bus, the clock, the
#: placement and the drivers are the deployment's own).
SHARED = ("sim", "perception", "modeling", "control", "task", "cameras")
#: How long the processes' start-up may take (numba's cache, two cameras' first frames): a bound
#: on a loaded machine, not a speed [s].
START_TIMEOUT_S = 300.0
#: How long a process may take to exit after SIGTERM before it is killed [s].
EXIT_TIMEOUT_S = 30.0
CONTROL_PERIOD_NS = 10_000_000


def to_toml(data: Mapping[str, Any]) -> str:
    """A TOML document of nested tables of scalars and lists (None values left out)."""
    lines: list[str] = []
    _table(data, [], lines)
    return "\n".join(lines) + "\n"


def _table(data: Mapping[str, Any], path: list[str], lines: list[str]) -> None:
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    values = {k: v for k, v in data.items() if v is not None and k not in tables}
    if path and (values or not tables):
        lines.append(f"[{'.'.join(path)}]")
    for k, v in values.items():
        lines.append(f"{k} = {_value(v)}")
    for k, v in tables.items():
        _table(v, [*path, k], lines)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else {float("inf"): "inf", float("-inf"): "-inf"}.get(v, repr(v))
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string for the text of a configuration
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"to_toml: cannot write {type(v).__name__} {v!r}")


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


@dataclass
class Deployment:
    """The three processes' configuration files, ports and robot name for one trial."""

    robot: str
    ports: dict[str, int]
    files: dict[str, Path]
    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    logs: dict[str, Path] = field(default_factory=dict)


def deployment_files(cfg: ServiceConfig, folder: Path) -> Deployment:
    """The files of ``deploy/examples/split/`` for ``cfg``'s trial: each process listens on a
    fresh loopback port and connects to the earlier ones; ``cfg``'s scene and settings in all."""
    ports = {name: free_port() for name in PROCESSES}
    robot = f"split{ports['sim']}"
    shared = cfg.model_dump(mode="json", exclude_defaults=True, include=set(SHARED))

    def bus(name: str, *connect: str) -> dict[str, Any]:
        return {
            "mode": "peer",
            "listen": [endpoint(ports[name])],
            "connect": [endpoint(ports[c]) for c in connect],
            "multicast_scouting": False,
        }

    served = {"driver": "bus", "bus": {"request": True, "queue_frames": 1, "frame_timeout_s": 60}}
    own = {
        "sim": {
            "bus": bus("sim"),
            "realtime": {"priority": 10, "worker_priority": 1},
        },
        "control": {
            "service": {"nodes": NODES["control"]},
            "bus": bus("control", "sim"),
            "arm": {"driver": "bus", "bus": {"state_timeout_s": 1.0, "connect_timeout_s": 120}},
            "realtime": {"priority": 10, "worker_priority": 1, "workers": 3, "freeze_gc": True},
        },
        "perception": {
            "service": {"nodes": NODES["perception"]},
            "bus": bus("perception", "sim", "control"),
            "cameras": {"wrist": served, "head": served},
            "realtime": {"priority": 0, "workers": 3, "freeze_gc": True},
        },
    }
    files = {}
    for name, section in own.items():
        data = _merge({"robot": robot, **shared}, section)
        if name == "sim":
            data.pop("cameras", None)  # the world's cameras are [sim.*]'s
        path = folder / f"{name}.toml"
        path.write_text(to_toml(data))
        files[name] = path
    return Deployment(robot, ports, files)


def start_processes(dep: Deployment, folder: Path, only: tuple[str, ...] | None = None) -> None:
    """The three `cableplug` subprocesses, or those named in ``only`` (their output appended to
    ``folder/NAME.log``)."""
    for name, command in PROCESSES.items():
        if only is not None and name not in only:
            continue
        path = folder / f"{name}.log"
        with open(path, "ab") as out:
            dep.procs[name] = subprocess.Popen(
                [sys.executable, "-m", "service.cli.main", "--log-level", "info", *command]
                + ["--config", str(dep.files[name])],
                stdout=out,
                stderr=subprocess.STDOUT,
            )
        dep.logs[name] = path


def stop_processes(dep: Deployment) -> dict[str, Any]:
    """SIGTERM control first (it stops the arm first), then perception, then the world; each
    killed after ``EXIT_TIMEOUT_S``. Returns each one's exit code and time to exit [s]."""
    out: dict[str, Any] = {}
    for name in ("control", "perception", "sim"):
        p = dep.procs.get(name)
        if p is None:
            continue
        t0 = time.monotonic()
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
        try:
            code: int | str = p.wait(EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            code = "killed"
        out[name] = {"exit": code, "exit_s": round(time.monotonic() - t0, 2)}
    return out


def log_tails(dep: Deployment, n_chars: int = 3000) -> dict[str, str]:
    return {
        name: path.read_text(errors="replace")[-n_chars:]
        for name, path in dep.logs.items()
        if path.exists()
    }


async def _ready(bus: Any, dep: Deployment) -> str | None:
    """None once every node is alive and a first valid cable model is out; else why not."""
    health = bus.health()
    models = bus.subscribe("model/cable", CableModel, maxsize=16)
    deadline = time.monotonic() + START_TIMEOUT_S
    try:
        for node in ("sim", *NODES["control"], *NODES["perception"]):
            while not await health.wait_alive(node, 1.0):
                dead = [n for n, p in dep.procs.items() if p.poll() is not None]
                if dead:
                    return f"bench: the {dead[0]} process exited at start-up"
                if time.monotonic() > deadline:
                    return f"bench: no {node} node within {START_TIMEOUT_S:g} s"
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return f"bench: no valid cable model within {START_TIMEOUT_S:g} s"
            try:
                async with asyncio.timeout(min(left, 5.0)):
                    if (await models.recv()).valid:
                        return None
            except TimeoutError:
                continue
    finally:
        models.close()
        health.close()


class _Follower:
    """The phases' start times (``task/status``) and the control loop's published periods
    (``arm/state``'s sequence numbers and stamps) while the task runs."""

    def __init__(self, bus: Any) -> None:
        self.status = bus.subscribe("task/status", TaskStatus, maxsize=256)
        self.arm = bus.latest("arm/state", ArmState)
        self.phase = ""
        self.phase_start_s: dict[str, float] = {}
        self.first: ArmState | None = None

    async def follow_status(self) -> None:
        async for st in self.status:
            if st.phase.value != self.phase:
                self.phase = st.phase.value
                self.phase_start_s.setdefault(self.phase, st.elapsed_s)

    def mark(self) -> None:
        self.first = self.arm.get()

    def timing(self) -> dict[str, int]:
        """The control loop's ticks and missed periods between :meth:`mark` and now."""
        last = self.arm.get()
        if self.first is None or last is None:
            return {}
        ticks = last.header.seq - self.first.header.seq
        periods = (last.header.stamp_ns - self.first.header.stamp_ns) // CONTROL_PERIOD_NS
        return {"control_ticks": int(ticks), "control_overruns": int(max(0, periods - ticks))}


async def _task(bus: Any, cfg: ServiceConfig, timeout_s: float, stop_after: str | None):
    from sim.serve import query_truth

    follower = _Follower(bus)
    if follower.arm.get() is None:
        await follower.arm.wait_new(5.0)
    follower.mark()
    follow = asyncio.create_task(follower.follow_status())
    try:
        result = await run_task(bus, cfg.sim.cable_name, timeout_s, stop_after)
    finally:
        follow.cancel()
        await asyncio.gather(follow, return_exceptions=True)
    timing = follower.timing()
    try:
        truth = await query_truth(bus, timeout_s=10.0)
    except Exception as e:  # noqa: BLE001 - no truth: the trial is judged by the service only
        log.error("split trial seed %d: no truth: %s", cfg.sim.seed, e)
        truth = None
    return result, truth, timing, follower.phase_start_s


async def run_split_trial(
    cfg: ServiceConfig,
    timeout_s: float = 120.0,
    stop_after: str | None = None,
    on_ready: Callable[[Deployment], None] | None = None,
) -> Trial:
    """One task on a fresh three-process deployment of ``cfg``'s trial; never raises for a
    failing task or process (failures are data). ``Trial.extra``: ``exits`` (each process's
    exit code and seconds to exit after SIGTERM), ``start_s`` (wall time until ready), and the
    processes' log tails when the task failed. ``on_ready(deployment)``: called once every node
    is up, before the task is asked for (benches that act on the processes)."""
    from service.bus import Bus
    from service.bus.loopback import loopback_config
    from service.clock import MonotonicClock

    wall0 = time.perf_counter()
    result: TaskResult | None = None
    truth, timing, phases = None, {}, {}
    extra: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="cableplug-split-") as tmp:
        folder = Path(tmp)
        dep = deployment_files(cfg, folder)
        start_processes(dep, folder)
        bus_cfg = loopback_config(connect_ports=list(dep.ports.values()))
        try:
            with Bus.open(bus_cfg, robot=dep.robot, clock=MonotonicClock()) as bus:
                why = await _ready(bus, dep)
                extra["start_s"] = round(time.perf_counter() - wall0, 1)
                if why is not None:
                    result = _failed_result(why)
                else:
                    if on_ready is not None:
                        on_ready(dep)
                    result, truth, timing, phases = await _task(bus, cfg, timeout_s, stop_after)
        except Exception as e:  # the bench's own bus: a failed trial, with why
            log.error("split trial seed %d: %s: %s", cfg.sim.seed, type(e).__name__, e)
            result = _failed_result(f"bench: {type(e).__name__}: {e}")
        finally:
            with contextlib.suppress(Exception):
                extra["exits"] = await asyncio.to_thread(stop_processes, dep)
        if result is None or not result.success:
            extra["process_logs"] = log_tails(dep)
    trial = make_trial(cfg, stop_after, result, truth, None, time.perf_counter() - wall0, timing)
    trial.phase_start_s = phases
    trial.extra.update(extra)
    return trial
