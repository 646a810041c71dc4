"""service.realtime: the loop's thread under SCHED_FIFO, the other threads at normal
scheduling with the workers' nice value, everything undone at the end."""

from __future__ import annotations

import asyncio
import os
import sys
import threading

import pytest

from service import realtime
from service.realtime import RealtimeConfig


def rt_allowed() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        nice = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice - 1)
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
    except (AttributeError, OSError):
        return False
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def scheduling() -> tuple[int, int, int]:
    """This thread's policy, real-time priority and nice value."""
    nice = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, nice


async def test_switch_interval_is_set_and_restored() -> None:
    before = sys.getswitchinterval()
    cfg = RealtimeConfig(switch_interval_s=0.0007)
    applied = realtime.apply(cfg, asyncio.get_running_loop(), realtime.prepare(cfg))
    assert sys.getswitchinterval() == pytest.approx(0.0007)
    realtime.restore(applied)
    assert sys.getswitchinterval() == before


@pytest.mark.skipif(not rt_allowed(), reason="no permission for real-time scheduling here")
async def test_loop_thread_fifo_other_threads_normal_at_worker_nice_then_restored() -> None:
    loop = asyncio.get_running_loop()
    before = scheduling()
    cfg = RealtimeConfig(priority=7, worker_nice=before[2] - 3)
    prepared = realtime.prepare(cfg)
    born: list[tuple[int, int, int]] = []
    t = threading.Thread(target=lambda: born.append(scheduling()))  # a thread the bus creates
    t.start()
    t.join()
    applied = realtime.apply(cfg, loop, prepared)
    try:
        assert scheduling()[:2] == (os.SCHED_FIFO, 7)
        assert await asyncio.to_thread(scheduling) == (os.SCHED_OTHER, 0, before[2] - 3)
        assert born == [(os.SCHED_OTHER, 0, before[2] - 3)]
    finally:
        realtime.restore(applied)
    assert scheduling() == before


async def test_priority_zero_changes_no_scheduling() -> None:
    before = scheduling()
    cfg = RealtimeConfig(priority=0, worker_nice=5)
    applied = realtime.apply(cfg, asyncio.get_running_loop(), realtime.prepare(cfg))
    assert scheduling() == before and await asyncio.to_thread(scheduling) == before
    realtime.restore(applied)


@pytest.mark.skipif(not rt_allowed(), reason="no permission for real-time scheduling here")
async def test_worker_priority_puts_the_other_threads_under_rr_below_the_loop() -> None:
    loop = asyncio.get_running_loop()
    before = scheduling()
    cfg = RealtimeConfig(priority=6, worker_priority=2)
    applied = realtime.apply(cfg, loop, realtime.prepare(cfg))
    try:
        assert scheduling()[:2] == (os.SCHED_FIFO, 6)
        assert (await asyncio.to_thread(scheduling))[:2] == (os.SCHED_RR, 2)
    finally:
        realtime.restore(applied)
    assert scheduling() == before


def test_workers_must_stay_below_the_loop() -> None:
    with pytest.raises(ValueError, match="must be below priority"):
        RealtimeConfig(priority=3, worker_priority=3)


def _on_a_thread(fn) -> tuple[int, int, int]:
    """The scheduling a new thread has after calling ``fn`` on itself."""
    out: list[tuple[int, int, int]] = []

    def body() -> None:
        fn()
        out.append(scheduling())

    t = threading.Thread(target=body)
    t.start()
    t.join()
    return out[0]


@pytest.mark.skipif(not rt_allowed(), reason="no permission for real-time scheduling here")
def test_the_simulated_world_runs_just_below_the_loop_above_the_workers() -> None:
    cfg = RealtimeConfig(priority=6, worker_priority=2)
    assert _on_a_thread(lambda: realtime.world_scheduling(cfg))[:2] == (os.SCHED_FIFO, 5)
    # no room between the loop and the workers, or no priority at all: left as it was
    normal = _on_a_thread(lambda: None)
    tight = RealtimeConfig(priority=3, worker_priority=2)
    assert _on_a_thread(lambda: realtime.world_scheduling(tight)) == normal
    assert _on_a_thread(lambda: realtime.world_scheduling(RealtimeConfig())) == normal


async def test_freeze_heap_moves_the_start_up_objects_out_of_the_collectors_reach() -> None:
    import gc

    cfg = RealtimeConfig()
    assert cfg.freeze_gc  # the default
    applied = realtime.apply(cfg, asyncio.get_running_loop(), realtime.prepare(cfg))
    kept = [[k] for k in range(10)]  # containers alive at "start-up": tracked by the collector
    assert any(o is kept[0] for o in gc.get_objects())
    realtime.freeze_heap(cfg, applied)
    try:
        assert gc.get_freeze_count() >= len(kept)
        assert not any(o is kept[0] for o in gc.get_objects())  # no collection walks it
        later = [0]
        assert any(o is later for o in gc.get_objects())  # what comes after still is
    finally:
        realtime.restore(applied)
    assert gc.get_freeze_count() == 0  # restored: the process's later life is collected again
    assert any(o is kept[0] for o in gc.get_objects())
    off = RealtimeConfig(freeze_gc=False)
    applied = realtime.apply(off, asyncio.get_running_loop(), realtime.prepare(off))
    realtime.freeze_heap(off, applied)
    assert gc.get_freeze_count() == 0
    realtime.restore(applied)
