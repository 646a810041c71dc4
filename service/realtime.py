"""Scheduling of the service's threads, so that the 100 Hz loop keeps its rate on a busy host.

The control loop runs on the event loop's thread, beside coroutines whose heavy work runs in
worker threads (``asyncio.to_thread``: rendering, perception, the fit) and other processes.
Two things delay it:

- the CPU: other runnable threads and processes get the cores first. With ``priority`` > 0 the
  event loop's thread runs under SCHED_FIFO at that priority, ahead of every normal thread;
  the worker threads are kept at normal scheduling (threads inherit their creator's policy,
  so the loop's default executor resets its threads to SCHED_OTHER), so only the loop's own
  short periods run at a real-time priority. Needs CAP_SYS_NICE or an RLIMIT_RTPRIO (systemd's
  ``LimitRTPRIO=``); when refused, a warning and normal scheduling.
- the GIL: each time the loop's thread gives it up (a numpy or SDK call, a wait), a CPU-bound
  worker may keep it for up to the switch interval (5 ms by default in CPython) before the loop
  thread's request is granted; a period makes many such hand-overs. ``switch_interval_s`` sets
  the interval (``sys.setswitchinterval``) for the whole process.

:func:`prepare` is called first thing at start-up: the threads the bus (Zenoh's runtime, whose
callbacks decode messages under the GIL) and the drivers create from then on inherit the
workers' scheduling, so a normal process cannot preempt one of them while it holds the GIL the
loop waits for. :func:`apply` then raises the loop's own thread, :func:`restore` undoes both at
shutdown.
"""

from __future__ import annotations

import asyncio
import logging
import os
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from pydantic import Field

from service.config_base import Section

log = logging.getLogger("cableplug.realtime")


class RealtimeConfig(Section):
    """`[realtime]`: priority: SCHED_FIFO priority of the event loop's thread (the 100 Hz
    control loop), 1-99, 0 = normal scheduling. switch_interval_s: CPython's GIL switch
    interval for the process (``sys.setswitchinterval``); None leaves CPython's 5 ms.
    worker_priority: SCHED_RR priority of the default executor's threads (perception,
    modelling, drivers' calls), below ``priority``; 0 = normal scheduling.
    workers: threads of the loop's default executor."""

    priority: int = Field(default=0, ge=0, le=99)
    worker_priority: int = Field(default=0, ge=0, le=99)
    switch_interval_s: float | None = Field(default=0.0005, gt=0.0, le=0.1)
    workers: int = Field(default=6, ge=2, le=32)


@dataclass
class Applied:
    """What :func:`apply` changed, for :func:`restore`."""

    policy: int
    param: int
    switch_interval_s: float
    fifo: bool


def worker_scheduling(priority: int) -> None:
    """Run this worker thread under SCHED_RR at ``priority``, or SCHED_OTHER when 0 (threads
    inherit the real-time policy of the thread that creates them)."""
    policy = os.SCHED_RR if priority > 0 else os.SCHED_OTHER
    try:
        os.sched_setscheduler(0, policy, os.sched_param(priority))
    except (AttributeError, OSError) as e:
        log.warning("realtime: cannot set a worker's scheduling: %s", e)


def _worker_priority(cfg: RealtimeConfig) -> int:
    return min(cfg.worker_priority, max(cfg.priority - 1, 0))


def prepare(cfg: RealtimeConfig) -> Applied:
    """Call on the event loop's thread before the bus and drivers open: the threads created
    from now on inherit the workers' scheduling."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    before = Applied(policy, param, sys.getswitchinterval(), False)
    if cfg.priority > 0 and _worker_priority(cfg) > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(_worker_priority(cfg)))
            before.fifo = True
        except (AttributeError, OSError) as e:
            log.warning("realtime: cannot use SCHED_RR %d: %s", _worker_priority(cfg), e)
    return before


def apply(
    cfg: RealtimeConfig, loop: asyncio.AbstractEventLoop, before: Applied | None = None
) -> Applied:
    """Call on the event loop's thread: the switch interval, the executor, the loop's priority."""
    if before is None:
        before = prepare(RealtimeConfig(priority=0))
    if cfg.switch_interval_s is not None:
        sys.setswitchinterval(cfg.switch_interval_s)
    if cfg.priority > 0:  # else the workers keep the process's policy (systemd may set one)
        worker = _worker_priority(cfg)
        loop.set_default_executor(
            ThreadPoolExecutor(
                cfg.workers,
                thread_name_prefix="cableplug-worker",
                initializer=worker_scheduling,
                initargs=(worker,),
            )
        )
    if cfg.priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(cfg.priority))
            before.fifo = True
            log.info("realtime: event loop thread at SCHED_FIFO %d", cfg.priority)
        except (AttributeError, OSError) as e:
            log.warning(
                "realtime: cannot use SCHED_FIFO %d (%s): normal scheduling; grant "
                "CAP_SYS_NICE or LimitRTPRIO= (systemd) to the service",
                cfg.priority,
                e,
            )
    return before


def restore(applied: Applied) -> None:
    """Undo :func:`apply` on the event loop's thread (the process may go on: tests, benches)."""
    sys.setswitchinterval(applied.switch_interval_s)
    if applied.fifo:
        try:
            os.sched_setscheduler(0, applied.policy, os.sched_param(applied.param))
        except OSError as e:
            log.warning("realtime: cannot restore the loop thread's scheduling: %s", e)
