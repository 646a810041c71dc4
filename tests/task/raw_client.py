"""A raw Zenoh client of a running service, in its own process, written without the project's
code (zenoh + msgpack + numpy only): what any third-party client would see.

    python raw_client.py empty-run PORT ROBOT
        sends an EMPTY `task/run` query, prints one JSON line {"errors": [...], "oks": n}, then
        watches the service for WATCH_S seconds and prints {"goal_ids": [...], "running": bool}:
        the goal ids on `arm/state` (0 = no goal since the start) and whether `task/status`
        ever said a task runs.
    python raw_client.py watch PORT ROBOT
        prints one JSON line per `arm/state`: {"v": max |velocity|, "c": max |command|,
        "goal": goal_id} until killed.
"""

from __future__ import annotations

import json
import struct
import sys
import threading
import time

import msgpack
import numpy as np
import zenoh

WATCH_S = 2.0


def _array(code: int, data: bytes) -> object:
    """The wire's numpy ExtType: u8 len(dtype) | dtype | u8 ndim | ndim x u64 shape | bytes."""
    if code != 42:
        return msgpack.ExtType(code, data)
    n = data[0]
    dtype = data[1 : 1 + n].decode()
    ndim = data[1 + n]
    shape = struct.unpack_from(f"<{ndim}Q", data, 2 + n)
    return np.frombuffer(data[2 + n + 8 * ndim :], dtype=dtype).reshape(shape)


def _decode(sample: zenoh.Sample) -> dict:
    return msgpack.unpackb(sample.payload.to_bytes(), ext_hook=_array, raw=False)


def _session(port: int) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def empty_run(s: zenoh.Session, robot: str) -> None:
    prefix = f"cableplug/{robot}"
    goal_ids: set[int] = set()
    running = [False]
    lock = threading.Lock()

    def on_arm(sample: zenoh.Sample) -> None:
        with lock:
            goal_ids.add(int(_decode(sample)["goal_id"]))

    def on_status(sample: zenoh.Sample) -> None:
        running[0] = running[0] or bool(_decode(sample)["running"])

    subs = [
        s.declare_subscriber(f"{prefix}/arm/state", on_arm),
        s.declare_subscriber(f"{prefix}/task/status", on_status),
    ]
    time.sleep(0.5)  # let the link come up
    errors, oks = [], 0
    for reply in s.get(f"{prefix}/task/run", timeout=10.0):  # no payload at all
        if reply.ok is not None:
            oks += 1
        else:
            errors.append(reply.err.payload.to_bytes().decode("utf-8", "replace"))
    print(json.dumps({"errors": errors, "oks": oks}), flush=True)
    time.sleep(WATCH_S)
    with lock:
        ids = sorted(goal_ids)
    print(json.dumps({"goal_ids": ids, "running": running[0]}), flush=True)
    for sub in subs:
        sub.undeclare()


def watch(s: zenoh.Session, robot: str) -> None:
    def on_arm(sample: zenoh.Sample) -> None:
        m = _decode(sample)
        v = float(np.max(np.abs(m["velocity_radps"])))
        c = float(np.max(np.abs(m["command_radps"])))
        print(json.dumps({"v": v, "c": c, "goal": int(m["goal_id"])}), flush=True)

    s.declare_subscriber(f"cableplug/{robot}/arm/state", on_arm)
    while True:
        time.sleep(1.0)


def main() -> None:
    mode, port, robot = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    s = _session(port)
    try:
        {"empty-run": empty_run, "watch": watch}[mode](s, robot)
    finally:
        s.close()


if __name__ == "__main__":
    main()
