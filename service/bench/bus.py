"""`cableplug bench bus`: codec timings, and bus latency between two processes over loopback TCP.

(a) an ArmState (the 100 Hz state message) at 100 Hz, (b) a CableCloud of 20,000 float32 points
at 30 Hz, and (c) raw zenoh-python: the same ArmState bytes at 100 Hz on the same two sessions,
taken in Zenoh's callback (what Zenoh itself costs). A peer process (started with
``subprocess``; it opens its Zenoh session after it starts) publishes each stream with
``header.stamp_ns`` (raw: 8 leading bytes, then the sequence number) = CLOCK_MONOTONIC as
``put`` starts, set on the wire as ``put`` sets ``header.seq``; this process subscribes
through the Bus and takes the latency when the consumer coroutine gets the message, so a
figure includes encode, Zenoh, decode (on the Zenoh thread) and the hand-over to the event
loop: what a node sees. ``Subscription.arrived_ns`` splits it into put -> decoded (encode,
Zenoh, decode) and the hand-over. CLOCK_MONOTONIC is one clock for
every process of a host.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh

from schemas.base import Header, Message, Pose
from schemas.codec import _unpack, decode, encode, encode_dict, pack
from schemas.compiled import validator
from schemas.messages import ArmState, CableCloud, GripperInfo
from service.bus import Bus, Publisher
from service.bus.allocator import keep_large_blocks
from service.bus.loopback import loopback_config
from service.cli.output import add_json_arg, progress, table, write_json
from service.clock import MonotonicClock, Rate

STREAMS: dict[str, tuple[type[Message], float]] = {
    "arm": (ArmState, 100.0),
    "cloud": (CableCloud, 30.0),
}
RAW_HZ = 100.0
RAW_KEY = "bench/raw"


def arm_state(stamp_ns: int = 0) -> ArmState:
    """An ArmState as the control loop publishes it."""
    q = np.linspace(0.1, 0.6, 6)
    return ArmState(
        header=Header(stamp_ns=stamp_ns),
        position_rad=q,
        velocity_radps=q * 0.1,
        command_radps=q * 0.1,
        T_world_ee=Pose(position_m=(0.1, -0.4, 0.3), quat_xyzw=(0.0, 0.0, 0.0, 1.0)),
        gripper=GripperInfo(closed=True, holding=True, moving=False),
    )


def cable_cloud(points: int, stamp_ns: int = 0) -> CableCloud:
    """A CableCloud of ``points`` float32 points, as perception publishes it."""
    rng = np.random.default_rng(0)
    pts = rng.normal(0.0, 0.1, size=(points, 3)).astype(np.float32)
    return CableCloud(
        header=Header(stamp_ns=stamp_ns),
        found=True,
        points_m=pts,
        box_uv=(10.0, 20.0, 200.0, 220.0),
        center_m=(0.0, -0.3, 0.2),
    )


def _stats_us(samples_ns: list[int]) -> dict[str, float]:
    if not samples_ns:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    a = np.asarray(samples_ns, dtype=np.float64) / 1e3
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "n": int(a.size),
    }


def time_codec(msg: Message, budget_s: float, max_n: int = 5000) -> dict[str, Any]:
    """Encode, decode (and its two steps: unpack = msgpack and arrays, validate = the compiled
    validator) and encode+decode timings [µs] of ``msg`` within ``budget_s``; the last also in
    this thread's CPU time (what the code costs, less what a busy machine adds by preempting).
    Each is timed in a loop of its own: a loop that runs the steps as well between two
    encode+decode times code that the caches did not keep (the cold cost of a decode is the
    bus step table's "decode in Zenoh's callback")."""
    schema = type(msg)
    wire = encode(msg)
    check = validator(schema)

    def both() -> None:
        decode(encode(msg), schema)

    def unpack_only() -> None:
        _unpack(wire, "")

    body = _unpack(wire, "")
    del body["schema"], body["version"]
    ops: dict[str, Callable[[], Any] | None] = {
        "encode_us": lambda: encode(msg),
        "decode_us": lambda: decode(wire, schema),
        "unpack_us": unpack_only,
        "validate_us": None if check is None else (lambda: check(body)),
        "encode_decode_us": both,
    }
    share = budget_s / (len(ops) + 1)
    result: dict[str, Any] = {"bytes": len(wire)}
    for name, fn in ops.items():
        result[name] = _stats_us(_time(fn, share, max_n) if fn is not None else [])
    result["encode_decode_cpu_us"] = _stats_us(_time(both, share, max_n, time.thread_time_ns))
    return result


def _time(
    fn: Callable[[], Any],
    budget_s: float,
    max_n: int,
    clock: Callable[[], int] = time.perf_counter_ns,
) -> list[int]:
    """Times [ns] of ``fn()`` by ``clock``, as many as ``budget_s`` allows (at most ``max_n``)."""
    fn()  # warm: caches, the compiled validator
    samples: list[int] = []
    end = time.perf_counter() + budget_s
    while len(samples) < max_n and time.perf_counter() < end:
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return samples


# -- the peer process -------------------------------------------------------------------------


async def _publish(bus: Bus, stream: str, seconds: float, points: int) -> None:
    schema, hz = STREAMS[stream]
    pub = bus.publisher(f"bench/{stream}", schema)
    make: Callable[[int], Message] = (
        arm_state if stream == "arm" else (lambda t: cable_cloud(points, t))
    )
    msg = make(0)
    async with asyncio.timeout(15):
        while not pub.matched:
            await asyncio.sleep(0.01)
    await asyncio.sleep(0.2)
    rate = Rate(MonotonicClock(), hz)
    for _ in range(int(hz * seconds)):
        await rate.tick()
        _put_stamped(pub, msg)
    await asyncio.sleep(0.3)


def _put_stamped(pub: Publisher[Any], msg: Message) -> None:
    """What ``pub.put(msg)`` does, with ``header.stamp_ns`` set on the wire as ``put`` sets
    ``header.seq``: the clock is read as ``put`` starts (a message built for each put, by
    pydantic's ``model_copy``, would add its building to the hop)."""
    stamp_ns = time.monotonic_ns()
    body = encode_dict(msg)
    body["header"]["stamp_ns"] = stamp_ns
    body["header"]["seq"] = pub.seq
    pub.seq += 1
    pub.put_bytes(pack(body))


async def _publish_raw(bus: Bus, seconds: float) -> None:
    """The same ArmState bytes on the bare Zenoh session, stamp and sequence number in front."""
    wire = encode(arm_state())
    zpub = bus.session.declare_publisher(
        bus.key(RAW_KEY), congestion_control=zenoh.CongestionControl.DROP, express=True
    )
    try:
        async with asyncio.timeout(15):
            while not zpub.matching_status.matching:
                await asyncio.sleep(0.01)
        await asyncio.sleep(0.2)
        rate = Rate(MonotonicClock(), RAW_HZ)
        for seq in range(int(RAW_HZ * seconds)):
            await rate.tick()
            zpub.put(struct.pack("<QQ", time.monotonic_ns(), seq) + wire)
        await asyncio.sleep(0.3)
    finally:
        zpub.undeclare()


async def _peer(port: int, seconds: float, points: int) -> None:
    with Bus.open(loopback_config(connect_ports=[port]), robot="bench") as bus:
        await _publish_raw(bus, seconds)
        for stream in STREAMS:
            await _publish(bus, stream, seconds, points)


# -- this process -----------------------------------------------------------------------------


async def _receive(sub: Any, hz: float, expected: int, deadline: float) -> dict[str, Any]:
    """Until ``expected`` arrived, 1 s passed without any after the first, or the deadline."""
    lat: list[int] = []
    decoded: list[int] = []
    handover: list[int] = []
    seqs: set[int] = set()
    loop = asyncio.get_running_loop()
    try:
        async with asyncio.timeout_at(loop.time() + deadline - time.monotonic()) as cm:
            while len(seqs) < expected:
                msg = await sub.recv()
                now = time.monotonic_ns()
                lat.append(now - msg.header.stamp_ns)
                decoded.append(sub.arrived_ns - msg.header.stamp_ns)
                handover.append(now - sub.arrived_ns)
                seqs.add(msg.header.seq)
                cm.reschedule(min(loop.time() + 1.0, loop.time() + deadline - time.monotonic()))
    except TimeoutError:
        pass
    sub.close()
    return {
        "rate_hz": hz,
        "sent": expected,
        "received": len(seqs),
        "lost": expected - len(seqs),
        "missing_seq": sorted(set(range(expected)) - seqs)[:20],
        "queue_drops": sub.drops,
        "decode_errors": sub.errors,
        "latency_us": _stats_us(lat),
        "put_to_decoded_us": _stats_us(decoded),
        "handover_us": _stats_us(handover),
    }


class _RawReceiver:
    """Raw zenoh-python: the latency taken in Zenoh's callback, from the 16-byte stamp and
    sequence number; then the payload is decoded there and timed (decoding once every 10 ms in
    a Zenoh thread costs more than in a hot loop: caches and predictors are cold)."""

    def __init__(self, expected: int) -> None:
        self.expected = expected
        self.lat: list[int] = []
        self.decode_ns: list[int] = []
        self.seqs: set[int] = set()
        self.done = threading.Event()

    def on_sample(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        stamp, seq = struct.unpack_from("<QQ", data)
        self.lat.append(time.monotonic_ns() - stamp)
        self.seqs.add(seq)
        # after the latency is taken: what decoding costs here, once per message, cold
        t0 = time.perf_counter_ns()
        decode(data[16:], ArmState)
        self.decode_ns.append(time.perf_counter_ns() - t0)
        if len(self.seqs) >= self.expected:
            self.done.set()

    def result(self) -> dict[str, Any]:
        return {
            "rate_hz": RAW_HZ,
            "sent": self.expected,
            "received": len(self.seqs),
            "lost": self.expected - len(self.seqs),
            "latency_us": _stats_us(self.lat),
            "decode_in_callback_us": _stats_us(self.decode_ns),
        }


async def _receive_raw(raw: _RawReceiver, deadline: float) -> dict[str, Any]:
    """Until all raw samples came, 1 s passed without any after the first, or the deadline."""
    last, seen = time.monotonic(), 0
    while not raw.done.is_set() and time.monotonic() < deadline:
        await asyncio.sleep(0.05)
        if len(raw.seqs) != seen:
            last, seen = time.monotonic(), len(raw.seqs)
        elif seen and time.monotonic() - last > 1.0:
            break
    return raw.result()


async def measure_bus(seconds: float, points: int) -> dict[str, Any]:
    """Raw Zenoh, then both streams, one after the other, from a peer process; counts and
    latency [µs]."""
    cfg = loopback_config()
    port = int(cfg.listen[0].rsplit(":", 1)[1])
    with Bus.open(cfg, robot="bench") as bus:
        raw = _RawReceiver(int(RAW_HZ * seconds))
        zsub = bus.session.declare_subscriber(bus.key(RAW_KEY), raw.on_sample)
        subs = {s: bus.subscribe(f"bench/{s}", STREAMS[s][0], maxsize=64) for s in STREAMS}
        cmd = [sys.executable, "-m", "service.bench.bus", "peer", str(port), str(seconds)]
        progress(
            f"bench bus: raw Zenoh at {RAW_HZ:g} Hz, "
            f"{', '.join(f'{t.__name__} at {hz:g} Hz' for t, hz in STREAMS.values())}, "
            f"{seconds:g} s each"
        )
        peer = subprocess.Popen([*cmd, str(points)])
        try:
            deadline = time.monotonic() + 20.0 + (len(STREAMS) + 1) * (seconds + 1.0)
            raw_name = f"raw zenoh-python ArmState bytes@{RAW_HZ:g}Hz"
            results = {raw_name: await _receive_raw(raw, deadline)}
            zsub.undeclare()
            names = [f"{t.__name__}@{hz:g}Hz" for t, hz in STREAMS.values()]
            got = await asyncio.gather(
                *(
                    _receive(subs[s], hz, int(hz * seconds), deadline)
                    for s, (_, hz) in STREAMS.items()
                )
            )
            results.update(zip(names, got, strict=True))
            return results
        finally:
            try:
                peer.wait(timeout=5)
            except subprocess.TimeoutExpired:
                peer.kill()
                peer.wait()


def run(args: argparse.Namespace) -> int:
    if not 1.0 <= args.seconds <= 600:
        print(
            f"cableplug bench bus: --seconds must be in [1, 600], got {args.seconds}",
            file=sys.stderr,
        )
        return 2
    if not 1 <= args.points <= 5_000_000:
        print(
            f"cableplug bench bus: --points must be in [1, 5000000], got {args.points}",
            file=sys.stderr,
        )
        return 2
    stream_s = max(1.0, (args.seconds - 4.0) / 3)
    keep_large_blocks()  # as every process that opens a Bus does
    progress("bench bus: codec timings")
    codec = {
        "ArmState": time_codec(arm_state(), 0.6),
        f"CableCloud[{args.points}]": time_codec(cable_cloud(args.points), 1.2, max_n=2000),
    }
    bus = asyncio.run(measure_bus(stream_s, args.points))
    result = {
        "codec": codec,
        "bus": bus,
        "host": {"cpus": os.cpu_count(), "loadavg_1m": os.getloadavg()[0]},
        "stream_seconds": stream_s,
    }
    print_tables(result)
    write_json(args.json, result)
    return 0 if all(s["received"] > 0 for s in bus.values()) else 1


def print_tables(result: dict[str, Any]) -> None:
    rows = []
    for name, c in result["codec"].items():
        ops = ("encode_us", "decode_us", "unpack_us", "validate_us", "encode_decode_us")
        for op in (*ops, "encode_decode_cpu_us"):
            s = c[op]
            rows.append([f"{name} {op[:-3]}", c["bytes"], s["p50"], s["p99"], s["n"]])
    print(table(["codec", "bytes", "p50 µs", "p99 µs", "n"], rows))
    print()
    rows = []
    for name, s in result["bus"].items():
        lat = s["latency_us"]
        rows.append([name, s["sent"], s["received"], s["lost"], lat["p50"], lat["p99"], lat["max"]])
    print(
        table(
            [
                "bus (2 processes, tcp loopback)",
                "sent",
                "recv",
                "lost",
                "p50 µs",
                "p99 µs",
                "max µs",
            ],
            rows,
        )
    )
    print()
    print(table(["ArmState hop, step by step", "p50 µs", "p99 µs"], steps(result)))
    print(f"\nhost: {result['host']['cpus']} cpus, load average {result['host']['loadavg_1m']:.2f}")


def steps(result: dict[str, Any]) -> list[list[Any]]:
    """The ArmState hop split into its steps (codec figures, raw Zenoh, the bus's stamps)."""
    codec = result["codec"]["ArmState"]
    raw = next(v for k, v in result["bus"].items() if k.startswith("raw"))
    arm = result["bus"][f"ArmState@{STREAMS['arm'][1]:g}Hz"]
    rows = [
        ["encode (sender)", codec["encode_us"]],
        ["zenoh put -> callback (raw, same bytes)", raw["latency_us"]],
        ["unpack: msgpack + arrays (receiver)", codec["unpack_us"]],
        ["validate: compiled (receiver)", codec["validate_us"]],
        ["decode in Zenoh's callback at 100 Hz (receiver)", raw.get("decode_in_callback_us")],
        ["put -> decoded in the callback (bus)", arm.get("put_to_decoded_us")],
        ["hand-over: callback -> coroutine (bus)", arm.get("handover_us")],
        ["hop: put -> coroutine (bus)", arm["latency_us"]],
    ]
    return [[name, s["p50"], s["p99"]] for name, s in rows if s]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "bus", help="codec timings and bus latency between two processes (loopback TCP)"
    )
    p.add_argument("--seconds", type=float, default=10.0, help="total duration (default 10)")
    p.add_argument("--points", type=int, default=20_000, help="CableCloud points (default 20000)")
    add_json_arg(p)
    p.set_defaults(func=run)


if __name__ == "__main__" and len(sys.argv) == 5 and sys.argv[1] == "peer":
    asyncio.run(_peer(int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])))
