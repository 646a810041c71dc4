"""The bus's contract, run against both transports: two Zenoh sessions in this process (over
loopback TCP) and two memory buses on one network. Bounded queues and drops, latest values and
wait_new, bad payloads counted and dropped, queries with replies, error replies and timeouts,
liveliness tokens and their loss, close. The memory bus is a fake only as long as it passes
the same tests as the real one."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator

import pytest
import zenoh

from schemas.base import Header
from schemas.messages import Phase, TaskRequest, TaskResult, TaskStatus
from service.bus import Bus, BusClosed, MemoryBus, MemoryNetwork, QueryError, subscription
from service.bus.loopback import free_port, loopback_config


@pytest.fixture(params=["zenoh", "memory"])
async def pair(request) -> AsyncIterator[tuple[Bus, Bus]]:
    """Two buses that see each other (two sessions), on the parametrised transport."""
    if request.param == "memory":
        net = MemoryNetwork()
        a, b = MemoryBus.open(robot="test", network=net), MemoryBus.open(robot="test", network=net)
    else:
        port = free_port()
        a = Bus.open(loopback_config(port), robot="test")
        b = Bus.open(loopback_config(connect_ports=[port]), robot="test")
    subscription._ratelog.reset()  # each transport's first bad payload is logged
    try:
        yield a, b
    finally:
        b.close()
        a.close()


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


async def served(bus: Bus, key: str, timeout_s: float = 5.0) -> None:
    """Until a queryable on ``key`` answers (Zenoh needs a moment to route a new one)."""
    async with asyncio.timeout(timeout_s):
        while True:
            try:
                await bus.query(key, None, TaskStatus, timeout_s=0.5)
                return
            except QueryError as e:
                if "no reply" not in e.reason:
                    return
            await asyncio.sleep(0.05)


async def test_messages_arrive_in_order_with_their_sequence(pair) -> None:
    a, b = pair
    pub = a.publisher("s", TaskStatus, block=True)
    assert not pub.matched  # nobody subscribes yet
    sub = b.subscribe("s", TaskStatus, maxsize=64)
    await linked(pub, sub)
    assert pub.matched
    for i in range(20):
        assert pub.put(status(i))
    got = [await asyncio.wait_for(sub.recv(), 5) for _ in range(20)]
    assert [m.task_id for m in got] == list(range(20))
    seqs = [m.header.seq for m in got]
    assert seqs == list(range(seqs[0], seqs[0] + 20))  # the publisher's counter, on the wire
    assert sub.arrived_ns is not None and sub.arrived_ns <= b.clock.now_ns()


async def test_bounded_queue_drops_the_oldest(pair) -> None:
    a, b = pair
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


async def test_malformed_payload_is_counted_logged_and_dropped(pair, caplog) -> None:
    a, b = pair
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


async def test_latest_value_and_wait_new(pair) -> None:
    a, b = pair
    latest = b.latest("s", TaskStatus)
    assert latest.get() is None and latest.received_ns is None and latest.age_ns() is None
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


async def test_query_is_answered_by_the_handler(pair) -> None:
    a, b = pair
    seen = []

    async def handler(req):
        seen.append(req)
        return TaskResult(
            header=Header(stamp_ns=1), task_id=7, success=True, final_phase=Phase.DONE
        )

    a.queryable("q", TaskRequest, handler)
    await served(b, "q")
    seen.clear()
    reply = await b.query(
        "q", TaskRequest(header=Header(stamp_ns=0), cable_profile="power"), TaskResult, timeout_s=5
    )
    assert reply.task_id == 7 and reply.success
    assert len(seen) == 1 and seen[0].target_socket == "target"
    assert await b.query("q", None, TaskResult, timeout_s=5) and seen[-1] is None


async def test_query_timeout_and_handler_errors(pair) -> None:
    a, b = pair

    async def bad_reply(req):
        return "not a message"

    async def raises(req):
        raise RuntimeError("arm not ready")

    served_bad = a.queryable("q", TaskRequest, bad_reply)
    a.queryable("r", TaskRequest, raises)
    await served(b, "q")
    await served(b, "r")
    with pytest.raises(QueryError) as err:
        await b.query(
            "q",
            TaskRequest(header=Header(stamp_ns=0), cable_profile="power"),
            TaskResult,
            timeout_s=5,
        )
    assert "not a Message" in err.value.reason
    with pytest.raises(QueryError) as err:
        await b.query("r", None, TaskResult, timeout_s=5)
    assert err.value.reason == "RuntimeError: arm not ready" and err.value.key.endswith("/r")
    with pytest.raises(QueryError) as err:  # a request of another schema: an error reply
        await b.query("q", status(1), TaskResult, timeout_s=5)
    assert err.value.reason.startswith("bad request: expected schema 'cableplug.TaskRequest'")
    assert served_bad.errors >= 2

    with pytest.raises(QueryError) as err:
        await b.query("nobody", None, TaskResult, timeout_s=0.2)
    assert "no reply within 0.2 s" in err.value.reason


async def test_a_slow_handler_times_out(pair) -> None:
    a, b = pair
    release = asyncio.Event()

    async def slow(req):
        await release.wait()
        return status(1)

    a.queryable("slow", TaskRequest, slow)
    await asyncio.sleep(0.2)
    with pytest.raises(QueryError, match="no reply within 0.3 s"):
        await b.query("slow", None, TaskStatus, timeout_s=0.3)
    release.set()


async def test_reply_of_the_wrong_schema_is_a_query_error(pair) -> None:
    a, b = pair

    async def handler(req):
        return status(1)

    a.queryable("q", TaskRequest, handler)
    await served(b, "q")
    with pytest.raises(QueryError) as err:
        await b.query("q", None, TaskResult, timeout_s=5)
    assert err.value.reason.startswith("bad reply: expected schema 'cableplug.TaskResult'")


async def test_liveliness_tokens_and_their_loss(pair) -> None:
    a, b = pair
    health = b.health()
    token = a.liveliness("perception")
    a.liveliness("control")
    assert await health.wait_alive("perception", 5.0) and await health.wait_alive("control", 5.0)
    assert health.alive == {"perception", "control"}
    token.undeclare()
    assert await health.wait_lost("perception", 5.0)
    assert health.alive == {"control"} and health.lost == 1
    late = b.health("control")  # declared after the token: sees it (history)
    assert await late.wait_alive("control", 5.0)
    a.close()  # the process's bus goes: every token it held is lost
    assert await health.wait_lost("control", 5.0) and health.alive == set()
    assert not await late.wait_alive("perception", 0.05)


async def test_a_loss_hook_runs_in_the_callback_before_the_loop_hears_of_it(pair) -> None:
    """``Health.on_lost_now``: called with the node's name in the transport's callback, while
    ``alive`` (the loop's view) still holds the node; a failing hook does not stop the others
    nor the loop's own handling."""
    a, b = pair
    health = b.health()
    seen: list[tuple[str, bool]] = []

    def broken(node: str) -> None:
        raise RuntimeError("a hook's bug")

    health.on_lost_now += [broken, lambda node: seen.append((node, node in health.alive))]
    token = a.liveliness("perception")
    assert await health.wait_alive("perception", 5.0)
    assert seen == []  # a token that appears is not a loss
    token.undeclare()
    assert await health.wait_lost("perception", 5.0)
    assert seen == [("perception", True)]


async def test_close_ends_iteration_and_puts(pair) -> None:
    bus, _ = pair
    sub = bus.subscribe("s", TaskStatus)
    pub = bus.publisher("s", TaskStatus)

    async def consume():
        return [m async for m in sub]

    consumer = asyncio.create_task(consume())
    await asyncio.sleep(0.05)
    bus.close()
    assert await asyncio.wait_for(consumer, 2) == []
    assert bus.session.is_closed() and bus.closed
    assert pub.put(status(1)) is False and pub.failures == 1
    with pytest.raises(BusClosed):
        await sub.recv()
    with pytest.raises(BusClosed):
        bus.publisher("t", TaskStatus)
    with pytest.raises(BusClosed):
        await bus.query("q", None, TaskResult)
    bus.close()  # idempotent


async def test_bad_keys_and_types_are_rejected(pair) -> None:
    bus, _ = pair
    with pytest.raises(ValueError, match="relative key"):
        bus.publisher("/abs", TaskStatus)
    with pytest.raises(ValueError, match="not a valid key"):
        bus.subscribe("a//b", TaskStatus)
    pub = bus.publisher("s", TaskStatus)
    with pytest.raises(TypeError, match="sends TaskStatus, got TaskRequest"):
        pub.put(TaskRequest(header=Header(stamp_ns=0), cable_profile="power"))
    with pytest.raises(ValueError, match="maxsize"):
        bus.subscribe("s", TaskStatus, maxsize=0)
    with pytest.raises(ValueError, match="timeout_s must be > 0"):
        await bus.query("q", None, TaskResult, timeout_s=0)
    with pytest.raises(TypeError, match="handler must be an async callable"):
        bus.queryable("q", TaskRequest, None)  # type: ignore[arg-type]


class _CountingPuts:
    """A Zenoh publisher that counts what is handed to it (the rest passes through)."""

    def __init__(self, zpub) -> None:
        self.zpub, self.puts = zpub, 0

    def put(self, *args, **kwargs) -> None:
        self.puts += 1
        self.zpub.put(*args, **kwargs)

    def __getattr__(self, name: str):
        return getattr(self.zpub, name)


async def test_a_tap_gets_the_bytes_this_bus_puts_once_and_nothing_else(pair) -> None:
    a, b = pair
    tapped: list[tuple[str, bytes]] = []
    tap = a.tap("s/**", lambda key, data: tapped.append((key, data)))
    elsewhere = a.tap("other/**", lambda key, data: tapped.append(("other", data)))
    wire: list[bytes] = []  # what the other session receives from a, as Zenoh gives it
    b.session.declare_subscriber(
        a.key("s/x"),
        lambda s: wire.append(s.payload.to_bytes()),
        allowed_origin=zenoh.Locality.REMOTE,  # not b's own puts
    )
    sub = b.subscribe("s/x", TaskStatus, maxsize=64)
    pa, pb = a.publisher("s/x", TaskStatus, block=True), b.publisher("s/x", TaskStatus)
    await linked(pa, sub)
    await asyncio.sleep(0.05)
    tapped.clear()
    wire.clear()
    for i in range(5):
        assert pa.put(status(i))
    pb.put(status(99))  # another session's publisher: not this bus's tap's
    await settle(lambda: sub.received == 6)
    await asyncio.sleep(0.05)
    assert [k for k, _ in tapped] == [a.key("s/x")] * 5
    assert [d for _, d in tapped] == wire  # the very bytes Zenoh carried, each once
    tap.close()
    elsewhere.close()
    pa.put(status(7))
    await settle(lambda: sub.received == 7)
    assert len(tapped) == 5


async def test_an_on_demand_publisher_uses_zenoh_only_for_other_sessions_that_subscribe(
    pair,
) -> None:
    a, b = pair
    pub = a.publisher("frames", TaskStatus, block=True, on_demand=True)  # counted: none dropped
    pub._zpub = counting = _CountingPuts(pub._zpub)
    tapped: list[bytes] = []
    a.tap("frames", lambda key, data: tapped.append(data))
    local = a.subscribe("frames", TaskStatus, maxsize=64)  # this bus's own subscriber
    for i in range(3):
        assert pub.put(status(i))
    await settle(lambda: local.received == 3)
    assert not pub.matched and counting.puts == 0  # nobody else wants them: Zenoh not used
    assert len(tapped) == 3 and [local.get_nowait().task_id for _ in range(3)] == [0, 1, 2]
    remote = b.subscribe("frames", TaskStatus, maxsize=64)
    await settle(lambda: pub.matched)
    await linked(pub, remote)
    local_before, tapped_before = local.received, len(tapped)
    for i in range(10, 15):
        assert pub.put(status(i))
    await settle(lambda: remote.received == 5 and local.received == local_before + 5)
    await asyncio.sleep(0.05)
    assert [remote.get_nowait().task_id for _ in range(5)] == list(range(10, 15))
    assert local.received == local_before + 5  # once each: by the tap, not by Zenoh too
    assert len(tapped) == tapped_before + 5
    assert counting.puts >= 5
    remote.close()
    await settle(lambda: not pub.matched)
    puts = counting.puts
    pub.put(status(20))
    assert counting.puts == puts
    await settle(lambda: local.received == local_before + 6)


async def test_a_cancelled_recv_leaves_the_other_waiting_recv_its_message(pair) -> None:
    a, b = pair
    pub = a.publisher("s", TaskStatus, block=True)
    sub = b.subscribe("s", TaskStatus, maxsize=8)
    await linked(pub, sub)
    first = asyncio.ensure_future(sub.recv())
    second = asyncio.ensure_future(sub.recv())
    await asyncio.sleep(0.02)  # both wait
    first.cancel()
    pub.put(status(7))
    got = await asyncio.wait_for(second, 5)
    assert got.task_id == 7 and first.cancelled()
    pub.put(status(8))  # and the next recv still gets the next one
    assert (await asyncio.wait_for(sub.recv(), 5)).task_id == 8
