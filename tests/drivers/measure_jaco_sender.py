"""Measure JacoArm's 100 Hz sender against the SDK stub: period median / p99, read_state latency.

    .venv/bin/python tests/drivers/measure_jaco_sender.py [seconds] [rt_priority]

Not a test (not collected): a measurement on whatever machine runs it. It builds the stub of
tests/drivers/kinova_stub.c with gcc, runs a 100 Hz read/command loop for ``seconds`` and reads
the stub's call log (CLOCK_MONOTONIC stamps of every SendAdvanceTrajectory).
"""

from __future__ import annotations

import asyncio
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from test_jaco import STUB_C, Stub  # noqa: E402

from drivers.config import JacoConfig  # noqa: E402
from drivers.jaco import JacoArm  # noqa: E402
from service.clock import MonotonicClock  # noqa: E402


async def measure(stub: Stub, seconds: float, rt_priority: int) -> None:
    cfg = JacoConfig(sdk_lib=str(stub.path), rt_priority=rt_priority)
    reads_ns = []
    async with JacoArm(cfg, MonotonicClock()) as arm:
        t0 = time.monotonic_ns()
        while time.monotonic_ns() - t0 < seconds * 1e9:
            a = time.monotonic_ns()
            await arm.read_state()
            reads_ns.append(time.monotonic_ns() - a)
            await arm.send_velocity(np.full(6, 0.05))
            await asyncio.sleep(0.01)
        stats = arm.sender.stats
    sends = np.array([r.t_ns for r in stub.sends() if r.t_ns > t0])
    iv_ms, rd_ms = np.diff(sends) / 1e6, np.array(reads_ns) / 1e6
    print(
        f"sender period: n={len(iv_ms)} median={np.median(iv_ms):.3f} ms "
        f"p99={np.percentile(iv_ms, 99):.3f} ms max={iv_ms.max():.3f} ms; "
        f"overruns={stats.overruns} stale_zeros={stats.stale_zeros} errors={stats.errors}"
    )
    print(f"read_state: median={np.median(rd_ms):.3f} ms p99={np.percentile(rd_ms, 99):.3f} ms")


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 5.0
    rt_priority = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    out = Path(tempfile.mkdtemp()) / "USBCommandLayerUbuntu.so"
    subprocess.run(
        ["gcc", "-shared", "-fPIC", "-O1", "-o", str(out), str(STUB_C), "-lpthread"], check=True
    )
    stub = Stub(out)
    stub.reset()
    asyncio.run(measure(stub, seconds, rt_priority))


if __name__ == "__main__":
    main()
