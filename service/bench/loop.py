"""`cableplug bench loop`: does the 100 Hz loop hold on a loaded machine?

The whole service runs in this process on the simulator at clock speed 1 (cameras rendering,
perception, modelling, control, task), or with ``--split`` the simulator in its own process
(``cableplug sim serve`` as a subprocess; the service's arm and cameras ``driver = "bus"``), the
four nodes here, or with ``--split three`` perception and modelling in a second subprocess
(``cableplug serve``) and control and task here; plug tasks run back to back, and ``--load N`` busy
processes (``while True: pass``, each ending by itself after the run) load the CPUs beside it.
Measured:

- ``arm/state`` as a subscriber on the bus receives it: the rate, and from the stamps the loop
  put on it, the period's jitter |period - 10 ms| (p50, p99), the longest gap, and the messages
  lost on the way (``header.seq``);
- the JACO velocity sender (``drivers/jaco/sender.py``, its own thread) fed with the control
  loop's commands and sending into a recording stand-in for the SDK: its smallest spacing
  between two points, and how many ticks it skipped.

The load average (1 min) is read at the end: note it next to the figures.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from schemas.base import Header
from schemas.messages import ArmState, TaskRequest, TaskResult
from service.cli.output import add_json_arg, progress, table, write_json
from service.realtime import RealtimeConfig

PERIOD_NS = 10_000_000
SPLIT_WORDS = {
    None: "simulator in this process",
    "sim": "simulator in its own process",
    "three": "three processes: simulator; control + task here; perception + modelling",
}


class RecordingSdk:
    """Stands in for Kinova's library behind the velocity sender: records each point's time."""

    def __init__(self) -> None:
        self.sent_ns: list[int] = []

    def send_advance_trajectory(self, point: object) -> None:
        self.sent_ns.append(time.monotonic_ns())


class GcPauses:
    """The garbage collector's collections while installed (``gc.callbacks``): how many per
    generation and the longest [ms] (a collection holds the GIL: no thread runs Python)."""

    def __init__(self) -> None:
        self._t0 = 0
        self.count = [0, 0, 0]
        self.max_ms = [0.0, 0.0, 0.0]

    def __call__(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._t0 = time.perf_counter_ns()
            return
        g = info["generation"]
        self.count[g] += 1
        self.max_ms[g] = max(self.max_ms[g], (time.perf_counter_ns() - self._t0) * 1e-6)

    def summary(self) -> dict[str, Any]:
        return {"collections": list(self.count), "max_ms": [round(m, 2) for m in self.max_ms]}


class LoopTrace:
    """What the event loop's thread ran: every callback longer than ``min_ns`` as (start, end,
    name) on the monotonic clock (``asyncio.events.Handle._run`` wrapped while installed), to
    tell what stood between a late control tick's due time and its start."""

    def __init__(self, min_ns: int = 200_000) -> None:
        self.min_ns = min_ns
        self.spans: list[tuple[int, int, str]] = []
        self._orig: Any = None

    def install(self) -> None:
        self._orig = orig = asyncio.events.Handle._run
        spans, min_ns = self.spans, self.min_ns

        def _run(handle: asyncio.events.Handle) -> None:
            t0 = time.monotonic_ns()
            orig(handle)
            t1 = time.monotonic_ns()
            if t1 - t0 > min_ns:
                spans.append((t0, t1, _callback_name(handle)))

        asyncio.events.Handle._run = _run

    def uninstall(self) -> None:
        if self._orig is not None:
            asyncio.events.Handle._run = self._orig
            self._orig = None


def _callback_name(handle: asyncio.events.Handle) -> str:
    cb = handle._callback
    owner = getattr(cb, "__self__", None)
    if isinstance(owner, asyncio.Task):
        return f"task {owner.get_name()}"
    return getattr(cb, "__qualname__", type(cb).__name__)


