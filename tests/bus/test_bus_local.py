"""Bus behaviour between two sessions in one process: bounded queues, latest values, bad
payloads, queries, close."""

from __future__ import annotations

import asyncio
import logging

import pytest

from schemas.base import Header
from schemas.messages import Phase, TaskRequest, TaskResult, TaskStatus
from service.bus import Bus, BusClosed, BusConfigError, QueryError
from service.config import BusConfig


def status(i: int) -> TaskStatus:
    return TaskStatus(header=Header(stamp_ns=i), task_id=i, phase=Phase.GRASP, running=True)


async def linked(pub, sub, timeout_s: float = 5.0) -> None:
    """Until a probe from ``pub`` reaches ``sub`` (Zenoh can lose the first samples after a
    declaration even when ``matched`` is already True), then empty the queue and counters."""
    async with asyncio.timeout(timeout_s):
        while sub.received == 0:
            pub.put(status(1000))
            await asyncio.sleep(0.02)
    await asyncio.sleep(0.05)
    while sub.get_nowait() is not None:
        pass
    sub.received = sub.drops = 0


async def settle(cond, timeout_s: float = 5.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not cond():
            await asyncio.sleep(0.01)


async def test_bounded_queue_drops_the_oldest(bus_pair) -> None:
    a, b = bus_pair
    sub = b.subscribe("s", TaskStatus, maxsize=3)
    # BLOCK: this test is about our queue, not about Zenoh dropping a burst on a loaded machine
    pub = a.publisher("s", TaskStatus, block=True)
    await linked(pub, sub)
    for i in range(10):
        assert pub.put(status(i))
    await settle(lambda: sub.received == 10)
    assert sub.drops == 7
    assert [(await sub.recv()).task_id for _ in range(3)] == [7, 8, 9]
    assert sub.pending() == 0


async def test_malformed_payload_is_counted_logged_and_dropped(bus_pair, caplog) -> None:
    a, b = bus_pair
    sub = b.subscribe("s", TaskStatus)
    latest = b.latest("s", TaskStatus)
    pub = a.publisher("s", TaskStatus)
    await linked(pub, sub)
    await settle(lambda: latest.received > 0)
    latest.received = 0
    caplog.set_level(logging.WARNING, logger="cableplug.bus")
    for _ in range(3):
        a.session.put(a.key("s"), b"\x92\x01\x02")  # valid msgpack, not a message
    a.session.put(a.key("s"), b"\xc1")  # not msgpack
    pub.put(status(5))
    msg = await asyncio.wait_for(sub.recv(), 5)
    assert msg.task_id == 5
    await settle(lambda: latest.received == 1)
    assert sub.errors == 4 and latest.errors == 4
    assert latest.get().task_id == 5
    warnings = [r.getMessage() for r in caplog.records if "bad payload" in r.getMessage()]
    # rate limited per key (first one only within 5 s), naming the key and the reason
    assert len(warnings) == 1
    assert "cableplug/test/s" in warnings[0] and "expected a msgpack map" in warnings[0]


async def test_latest_value_and_wait_new(bus_pair) -> None:
    a, b = bus_pair
    latest = b.latest("s", TaskStatus)
    assert latest.get() is None and latest.received_ns is None
    assert await latest.wait_new(0.05) is None  # timeout: nothing came
    pub = a.publisher("s", TaskStatus)
    probe = b.subscribe("s", TaskStatus)
    await linked(pub, probe)
    await settle(lambda: latest.received > 0)
    before = b.clock.now_ns()
    waiter = asyncio.create_task(latest.wait_new(5.0))
    await asyncio.sleep(0.01)
    pub.put(status(1))
    got = await waiter
    assert got is not None and got.task_id == 1
    assert before <= latest.received_ns <= b.clock.now_ns()
    pub.put(status(2))
    await settle(lambda: latest.get().task_id == 2)


async def test_query_timeout_and_handler_errors(bus_pair) -> None:
    a, b = bus_pair

    async def bad_reply(req):
        return "not a message"

    a.queryable("q", TaskRequest, bad_reply)
    await asyncio.sleep(0.2)
    with pytest.raises(QueryError) as err:
        await b.query(
            "q",
            TaskRequest(header=Header(stamp_ns=0), cable_profile="power"),
            TaskResult,
            timeout_s=5,
        )
    assert "not a Message" in err.value.reason

    with pytest.raises(QueryError) as err:
        await b.query("nobody", None, TaskResult, timeout_s=0.2)
    assert "no reply within 0.2 s" in err.value.reason


async def test_reply_of_the_wrong_schema_is_a_query_error(bus_pair) -> None:
    a, b = bus_pair

    async def handler(req):
        return status(1)

    a.queryable("q", TaskRequest, handler)
    await asyncio.sleep(0.2)
    with pytest.raises(QueryError) as err:
        await b.query("q", None, TaskResult, timeout_s=5)
    assert err.value.reason.startswith("bad reply: expected schema 'cableplug.TaskResult'")


async def test_close_ends_iteration_and_puts(loopback_config) -> None:
    bus = Bus.open(loopback_config(), robot="test")
    sub = bus.subscribe("s", TaskStatus)
    pub = bus.publisher("s", TaskStatus)

    async def consume():
        return [m async for m in sub]

    consumer = asyncio.create_task(consume())
    await asyncio.sleep(0.05)
    bus.close()
    assert await asyncio.wait_for(consumer, 2) == []
    assert bus.session.is_closed()
    assert pub.put(status(1)) is False and pub.failures == 1
    with pytest.raises(BusClosed):
        await sub.recv()
    with pytest.raises(BusClosed):
        bus.publisher("t", TaskStatus)
    bus.close()  # idempotent


async def test_bad_keys_and_types_are_rejected(bus) -> None:
    with pytest.raises(ValueError, match="relative key"):
        bus.publisher("/abs", TaskStatus)
    with pytest.raises(ValueError, match="not a valid key"):
        bus.subscribe("a//b", TaskStatus)
    pub = bus.publisher("s", TaskStatus)
    with pytest.raises(TypeError, match="sends TaskStatus, got TaskRequest"):
        pub.put(TaskRequest(header=Header(stamp_ns=0), cable_profile="power"))
    with pytest.raises(ValueError, match="maxsize"):
        bus.subscribe("s", TaskStatus, maxsize=0)


def test_missing_zenoh_config_file_is_named(tmp_path) -> None:
    with pytest.raises(BusConfigError, match="no such file"):
        Bus.open(BusConfig(zenoh_config=str(tmp_path / "nope.json5")))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: 'peer', ")
    with pytest.raises(BusConfigError, match="bad.json5"):
        Bus.open(BusConfig(zenoh_config=str(bad)))


def test_a_listener_already_in_use_is_a_config_error(loopback_config) -> None:
    cfg = loopback_config()
    first = Bus.open(cfg)
    try:
        with pytest.raises(BusConfigError, match="cannot open the Zenoh session.*in use"):
            Bus.open(cfg)
    finally:
        first.close()
