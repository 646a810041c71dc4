"""Pub/sub and queries between two sessions in separate processes over loopback TCP."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from schemas.base import Header
from schemas.messages import TaskRequest, TaskResult, TaskStatus
from service.bus import Bus, QueryError

PEER = Path(__file__).with_name("peer_process.py")


def spawn(mode: str, port: int) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, str(PEER), mode, str(port)], stderr=subprocess.PIPE)


@pytest.fixture
def reap() -> Iterator[list[subprocess.Popen[bytes]]]:
    procs: list[subprocess.Popen[bytes]] = []
    yield procs
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=10)


def request(target: str) -> TaskRequest:
    return TaskRequest(header=Header(stamp_ns=0), target_socket=target, cable_profile="power")


async def test_pubsub_from_another_process(bus: Bus, reap: list) -> None:
    sub = bus.subscribe("peer/status", TaskStatus, maxsize=256)
    reap.append(spawn("pub", bus.listen_port))
    got, go = [], None
    async with asyncio.timeout(20):
        async for msg in sub:
            if msg.task_id == 1000:  # the peer's probe: the link works, tell it to start
                if go is None:
                    go = asyncio.create_task(
                        bus.query("peer/go", request("go"), TaskResult, timeout_s=5)
                    )
                continue
            got.append(msg)
            if msg.task_id == 99:
                break
    await go
    # every message in order, seq from the peer's publisher counter without a gap, the bad
    # payload (not from the publisher) dropped and counted
    assert [m.task_id for m in got] == [*range(20), 99]
    seqs = [m.header.seq for m in got]
    assert seqs == list(range(seqs[0], seqs[0] + 21))
    assert sub.errors == 1
    assert sub.drops == 0
    assert await asyncio.to_thread(reap[0].wait, 10) == 0


async def wait_for_service(bus: Bus, key: str, timeout_s: float = 15.0) -> TaskResult:
    """Query until the other process's queryable is reachable."""
    async with asyncio.timeout(timeout_s):
        while True:
            try:
                return await bus.query(key, request("ab"), TaskResult, timeout_s=0.5)
            except QueryError as e:
                if "no reply" not in e.reason:
                    raise
                await asyncio.sleep(0.05)


async def test_query_another_process_and_survive_a_failing_handler(bus: Bus, reap: list) -> None:
    reap.append(spawn("serve", bus.listen_port))
    first = await wait_for_service(bus, "peer/run")
    assert first.task_id == 2 and first.success

    with pytest.raises(QueryError) as err:
        await bus.query("peer/run", request("boom"), TaskResult, timeout_s=5)
    assert err.value.key == "cableplug/test/peer/run"
    assert "RuntimeError: boom requested" in err.value.reason

    # the service lives and answers the next query
    again = await bus.query("peer/run", request("abcde"), TaskResult, timeout_s=5)
    assert again.task_id == 5

    # a request the service cannot decode: an error reply naming the problem
    wrong = TaskStatus(header=Header(stamp_ns=0), task_id=1, phase="idle", running=False)
    with pytest.raises(QueryError) as err:
        await bus.query("peer/run", wrong, TaskResult, timeout_s=5)
    assert "bad request" in err.value.reason and "cableplug.TaskRequest" in err.value.reason

    # the liveliness token of the peer is visible
    tokens = await asyncio.to_thread(
        lambda: list(bus.session.liveliness().get(bus.key("health/*"), timeout=2.0))
    )
    assert [str(r.ok.key_expr) for r in tokens if r.ok] == ["cableplug/test/health/peer"]

    await bus.query("peer/run", request("quit"), TaskResult, timeout_s=5)
    assert await asyncio.to_thread(reap[0].wait, 10) == 0
    # it closed its bus on the way out: the token is gone
    tokens = await asyncio.to_thread(
        lambda: list(bus.session.liveliness().get(bus.key("health/*"), timeout=1.0))
    )
    assert [r for r in tokens if r.ok] == []