def late_tick_causes(
    stamps_ns: list[int],
    spans: list[tuple[int, int, str]],
    offset_ns: int = 0,
    late_ns: int = 2_000_000,
) -> dict[str, Any]:
    """For each tick that started more than ``late_ns`` after its due time (the control loop
    ticks on the clock's grid, never early: due = stamp - stamp mod 10 ms), the other callbacks
    that ran on the loop's thread between the two: how many late ticks, how much of their
    lateness those callbacks cover, and which ran longest there. ``offset_ns``: service clock
    minus monotonic clock (the spans' clock)."""
    spans = sorted((a + offset_ns, b + offset_ns, n) for a, b, n in spans if n != "task control")
    starts = np.asarray([s[0] for s in spans], dtype=np.int64)
    late, covered, total = 0, 0, 0
    by_name: dict[str, int] = {}
    for t in stamps_ns:
        lateness = t % PERIOD_NS  # a tick never starts before its due time
        if lateness <= late_ns:
            continue
        due = t - lateness
        late += 1
        total += lateness
        i = int(np.searchsorted(starts, due - 50_000_000))
        for a, b, name in spans[i:]:
            if a >= t:
                break
            overlap = min(b, t) - max(a, due)
            if overlap > 0:
                covered += overlap
                by_name[name] = by_name.get(name, 0) + overlap
    top = sorted(by_name.items(), key=lambda kv: -kv[1])[:6]
    return {
        "late_ticks": late,
        "late_ms_total": total * 1e-6,
        "covered_by_other_callbacks": covered / total if total else 0.0,
        "top_ms": {k: round(v * 1e-6, 2) for k, v in top},
    }


def busy_processes(n: int, seconds: float) -> list[subprocess.Popen[bytes]]:
    """``n`` processes spinning a CPU for ``seconds`` (they end by themselves)."""
    code = f"import time\nt = time.monotonic() + {seconds}\nwhile time.monotonic() < t: pass\n"
    return [subprocess.Popen([sys.executable, "-c", code]) for _ in range(n)]


def stamp_figures(stamps_ns: list[int], seqs: list[int]) -> dict[str, Any]:
    """Rate, period jitter p50/p99, max gap and lost messages from received arm/state stamps."""
    t = np.sort(np.asarray(stamps_ns, dtype=np.int64))
    if len(t) < 3:
        return {"received": len(t)}
    period = np.diff(t)
    jitter = np.abs(period - PERIOD_NS)
    s = np.sort(np.asarray(seqs, dtype=np.int64))
    return {
        "received": int(len(t)),
        "rate_hz": float((len(t) - 1) / ((t[-1] - t[0]) * 1e-9)),
        "jitter_p50_ms": float(np.percentile(jitter, 50) * 1e-6),
        "jitter_p99_ms": float(np.percentile(jitter, 99) * 1e-6),
        "max_gap_ms": float(period.max() * 1e-6),
        "gaps_over_30ms": int(np.sum(period > 30_000_000)),
        "lost": int(s[-1] - s[0] + 1 - len(np.unique(s))),
    }


def spacing_figures(sent_ns: list[int]) -> dict[str, Any]:
    d = np.diff(np.asarray(sent_ns, dtype=np.int64))
    if len(d) == 0:
        return {"points": len(sent_ns)}
    return {
        "points": len(sent_ns),
        "min_spacing_ms": float(d.min() * 1e-6),
        "under_5ms": int(np.sum(d < 5_000_000)),
        "spacing_p50_ms": float(np.percentile(d, 50) * 1e-6),
    }


async def _tasks_back_to_back(svc: Any, stop: asyncio.Event, done: list[str]) -> None:
    while not stop.is_set():
        req = TaskRequest(
            header=Header(stamp_ns=svc.clock.now_ns()),
            cable_profile=svc.cfg.sim.cable_name,
            timeout_s=60.0,
        )
        try:
            res = await svc.bus.query("task/run", req, TaskResult, timeout_s=70.0)
            done.append("ok" if res.success else f"failed in {res.failed_phase}")
        except asyncio.CancelledError:
            raise
        except Exception as e:  # noqa: BLE001 - a failed task still loaded the machine
            done.append(f"error: {e}")
            await asyncio.sleep(0.5)


