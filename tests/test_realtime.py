"""service.realtime: the loop's thread under SCHED_FIFO, workers below it, everything undone."""

from __future__ import annotations

import asyncio
import os
import sys

import pytest

from service import realtime
from service.realtime import RealtimeConfig


def rt_allowed() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (AttributeError, OSError):
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def policy() -> tuple[int, int]:
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority


async def test_switch_interval_is_set_and_restored() -> None:
    before = sys.getswitchinterval()
    cfg = RealtimeConfig(switch_interval_s=0.0007)
    applied = realtime.apply(cfg, asyncio.get_running_loop(), realtime.prepare(cfg))
    assert sys.getswitchinterval() == pytest.approx(0.0007)
    realtime.restore(applied)
    assert sys.getswitchinterval() == before


@pytest.mark.skipif(not rt_allowed(), reason="no permission for real-time scheduling here")
async def test_loop_thread_fifo_workers_rr_below_and_restored() -> None:
    loop = asyncio.get_running_loop()
    before = policy()
    cfg = RealtimeConfig(priority=7, worker_priority=3)
    prepared = realtime.prepare(cfg)
    assert policy() == (os.SCHED_RR, 3)  # threads created now (the bus's) inherit this
    applied = realtime.apply(cfg, loop, prepared)
    try:
        assert policy() == (os.SCHED_FIFO, 7)
        worker = await asyncio.to_thread(policy)
        assert worker == (os.SCHED_RR, 3)
    finally:
        realtime.restore(applied)
    assert policy() == before


@pytest.mark.skipif(not rt_allowed(), reason="no permission for real-time scheduling here")
async def test_workers_never_reach_the_loops_priority() -> None:
    loop = asyncio.get_running_loop()
    cfg = RealtimeConfig(priority=2, worker_priority=50)
    applied = realtime.apply(cfg, loop, realtime.prepare(cfg))
    try:
        assert await asyncio.to_thread(policy) == (os.SCHED_RR, 1)
    finally:
        realtime.restore(applied)


async def test_priority_zero_changes_no_scheduling() -> None:
    before = policy()
    cfg = RealtimeConfig(priority=0, worker_priority=5)
    applied = realtime.apply(cfg, asyncio.get_running_loop(), realtime.prepare(cfg))
    assert policy() == before and await asyncio.to_thread(policy) == before
    realtime.restore(applied)
