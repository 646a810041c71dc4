"""Shared fixtures: free loopback ports, loopback bus configurations, buses that always close
(Zenoh: ``bus``, ``bus_pair``; in memory, for tests of what runs on the bus: ``memory_bus``,
``memory_network``)."""

from __future__ import annotations

import sys
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import pytest

from service.bus import Bus, MemoryBus, MemoryNetwork
from service.bus.config import BusConfig
from service.bus.loopback import free_port as _free_port
from service.bus.loopback import loopback_config as _loopback_config
from service.clock import MonotonicClock

# Test folders hold helper modules next to their tests (``from control_harness import ...``);
# with --import-mode=importlib (pyproject) pytest does not put them on sys.path itself.
for _folder in sorted(p for p in Path(__file__).parent.rglob("*") if p.is_dir()):
    if _folder.name != "__pycache__" and str(_folder) not in sys.path:
        sys.path.append(str(_folder))


@pytest.fixture
def free_port() -> Callable[[], int]:
    """Call it for a TCP port on 127.0.0.1 that is free now."""
    return _free_port


@pytest.fixture
def loopback_config() -> Callable[..., BusConfig]:
    """``loopback_config(listen_port=None, connect_ports=())`` -> a loopback peer BusConfig."""
    return _loopback_config


@pytest.fixture
async def bus() -> AsyncIterator[Bus]:
    """A bus listening on a free loopback port (``bus.listen_port``), closed after the test."""
    port = _free_port()
    b = Bus.open(_loopback_config(port), robot="test", clock=MonotonicClock())
    b.listen_port = port  # type: ignore[attr-defined]
    try:
        yield b
    finally:
        b.close()


@pytest.fixture
async def bus_pair() -> AsyncIterator[tuple[Bus, Bus]]:
    """Two buses (two sessions) in this process, the second connected to the first."""
    port = _free_port()
    a = Bus.open(_loopback_config(port), robot="test")
    try:
        b = Bus.open(_loopback_config(connect_ports=[port]), robot="test")
    except BaseException:
        a.close()
        raise
    try:
        yield a, b
    finally:
        b.close()
        a.close()


@pytest.fixture
def memory_network() -> MemoryNetwork:
    """A memory network of this test alone (``MemoryBus.open(network=memory_network)``)."""
    return MemoryNetwork()


@pytest.fixture
async def memory_bus(memory_network: MemoryNetwork) -> AsyncIterator[Bus]:
    """A memory bus (the Bus over an in-process transport) on this test's network."""
    b = MemoryBus.open(robot="test", clock=MonotonicClock(), network=memory_network)
    try:
        yield b
    finally:
        b.close()
