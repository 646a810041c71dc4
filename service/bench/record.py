"""`cableplug bench record`: what recording everything costs, camera frames included.

Two phases of ``--duration`` s each on one loopback bus, the same traffic as the service's:
a 100 Hz loop on the event loop publishing `arm/state` (as control does), the cable cloud and
the model at the wrist camera's rate, and the socket pose at the head camera's; in the second
phase both cameras' frames (rendered once by the simulator, 640 x 480; per frame converted to
the bus message, encoded and published from a worker thread, as perception does: every wrist
frame, ``--wrist-hz`` 30, and the head frames of the
socket stage, ``--head-hz`` 2 = `[perception] socket_rate_hz`) are published too and
everything is recorded (``service.record``: lossless channels and the Foxglove views into an
MCAP file, `[record]` defaults). Figures: the recorder's writer
thread CPU time and the process's CPU time per second in each phase (the difference is the
whole cost of recording: frame publishing, the writer, Zenoh for what crosses it), the same
per group of threads (from /proc: the event loop, the worker threads that put frames and
clouds, the recorder's writer, Zenoh's threads), the 100 Hz loop's rate and period jitter in
both, what was written and dropped. The frames are published on demand, as perception does:
with the recorder in the process and nobody else subscribing they never enter Zenoh.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from schemas.base import Header, Pose
from schemas.messages import (
    ArmState,
    CableCloud,
    CableModel,
    CameraFrame,
    GripperInfo,
    SocketPose,
)
from service.cli.output import add_json_arg, progress, table, write_json
from service.clock import Rate

LOOP_HZ = 100.0

_THREAD_GROUPS = {
    "MainThread": "event loop (100 Hz loop, small puts)",
    "asyncio": "worker threads (frame and cloud puts: encoding, the tap)",
    "recorder": "recorder writer",
}
_OTHER_THREADS = "Zenoh's threads and others"


def _thread_cpu() -> dict[int, tuple[str, float]]:
    """CPU seconds of each thread of this process (Linux: /proc/self/task), by native id, with
    the group it belongs to (Python threads by name, the rest: Zenoh's)."""
    names = {t.native_id: t.name for t in threading.enumerate() if t.native_id is not None}
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[int, tuple[str, float]] = {}
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in map(int, tids):
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue  # the thread ended meanwhile
        name = names.get(tid, "")
        group = next((g for p, g in _THREAD_GROUPS.items() if name.startswith(p)), _OTHER_THREADS)
        out[tid] = (group, (int(fields[11]) + int(fields[12])) / tick)  # utime + stime
    return out


def _by_group(before: dict[int, tuple[str, float]], after: dict[int, tuple[str, float]]) -> dict:
    """CPU seconds per thread group between two :func:`_thread_cpu` readings."""
    groups = dict.fromkeys([*_THREAD_GROUPS.values(), _OTHER_THREADS], 0.0)
    for tid, (group, cpu_s) in after.items():
        groups[group] += cpu_s - before.get(tid, (group, 0.0))[1]
    return groups


def _frames() -> dict[str, Any]:
    """The simulator's driver frames of both cameras (published as perception does: converted
    to the bus message, then encoded, on a worker thread, per frame)."""
    from service.clock import MonotonicClock
    from sim.drivers import still_frame
    from sim.scenario import Scenario, make_world

    scenario = Scenario.from_seed(0, "power", "middle")
    world = make_world(scenario, MonotonicClock())
    return {
        name: still_frame(cam, world)
        for name, cam in (("wrist", scenario.wrist), ("head", scenario.head))
    }


def _put_frame(pub: Any, name: str, frame: Any) -> bool:
    """What perception's worker thread does with an input frame when frames are recorded."""
    from drivers.bus_camera import frame_message

    return pub.put(frame_message(name, frame))


def _arm_state(stamp_ns: int) -> ArmState:
    z = np.zeros(6)
    return ArmState(
        header=Header(stamp_ns=stamp_ns),
        position_rad=z,
        velocity_radps=z,
        command_radps=z,
        T_world_ee=Pose(position_m=(0.3, 0.0, 0.4), quat_xyzw=(0.0, 0.0, 0.0, 1.0)),
        gripper=GripperInfo(closed=False, holding=False, moving=False),
    )


def _cloud_and_model(stamp_ns: int) -> tuple[CableCloud, CableModel]:
    rng = np.random.default_rng(stamp_ns % 1000)
    pts = rng.random((1500, 3), dtype=np.float32)
    cloud = CableCloud(header=Header(stamp_ns=stamp_ns), found=True, points_m=pts)
    y = np.linspace(-0.3, -0.1, 20)
    samples = np.stack([0.01 * y, y, 0.2 - y * y], axis=1)
    tip = Pose(position_m=(0.0, -0.33, 0.2), quat_xyzw=(0.0, 0.0, 0.0, 1.0))
    model = CableModel(
        header=Header(stamp_ns=stamp_ns),
        valid=True,
        cloud_stamp_ns=stamp_ns,
        samples_m=samples,
        arc_lengths_m=np.linspace(0.05, 0.3, 20),
        T_world_tip=tip,
        T_world_grasp=tip,
        T_world_ee_grasp=tip,
    )
    return cloud, model


async def _phase(
    bus: Any, frames: dict[str, Any] | None, duration_s: float, hz: dict[str, float]
) -> dict[str, Any]:
    """The traffic for ``duration_s``; frames published when given. The loop's figures and the
    process CPU time."""
    clock = bus.clock
    arm = bus.publisher("arm/state", ArmState)
    cloud_pub = bus.publisher("perception/cable_cloud", CableCloud)
    model_pub = bus.publisher("model/cable", CableModel)
    socket_pub = bus.publisher("perception/socket", SocketPose)
    frame_pubs = {
        n: bus.publisher(f"camera/{n}/frame", CameraFrame, on_demand=True)  # as perception's
        for n in frames or {}
    }
    rate = Rate(clock, LOOP_HZ)
    stop_ns = clock.now_ns() + int(duration_s * 1e9)

    async def loop() -> None:
        while clock.now_ns() < stop_ns:
            await rate.tick()
            arm.put(_arm_state(clock.now_ns()))

    async def wrist() -> None:
        r = Rate(clock, hz["wrist"])
        while clock.now_ns() < stop_ns:
            await r.tick()
            cloud, model = _cloud_and_model(clock.now_ns())
            if "wrist" in frame_pubs:
                await asyncio.to_thread(_put_frame, frame_pubs["wrist"], "wrist", frames["wrist"])
            await asyncio.to_thread(cloud_pub.put, cloud)
            model_pub.put(model)

    async def head() -> None:
        r = Rate(clock, hz["head"])
        while clock.now_ns() < stop_ns:
            await r.tick()
            if "head" in frame_pubs:
                await asyncio.to_thread(_put_frame, frame_pubs["head"], "head", frames["head"])
            socket_pub.put(SocketPose(header=Header(stamp_ns=clock.now_ns()), found=False))

    threads0 = _thread_cpu()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    await asyncio.gather(loop(), wrist(), head())
    cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
    threads = _by_group(threads0, _thread_cpu())
    for p in (arm, cloud_pub, model_pub, socket_pub, *frame_pubs.values()):
        p.close()
    s = rate.stats.summary()
    return {
        "wall_s": wall_s,
        "process_cpu_per_s": cpu_s / wall_s,
        "thread_cpu_per_s": {g: c / wall_s for g, c in threads.items()},
        "loop_hz": s["ticks"] / wall_s,
        "loop_overruns": s["overruns"],
        "loop_jitter_p50_ms": 1e3 * s.get("jitter_p50_s", float("nan")),
        "loop_jitter_p99_ms": 1e3 * s.get("jitter_p99_s", float("nan")),
    }


def unit_costs(
    frames: dict[str, Any],
    out_dir: Path,
    hz: dict[str, float],
    image_hz: float,
    view_hz: float,
) -> dict[str, Any]:
    """The writer's CPU time per message of each kind (lossless channel + Foxglove view), in this
    thread alone, and what they add up to at the service's rates: the budget without the
    machine's other load."""
    from foxglove import Context, open_mcap

    from drivers.bus_camera import frame_message
    from schemas.codec import encode
    from schemas.messages import ControlStatus, GoalKind, GoalState, TaskStatus, Twist
    from service.record.config import RecordConfig
    from service.record.raw import RawChannels
    from service.record.recorder import write_options
    from service.record.views import Views

    cloud, model = _cloud_and_model(1)
    wrist, head = (frame_message(n, frames[n]) for n in ("wrist", "head"))
    h = Header(stamp_ns=1)
    kinds = {
        "camera/wrist/frame": (wrist, hz["wrist"], min(hz["wrist"], image_hz)),
        "camera/head/frame": (head, hz["head"], min(hz["head"], image_hz)),
        "arm/state": (_arm_state(1), LOOP_HZ, min(LOOP_HZ, view_hz)),
        "control/twist": (
            Twist(
                header=h, linear_mps=(0, 0, 0), angular_radps=(0, 0, 0), command_radps=np.zeros(6)
            ),
            LOOP_HZ,
            min(LOOP_HZ, view_hz),
        ),
        "perception/cable_cloud": (cloud, hz["wrist"], min(hz["wrist"], view_hz)),
        "model/cable": (model, hz["wrist"], min(hz["wrist"], view_hz)),
        "control/status": (
            ControlStatus(header=h, goal_id=1, kind=GoalKind.ALIGN, state=GoalState.RUNNING),
            10.0,
            10.0,
        ),
        "task/status": (TaskStatus(header=h, task_id=1, phase="grasp", running=True), 10.0, 10.0),
    }
    ctx = Context()
    path = out_dir / "unit.mcap"
    writer = open_mcap(
        path, context=ctx, allow_overwrite=True, writer_options=write_options("none")
    )
    raw, views = RawChannels(ctx), Views(ctx, 1e9, 1e9, RecordConfig().depth_images)
    rows, total = {}, 0.0
    for key, (msg, rate_hz, view_hz) in kinds.items():
        data = encode(msg)
        n = 20 if key.startswith("camera/") else 200
        t0 = time.thread_time()
        for i in range(n):
            raw.log(key, data, i)
        t1 = time.thread_time()
        for i in range(n):
            views.handle(key, data, i)
        t2 = time.thread_time()
        raw_ms, view_ms = 1e3 * (t1 - t0) / n, 1e3 * (t2 - t1) / n
        share = (raw_ms * rate_hz + view_ms * view_hz) / 1e3
        rows[key] = {
            "bytes": len(data),
            "raw_ms": raw_ms,
            "view_ms": view_ms,
            "rate_hz": rate_hz,
            "view_hz": view_hz,
            "core_share": share,
        }
        total += share
    writer.close()
    path.unlink()
    return {"per_key": rows, "core_share": total}


async def _bench(args: argparse.Namespace, out_dir: Path) -> dict[str, Any]:
    from service.bus import Bus
    from service.bus.loopback import loopback_config
    from service.clock import MonotonicClock
    from service.record.config import RecordConfig
    from service.record.recorder import Recorder

    frames = _frames()
    hz = {"wrist": args.wrist_hz, "head": args.head_hz}
    progress("bench record: the writer's cost per message, alone")
    defaults = RecordConfig()
    units = unit_costs(frames, out_dir, hz, defaults.image_rate_hz, defaults.view_rate_hz)
    with Bus.open(loopback_config(), robot="bench", clock=MonotonicClock()) as bus:
        progress(f"bench record: {args.duration:g} s without recording")
        base = await _phase(bus, None, args.duration, hz)
        opts = RecordConfig(compression=args.compression, camera_frames=True)
        path = out_dir / "bench.mcap"
        rec = Recorder(bus, bus.clock, ["**"], path=path, options=opts).start()
        progress(f"bench record: {args.duration:g} s recording everything into {path}")
        t0 = time.perf_counter()
        recording = await _phase(bus, frames, args.duration, hz)
        stats = rec.close()
        drain_s = time.perf_counter() - t0 - recording["wall_s"]
    size = os.path.getsize(path)
    if not args.keep:
        path.unlink()
    return {
        "unit_costs": units,
        "without": base,
        "recording": recording,
        "writer_cpu_per_s": stats["cpu_s"] / recording["wall_s"],
        "recording_cost_per_s": recording["process_cpu_per_s"] - base["process_cpu_per_s"],
        "drain_after_s": drain_s,
        "written": stats["written"],
        "frames_written": sum(n for k, n in stats["per_key"].items() if k.startswith("camera/")),
        "dropped_queue": stats["dropped_queue"],
        "dropped_size": stats["dropped_size"],
        "mb_per_s": size / 1e6 / recording["wall_s"],
        "file": str(path) if args.keep else None,
    }


def run(args: argparse.Namespace) -> int:
    from service.bench.meta import finish, load_average, version

    if not min(args.duration, args.wrist_hz, args.head_hz) > 0:
        raise SystemExit("cableplug bench record: --duration, --wrist-hz, --head-hz must be > 0")
    meta = {
        "bench": "record",
        "version": version(),
        "options": {k: v for k, v in vars(args).items() if k != "func"},
        "machine": {"cpus": os.cpu_count(), "load_average_start": load_average()},
    }
    wall0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        r = asyncio.run(_bench(args, Path(args.out_dir or tmp)))
    b, w = r["without"], r["recording"]

    def pct(x: float) -> str:
        return f"{100 * x:.1f} %"

    print(
        f"recording everything, 640x480 frames of the wrist camera at {args.wrist_hz:g} Hz and "
        f"the head camera at {args.head_hz:g} Hz, "
        f"compression {args.compression}, {args.duration:g} s per phase "
        f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)"
    )
    print(
        table(
            ["", "without recording", "recording"],
            [
                [
                    "process CPU [% of a core]",
                    pct(b["process_cpu_per_s"]),
                    pct(w["process_cpu_per_s"]),
                ],
                ["100 Hz loop rate [Hz]", f"{b['loop_hz']:.1f}", f"{w['loop_hz']:.1f}"],
                ["loop overruns", b["loop_overruns"], w["loop_overruns"]],
                [
                    "loop jitter p50 / p99 [ms]",
                    f"{b['loop_jitter_p50_ms']:.2f} / {b['loop_jitter_p99_ms']:.2f}",
                    f"{w['loop_jitter_p50_ms']:.2f} / {w['loop_jitter_p99_ms']:.2f}",
                ],
            ],
        )
    )
    print(
        f"recorder writer thread: {pct(r['writer_cpu_per_s'])} of a core; whole cost of "
        f"recording (process CPU difference): {pct(r['recording_cost_per_s'])}; "
        f"{r['written']} messages ({r['frames_written']} frames), {r['mb_per_s']:.0f} MB/s, "
        f"dropped {r['dropped_queue']} (queue) {r['dropped_size']} (size)"
    )
    tb, tw = b["thread_cpu_per_s"], w["thread_cpu_per_s"]
    print(
        table(
            ["threads [% of a core]", "without recording", "recording", "difference"],
            [[g, pct(tb[g]), pct(tw[g]), pct(tw[g] - tb[g])] for g in tw],
        )
    )
    u = r["unit_costs"]
    print(
        table(
            ["key", "bytes", "lossless [ms]", "view [ms]", "rate / view [Hz]", "% of a core"],
            [
                [
                    k,
                    v["bytes"],
                    f"{v['raw_ms']:.3f}",
                    f"{v['view_ms']:.3f}",
                    f"{v['rate_hz']:g} / {v['view_hz']:g}",
                    pct(v["core_share"]),
                ]
                for k, v in u["per_key"].items()
            ],
        )
    )
    print(f"writer thread at these rates, from the costs alone: {pct(u['core_share'])} of a core")
    write_json(args.json, {**finish(meta, time.perf_counter() - wall0), "result": r})
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "record", help="the CPU cost of recording everything and the 100 Hz loop's rate"
    )
    p.add_argument("--duration", type=float, default=10.0, help="seconds per phase (default 10)")
    p.add_argument("--wrist-hz", type=float, default=30.0, help="wrist frames per s (30)")
    p.add_argument(
        "--head-hz", type=float, default=2.0, help="head frames per s (2: the socket stage's rate)"
    )
    p.add_argument("--compression", choices=["none", "lz4", "zstd"], default="none")
    p.add_argument("--out-dir", metavar="DIR", help="where the file goes (default: a temp dir)")
    p.add_argument("--keep", action="store_true", help="keep the recording")
    add_json_arg(p)
    p.set_defaults(func=run)
