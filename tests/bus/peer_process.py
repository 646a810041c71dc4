"""A second process for the bus tests: ``python peer_process.py MODE PORT``.

It opens its own Bus (connected to the test's listener on 127.0.0.1:PORT, robot "test") after it
started, so the two sessions really are in two processes.

- ``pub``: publish probes (TaskStatus task_id 1000) on ``peer/status`` every 20 ms until the
  test queries ``peer/go``; then 20 TaskStatus (task_id 0..19) at 100 Hz, a raw non-msgpack
  payload, and TaskStatus task_id 99.
- ``serve``: answer ``peer/run`` (TaskRequest -> TaskResult with task_id = len(target_socket));
  the handler raises for target_socket "boom"; "quit" ends the process (after replying).
"""

from __future__ import annotations

import asyncio
import sys

from schemas.base import Header
from schemas.messages import Phase, TaskRequest, TaskResult, TaskStatus
from service.bus import Bus
from service.bus.loopback import loopback_config


async def publish(bus: Bus) -> None:
    # BLOCK: the test checks order and sequence numbers across processes; under DROP (the
    # default) Zenoh may drop a message when a loaded host delays its transmission queue
    pub = bus.publisher("peer/status", TaskStatus, block=True)
    go = asyncio.Event()

    async def start(req: TaskRequest | None) -> TaskResult:
        go.set()
        return TaskResult(header=Header(stamp_ns=0), task_id=0, success=True, final_phase="done")

    bus.queryable("peer/go", TaskRequest, start)
    async with asyncio.timeout(20):  # probes until the test has seen one and said go
        while not go.is_set():
            pub.put(status(1000))
            await asyncio.sleep(0.02)
    for i in range(20):
        pub.put(status(i))
        await asyncio.sleep(0.01)
    bus.session.put(bus.key("peer/status"), b"\xc1 not msgpack")
    await asyncio.sleep(0.01)
    pub.put(status(99))
    await asyncio.sleep(0.2)


def status(i: int) -> TaskStatus:
    return TaskStatus(header=Header(stamp_ns=i), task_id=i, phase=Phase.GRASP, running=True)


async def serve(bus: Bus) -> None:
    quit_ = asyncio.Event()

    async def handle(req: TaskRequest | None) -> TaskResult:
        if req is None:
            raise ValueError("a TaskRequest is required")
        if req.target_socket == "boom":
            raise RuntimeError("boom requested")
        if req.target_socket == "quit":
            asyncio.get_running_loop().call_later(0.2, quit_.set)
        return TaskResult(
            header=Header(stamp_ns=1),
            task_id=len(req.target_socket),
            success=True,
            final_phase=Phase.DONE,
        )

    bus.queryable("peer/run", TaskRequest, handle)
    bus.liveliness("peer")
    try:
        await asyncio.wait_for(quit_.wait(), 30.0)
    except TimeoutError:
        pass


async def main(mode: str, port: int) -> None:
    with Bus.open(loopback_config(connect_ports=[port]), robot="test") as bus:
        await (publish if mode == "pub" else serve)(bus)


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1], int(sys.argv[2])))
