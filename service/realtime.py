"""Scheduling of the service's threads, so that the 100 Hz loop keeps its rate on a busy host.

The control loop runs on the event loop's thread, beside coroutines whose heavy work runs in
worker threads (``asyncio.to_thread``: rendering, perception, the fit) and other processes.
Two things delay it:

- the CPU: other runnable threads and processes get the cores first. With ``priority`` > 0 the
  event loop's thread runs under SCHED_FIFO at that priority, ahead of every normal thread;
  the other threads stay under normal scheduling at ``worker_nice`` (threads inherit their
  creator's policy, so the loop's default executor resets its threads), so only the loop's own
  short periods run at a real-time priority: CPU-bound real-time workers would exhaust the
  kernel's real-time budget (95 % of each second), and the throttling that follows stops the
  loop's thread too, for tens of milliseconds. Needs CAP_SYS_NICE or an RLIMIT_RTPRIO
  (systemd's ``LimitRTPRIO=``, ``Nice=`` or ``LimitNICE=``); when refused, a warning.
- the GIL: each time the loop's thread gives it up (a numpy or SDK call, a wait), a CPU-bound
  worker may keep it for up to the switch interval (5 ms by default in CPython) before the loop
  thread's request is granted; a period makes many such hand-overs. ``switch_interval_s`` sets
  the interval (``sys.setswitchinterval``) for the whole process.

- the garbage collector: a full collection walks every object the process holds (hundreds of
  thousands once numpy, numba, Open3D, pinocchio and pydantic are loaded) with the GIL held, for
  tens to hundreds of milliseconds. With ``freeze_gc`` the objects alive once the service has
  started are moved out of the collector's reach (``gc.freeze``): later collections walk only
  what was allocated since.
- the simulated world (a stand-in for the arm and its own controller): it steps on a thread of
  its own (``sim.world``), which :func:`world_scheduling` puts just below the loop's thread,
  ahead of the workers, so that it keeps pace with time (its steps are short and periodic).

:func:`prepare` is called first thing at start-up: the threads the bus (Zenoh's runtime, whose
callbacks decode messages under the GIL) and the drivers create from then on inherit the
workers' scheduling, so a normal process cannot preempt one of them while it holds the GIL the
loop waits for. :func:`apply` then raises the loop's own thread, :func:`restore` undoes both at
shutdown; :func:`freeze_heap` once the service has started.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from pydantic import Field, model_validator

from service.config_base import Section

log = logging.getLogger("cableplug.realtime")


class RealtimeConfig(Section):
    """`[realtime]`: priority: SCHED_FIFO priority of the event loop's thread (the 100 Hz
    control loop), 1-99, 0 = normal scheduling (and nothing else here changes). worker_nice:
    the nice value of every other thread of the service (the default executor's workers:
    perception, modelling, drivers' calls; the bus's threads), normal scheduling: below 0 they
    win the CPU over ordinary processes, so one of them holding the GIL the loop waits for is
    not held up by them, yet they stay outside the real-time budget the kernel throttles
    (sched_rt_runtime_us). switch_interval_s: CPython's GIL switch interval for the process
    (``sys.setswitchinterval``); None leaves CPython's 5 ms. worker_priority: instead, those
    threads under SCHED_RR at this priority (below ``priority``): no normal process can
    preempt them, at the risk of the kernel's throttling when they keep the CPUs busy.
    workers: threads of the loop's default executor (fewer threads, fewer GIL contenders).
    freeze_gc: move the objects alive once the service has started out of the garbage
    collector's reach (``gc.freeze``), so that no full collection holds the GIL for long."""

    @model_validator(mode="after")
    def _workers_below_the_loop(self) -> RealtimeConfig:
        if self.worker_priority and self.worker_priority >= self.priority:
            raise ValueError(
                f"worker_priority {self.worker_priority} must be below priority {self.priority}"
            )
        return self

    priority: int = Field(default=0, ge=0, le=99)
    worker_priority: int = Field(default=0, ge=0, le=98)
    worker_nice: int = Field(default=0, ge=-20, le=19)
    switch_interval_s: float | None = Field(default=0.0005, gt=0.0, le=0.1)
    workers: int = Field(default=6, ge=2, le=32)
    freeze_gc: bool = True