def split_configs(
    rt: RealtimeConfig, tmp: Path, sim_rt: RealtimeConfig | None = None, three: bool = False
) -> tuple[Any, Path, Path | None]:
    """``--split``: the service's configuration (the arm and both cameras served on the bus),
    the file of the `cableplug sim serve` it connects to (loopback; its ``[realtime]``
    priorities ``sim_rt``'s, default the service's) and, with ``three``, the file of a
    `cableplug serve` running perception and modelling (this process: control and task)."""
    from service.bus.loopback import free_port, loopback_config
    from service.config import ServiceConfig

    sim_rt = sim_rt or rt
    sim_port, own_port, perception_port = free_port(), free_port(), free_port()
    robot = f"loop{sim_port}"
    sim_toml = tmp / "sim.toml"
    sim_toml.write_text(
        f'robot = "{robot}"\n[bus]\nlisten = ["tcp/127.0.0.1:{sim_port}"]\n'
        f"[realtime]\npriority = {sim_rt.priority}\nworker_priority = {sim_rt.worker_priority}\n"
    )
    served = {"driver": "bus", "bus": {"request": True, "queue_frames": 1, "frame_timeout_s": 60}}
    perception_toml = None
    nodes = ["task", "control", "perception", "modeling"]
    if three:
        nodes = ["task", "control"]
        perception_toml = tmp / "perception.toml"
        perception_toml.write_text(
            f'robot = "{robot}"\n[service]\nnodes = ["perception", "modeling"]\n[bus]\n'
            f'listen = ["tcp/127.0.0.1:{perception_port}"]\n'
            f'connect = ["tcp/127.0.0.1:{sim_port}", "tcp/127.0.0.1:{own_port}"]\n'
            + "".join(
                f'[cameras.{c}]\ndriver = "bus"\n[cameras.{c}.bus]\nrequest = true\n'
                "queue_frames = 1\nframe_timeout_s = 60\n"
                for c in ("wrist", "head")
            )
            + f"[realtime]\npriority = 0\nworkers = {rt.workers}\n"
        )
    cfg = ServiceConfig.model_validate(
        {
            "robot": robot,
            "service": {"nodes": nodes},
            "bus": loopback_config(own_port, connect_ports=[sim_port]).model_dump(),
            "realtime": rt.model_dump(),
            "arm": {"driver": "bus", "bus": {"connect_timeout_s": 120.0}},
            "cameras": {"wrist": served, "head": served},
        }
    )
    return cfg, sim_toml, perception_toml


def cli_process(command: list[str], config: Path, log: Any) -> subprocess.Popen[bytes]:
    """`cableplug <command> --config FILE` in a subprocess (stopped with SIGTERM)."""
    return subprocess.Popen(
        [sys.executable, "-m", "service.cli.main", *command, "--config", str(config)],
        stdout=log,
        stderr=subprocess.STDOUT,
    )


async def measure(
    seconds: float,
    load: int,
    rt: RealtimeConfig,
    warmup_s: float = 3.0,
    trace_loop: bool = False,
    split: str | None = None,
    sim_priority: int | None = None,
) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="cableplug-bench-loop-") as tmp:
        return await _measure(
            seconds, load, rt, warmup_s, trace_loop, split, Path(tmp), sim_priority
        )


