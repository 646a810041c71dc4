"""Loopback bus configurations for tests, benchmarks and single-host runs: explicit
``tcp/127.0.0.1`` endpoints, multicast scouting off, so nothing leaves the machine."""

from __future__ import annotations

import socket
from collections.abc import Iterable

from service.bus.config import BusConfig


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (Zenoh cannot report port 0 back)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def endpoint(port: int) -> str:
    """The Zenoh endpoint of a loopback TCP port."""
    return f"tcp/127.0.0.1:{port}"


def loopback_config(listen_port: int | None = None, connect_ports: Iterable[int] = ()) -> BusConfig:
    """A peer that listens on ``listen_port`` (a free one if None) and connects to others."""
    port = free_port() if listen_port is None else listen_port
    return BusConfig(
        mode="peer",
        listen=[endpoint(port)],
        connect=[endpoint(p) for p in connect_ports],
        multicast_scouting=False,
    )
