"""A second process for the bus tests: ``python peer_process.py MODE PORT``.

It opens its own Bus (connected to the test's listener on 127.0.0.1:PORT, robot "test") after it
started, so the two sessions really are in two processes.

- ``pub``: wait until a subscriber matches ``peer/status``, publish 20 TaskStatus (task_id 0..19)
  at 100 Hz, then a raw non-msgpack payload on ``peer/status``, then TaskStatus task_id 99.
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
    pub = bus.publisher("peer/status", TaskStatus)
    for _ in range(1000):
        if pub.matched:
            break
        await asyncio.sleep(0.01)
    await asyncio.sleep(0.1)  # let the subscriber's declaration settle everywhere
    for i in range(20):
        pub.put(TaskStatus(header=Header(stamp_ns=i), task_id=i, phase=Phase.GRASP, running=True))
        await asyncio.sleep(0.01)
    bus.session.put(bus.key("peer/status"), b"\xc1 not msgpack")
    await asyncio.sleep(0.01)
    pub.put(TaskStatus(header=Header(stamp_ns=99), task_id=99, phase=Phase.DONE, running=False))
    await asyncio.sleep(0.2)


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