async def _measure(
    seconds: float,
    load: int,
    rt: RealtimeConfig,
    warmup_s: float,
    trace_loop: bool,
    split: str | None,
    tmp: Path,
    sim_priority: int | None = None,
) -> dict[str, Any]:
    from drivers.jaco.sender import VelocitySender
    from service.app import Service
    from service.bus.loopback import loopback_config
    from service.config import ServiceConfig

    subprocs: list[subprocess.Popen[bytes]] = []
    log_file = None
    if split:
        sim_rt = None
        if sim_priority is not None:
            sim_worker = min(rt.worker_priority, sim_priority - 1) if sim_priority > 0 else 0
            sim_rt = RealtimeConfig(priority=sim_priority, worker_priority=max(0, sim_worker))
        cfg, sim_toml, perception_toml = split_configs(rt, tmp, sim_rt, three=split == "three")
        log_file = open(tmp / "subprocesses.log", "wb")  # noqa: SIM115 - closed below
        subprocs.append(cli_process(["sim", "serve"], sim_toml, log_file))
        if perception_toml is not None:
            subprocs.append(cli_process(["serve"], perception_toml, log_file))
    else:
        cfg = ServiceConfig(bus=loopback_config(), realtime=rt)
    svc = Service(cfg)
    procs = busy_processes(load, seconds + warmup_s + 60.0)
    try:
        async with svc:
            if split == "three":  # the perception process's start-up is not measured
                health = svc.bus.health()
                for node in ("perception", "modeling"):
                    if not await health.wait_alive(node, 300.0):
                        raise RuntimeError(f"bench loop --split three: no {node} node in 300 s")
            sdk = RecordingSdk()
            sender = VelocitySender(sdk, threading.Lock(), svc.clock)
            arm_send = svc.arm.send_velocity

            async def send_and_feed(qdot_radps: np.ndarray) -> None:
                await arm_send(qdot_radps)
                sender.command(np.degrees(qdot_radps))

            svc.arm.send_velocity = send_and_feed
            sub = svc.bus.subscribe("arm/state", ArmState, maxsize=100_000)
            stop, tasks_done = asyncio.Event(), list[Any]()
            runner = asyncio.create_task(_tasks_back_to_back(svc, stop, tasks_done))
            await asyncio.sleep(warmup_s)
            while sub.get_nowait() is not None:
                pass
            sender.start()
            pauses = GcPauses()
            gc.callbacks.append(pauses)
            trace = LoopTrace()
            if trace_loop:
                trace.install()
            stamps, seqs = [], []
            t_end = time.monotonic() + seconds
            while time.monotonic() < t_end:
                await asyncio.sleep(0.05)
                while (msg := sub.get_nowait()) is not None:
                    stamps.append(msg.header.stamp_ns)
                    seqs.append(msg.header.seq)
            sender.stop()
            gc.callbacks.remove(pauses)
            trace.uninstall()
            stop.set()
            runner.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await runner
            load_avg = os.getloadavg()
            control = svc.nodes["control"]
            out = {
                "seconds": seconds,
                "split": split,
                "sim_priority": sim_priority,
                "load_processes": load,
                "realtime": rt.model_dump(),
                "load_average_1m": load_avg[0],
                "tasks": tasks_done,
                "arm_state": stamp_figures(stamps, seqs),
                "sender": spacing_figures(sdk.sent_ns)
                | {"too_close": sender.stats.too_close, "overruns": sender.stats.overruns},
                "loop": control.rate.stats.summary(),
                "stale_periods": control.stale_periods,
                "stale_arm_periods": control.stale_arm_periods,
                "gc": pauses.summary(),
                "world_thread": {
                    "ticks": getattr(svc.world, "thread_ticks", 0),
                    "max_behind_ms": getattr(svc.world, "thread_max_behind_ms", 0.0),
                },
            }
            if trace_loop:
                offset_ns = svc.clock.now_ns() - time.monotonic_ns()
                out["late_ticks"] = late_tick_causes(stamps, trace.spans, offset_ns)
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()
        for sub in reversed(subprocs):
            sub.terminate()
            try:
                sub.wait(30)
            except subprocess.TimeoutExpired:
                sub.kill()
                sub.wait()
        if log_file is not None:
            log_file.close()
    return out


