"""The memory bus as configured: ``[bus] backend = "memory"`` opens one, buses of the process
meet on its shared network, separate networks do not see each other."""

from __future__ import annotations

import asyncio

import pytest
from pydantic import ValidationError

from schemas.base import Header
from schemas.messages import Phase, TaskStatus
from service.bus import Bus, MemoryBus, MemoryNetwork
from service.bus.config import BusConfig


def status(i: int) -> TaskStatus:
    return TaskStatus(header=Header(stamp_ns=i), task_id=i, phase=Phase.IDLE, running=False)


async def test_backend_memory_opens_a_memory_bus_on_the_shared_network() -> None:
    with Bus.open(BusConfig(backend="memory"), robot="m") as a, MemoryBus.open(robot="m") as b:
        assert isinstance(a, MemoryBus) and a.session.network is MemoryNetwork.shared()
        sub = b.subscribe("s", TaskStatus)
        a.publisher("s", TaskStatus).put(status(3))
        assert (await asyncio.wait_for(sub.recv(), 1)).task_id == 3


async def test_networks_are_apart_and_robots_are_apart() -> None:
    n1, n2 = MemoryNetwork(), MemoryNetwork()
    with (
        MemoryBus.open(robot="m", network=n1) as a,
        MemoryBus.open(robot="m", network=n2) as b,
        MemoryBus.open(robot="other", network=n1) as c,
    ):
        sub_b, sub_c = b.subscribe("s", TaskStatus), c.subscribe("s", TaskStatus)
        pub = a.publisher("s", TaskStatus)
        assert not pub.matched
        pub.put(status(1))
        await asyncio.sleep(0.01)
        assert sub_b.received == 0 and sub_c.received == 0


def test_an_unknown_backend_is_a_config_error() -> None:
    with pytest.raises(ValidationError, match="backend"):
        BusConfig(backend="carrier-pigeon")
