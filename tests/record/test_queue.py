"""The writer's queue: bounded by bytes, never blocking a put, drained after close."""

from __future__ import annotations

import threading

from service.record.queue import ByteQueue


def test_a_message_that_does_not_fit_is_refused_and_the_rest_kept_in_order() -> None:
    q = ByteQueue(max_bytes=10)
    assert q.put("a", 4) and q.put("b", 6)
    assert not q.put("c", 1)  # 11 > 10
    assert q.bytes == 10 and len(q) == 2
    assert q.get(0.0) == "a" and q.put("c", 4)
    assert [q.get(0.0), q.get(0.0), q.get(0.0)] == ["b", "c", None]


def test_close_refuses_puts_and_lets_the_reader_drain_then_stop() -> None:
    q = ByteQueue(max_bytes=100)
    q.put(1, 1)
    q.close()
    assert not q.put(2, 1)
    assert q.get(1.0) == 1 and q.get(1.0) is None and q.closed


def test_a_waiting_reader_wakes_on_a_put_from_another_thread() -> None:
    q = ByteQueue(max_bytes=100)
    got = []
    t = threading.Thread(target=lambda: got.append(q.get(30.0)))
    t.start()
    q.put("x", 1)
    t.join(30.0)
    assert got == ["x"]


def test_get_all_takes_everything_in_order_and_frees_its_bytes() -> None:
    q = ByteQueue(max_bytes=10)
    for i in range(5):
        assert q.put(i, 2)
    assert not q.put(5, 1)  # full
    assert q.get_all(0.0) == [0, 1, 2, 3, 4]
    assert q.bytes == 0 and len(q) == 0 and q.get_all(0.0) == []
    assert q.put(6, 10)


def test_get_all_returns_at_once_when_closed_with_what_is_left() -> None:
    q = ByteQueue(max_bytes=100)
    q.put("a", 1)
    got = []
    q.close()
    t = threading.Thread(target=lambda: got.append(q.get_all(3600.0)))  # would wait an hour
    t.start()
    t.join(30.0)
    assert got == [["a"]] and q.get_all(3600.0) == []


def test_a_waiting_get_all_wakes_on_close_from_another_thread() -> None:
    q = ByteQueue(max_bytes=100)
    got = []
    t = threading.Thread(target=lambda: got.append(q.get_all(3600.0)))
    t.start()
    q.put("x", 1)
    q.close()
    t.join(30.0)
    assert got == [["x"]]