@dataclass
class Applied:
    """What :func:`prepare` / :func:`apply` changed, for :func:`restore`."""

    policy: int
    param: int
    nice: int
    switch_interval_s: float
    fifo: bool = False
    frozen: bool = False


def _tid() -> int:
    return threading.get_native_id()


def set_nice(nice: int) -> None:
    """This thread's nice value (Linux: per thread); a refusal is logged."""
    try:
        os.setpriority(os.PRIO_PROCESS, _tid(), nice)
    except OSError as e:
        log.warning("realtime: cannot set nice %d: %s (CAP_SYS_NICE, or systemd Nice=)", nice, e)


def worker_scheduling(priority: int, nice: int) -> None:
    """Run this worker thread under SCHED_RR at ``priority``, or SCHED_OTHER at ``nice`` when
    0 (threads inherit the real-time policy of the thread that creates them)."""
    policy = os.SCHED_RR if priority > 0 else os.SCHED_OTHER
    try:
        os.sched_setscheduler(0, policy, os.sched_param(priority))
    except (AttributeError, OSError) as e:
        log.warning("realtime: cannot set a worker's scheduling: %s", e)
    if priority == 0:
        set_nice(nice)


def prepare(cfg: RealtimeConfig) -> Applied:
    """Call on the event loop's thread before the bus and drivers open: the threads created
    from now on inherit the workers' nice value."""
    before = Applied(
        os.sched_getscheduler(0),
        os.sched_getparam(0).sched_priority,
        os.getpriority(os.PRIO_PROCESS, _tid()),
        sys.getswitchinterval(),
    )
    if cfg.priority > 0 and cfg.worker_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(cfg.worker_priority))
            before.fifo = True
        except (AttributeError, OSError) as e:
            log.warning("realtime: cannot use SCHED_RR %d: %s", cfg.worker_priority, e)
    elif cfg.priority > 0 and cfg.worker_nice != before.nice:
        set_nice(cfg.worker_nice)
    return before


def apply(
    cfg: RealtimeConfig, loop: asyncio.AbstractEventLoop, before: Applied | None = None
) -> Applied:
    """Call on the event loop's thread: the switch interval, the executor, the loop's priority."""
    if before is None:
        before = prepare(RealtimeConfig())
    if cfg.switch_interval_s is not None:
        sys.setswitchinterval(cfg.switch_interval_s)
    if cfg.priority <= 0:
        return before
    loop.set_default_executor(
        ThreadPoolExecutor(
            cfg.workers,
            thread_name_prefix="cableplug-worker",
            initializer=worker_scheduling,
            initargs=(cfg.worker_priority, cfg.worker_nice),
        )
    )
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


def world_scheduling(cfg: RealtimeConfig) -> None:
    """Call on the simulated world's thread: SCHED_FIFO one below the loop's ``priority``
    (above ``worker_priority``); nothing when that leaves no room or ``priority`` is 0."""
    prio = cfg.priority - 1
    if cfg.priority <= 0 or prio <= cfg.worker_priority:
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except (AttributeError, OSError) as e:
        log.warning("realtime: cannot put the simulated world at SCHED_FIFO %d: %s", prio, e)


def freeze_heap(cfg: RealtimeConfig, applied: Applied) -> None:
    """With ``freeze_gc``: collect once, then move every object alive now out of the
    collector's reach (called once the service has started: its modules, models, kernels)."""
    if not cfg.freeze_gc:
        return
    gc.collect()
    gc.freeze()
    applied.frozen = True


def restore(applied: Applied) -> None:
    """Undo :func:`apply` on the event loop's thread (the process may go on: tests, benches)."""
    sys.setswitchinterval(applied.switch_interval_s)
    if applied.frozen:
        gc.unfreeze()
        applied.frozen = False
    try:
        if applied.fifo:
            os.sched_setscheduler(0, applied.policy, os.sched_param(applied.param))
        if os.getpriority(os.PRIO_PROCESS, _tid()) != applied.nice:
            os.setpriority(os.PRIO_PROCESS, _tid(), applied.nice)
    except OSError as e:
        log.warning("realtime: cannot restore the loop thread's scheduling: %s", e)