def run(args: argparse.Namespace) -> int:
    progress(f"bench loop: {args.seconds:g} s with {args.load} busy processes beside the service")
    switch = None if args.switch_interval_ms <= 0 else args.switch_interval_ms * 1e-3
    rt = RealtimeConfig(
        priority=args.priority,
        worker_priority=args.worker_priority,
        worker_nice=args.worker_nice,
        switch_interval_s=switch,
        workers=args.workers,
        freeze_gc=not args.no_freeze_gc,
    )
    r = asyncio.run(
        measure(
            args.seconds,
            args.load,
            rt,
            trace_loop=args.trace_loop,
            split=args.split,
            sim_priority=args.sim_priority,
        )
    )
    a, s = r["arm_state"], r["sender"]
    print(
        "arm/state and the JACO sender, service on the simulator running plug tasks "
        f"({SPLIT_WORDS[args.split]}), "
        f"{args.load} busy processes, load average {r['load_average_1m']:.2f}; "
        f"[realtime] priority {rt.priority}, workers {rt.workers} at "
        f"{f'RR {rt.worker_priority}' if rt.worker_priority else f'nice {rt.worker_nice}'}, "
        "switch interval "
        f"{'5 ms (CPython)' if switch is None else f'{switch * 1e3:g} ms'}"
    )
    print(
        table(
            ["rate Hz", "jitter p50 ms", "p99 ms", "max gap ms", "gaps>30ms", "lost"],
            [
                [
                    f"{a.get('rate_hz', 0):.2f}",
                    f"{a.get('jitter_p50_ms', float('nan')):.3f}",
                    f"{a.get('jitter_p99_ms', float('nan')):.3f}",
                    f"{a.get('max_gap_ms', float('nan')):.1f}",
                    a.get("gaps_over_30ms", 0),
                    a.get("lost", 0),
                ]
            ],
        )
    )
    print(
        table(
            ["sender points", "min spacing ms", "<5 ms", "skipped late", "overruns"],
            [
                [
                    s["points"],
                    f"{s.get('min_spacing_ms', float('nan')):.2f}",
                    s.get("under_5ms", 0),
                    s["too_close"],
                    s["overruns"],
                ]
            ],
        )
    )
    g = r["gc"]
    print(
        f"garbage collections (gen 0/1/2): {g['collections']}, longest {g['max_ms']} ms"
        f"{' (heap frozen at start)' if rt.freeze_gc else ''}"
    )
    w = r["world_thread"]
    if not args.split:
        print(f"simulated world: {w['ticks']} ticks, at most {w['max_behind_ms']:.1f} ms behind")
    if "late_ticks" in r:
        lt = r["late_ticks"]
        print(
            f"ticks > 2 ms late: {lt['late_ticks']} ({lt['late_ms_total']:.1f} ms in all), "
            f"{lt['covered_by_other_callbacks']:.0%} of it other callbacks on the loop's thread: "
            f"{lt['top_ms']} (ms); the rest: waiting for the GIL"
        )
    print(
        f"tasks: {len(r['tasks'])} ({', '.join(r['tasks'][:6])}); periods with stale input: "
        f"{r['stale_periods']}, of which the arm state: {r['stale_arm_periods']}"
    )
    write_json(args.json, r)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("loop", help="the 100 Hz loop's rate and jitter on a loaded machine")
    p.add_argument("--seconds", type=float, default=30.0, help="measured duration (default 30)")
    p.add_argument("--load", type=int, default=2, help="busy processes beside it (default 2)")
    defaults = RealtimeConfig()
    p.add_argument(
        "--priority",
        type=int,
        default=defaults.priority,
        help="[realtime] priority: SCHED_FIFO of the loop's thread, 0 = normal (default "
        f"{defaults.priority})",
    )
    p.add_argument(
        "--worker-priority",
        type=int,
        default=defaults.worker_priority,
        help="[realtime] worker_priority: SCHED_RR of the other threads, 0 = normal "
        f"(default {defaults.worker_priority})",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=defaults.workers,
        help=f"[realtime] workers: threads of the executor (default {defaults.workers})",
    )
    p.add_argument(
        "--worker-nice",
        type=int,
        default=defaults.worker_nice,
        help=f"[realtime] worker_nice: nice of the other threads (default {defaults.worker_nice})",
    )
    p.add_argument(
        "--switch-interval-ms",
        type=float,
        default=(defaults.switch_interval_s or 0.0) * 1e3,
        help="[realtime] switch_interval_s in ms, 0 = CPython's 5 ms "
        f"(default {(defaults.switch_interval_s or 0) * 1e3:g})",
    )
    p.add_argument(
        "--trace-loop",
        action="store_true",
        help="time the event loop's callbacks and tell what ran before each late tick",
    )
    p.add_argument(
        "--split",
        nargs="?",
        const="sim",
        choices=["sim", "three"],
        default=None,
        help="'sim' (the default of --split): the simulator in its own process (`cableplug sim "
        "serve`), the service's arm and cameras with driver = 'bus'; 'three': also perception "
        "and modelling in a process of their own (`cableplug serve`), control and task here",
    )
    p.add_argument(
        "--sim-priority",
        type=int,
        default=None,
        help="with --split: the simulator process's [realtime] priority (0 = normal "
        "scheduling; default: --priority)",
    )
    p.add_argument(
        "--no-freeze-gc",
        action="store_true",
        help="[realtime] freeze_gc = false: the start-up heap stays in the collector's reach",
    )
    add_json_arg(p)
    p.set_defaults(func=run)
