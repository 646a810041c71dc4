"""Time for everything that keeps time: a clock protocol, a monotonic and a scaled clock, a Rate.

Nothing in cableplug reads the wall clock or calls ``asyncio.sleep`` to keep a rate: a
:class:`Clock` is handed to every coroutine, driver and simulator that keeps time.

- :class:`MonotonicClock` is real time (``time.monotonic_ns``), for hardware.
- :class:`ScaledClock` runs ``speed`` times faster than real time, for the simulator: the world
  and the service share it, so trials fit in minutes. ``speed = 1`` is real time.
- :class:`ManualClock` moves only when told, for tests and synchronous trials.

Service-clock nanoseconds are what every message header carries in ``stamp_ns``.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

NS_PER_S = 1_000_000_000


@runtime_checkable
class Clock(Protocol):
    """A source of service time in nanoseconds and a way to sleep until a time on it."""

    speed: float

    def now_ns(self) -> int:
        """Service time [ns]."""
        ...

    async def sleep_until(self, t_ns: int) -> None:
        """Return once service time has reached ``t_ns`` [ns] (at once if it has)."""
        ...

    async def sleep(self, dt_s: float) -> None:
        """Sleep ``dt_s`` seconds of service time."""
        ...


class MonotonicClock:
    """Real time: the kernel's monotonic clock. ``speed`` is 1."""

    speed = 1.0

    def now(self) -> float:
        """Service time [s]."""
        return self.now_ns() / NS_PER_S

    def now_ns(self) -> int:
        return time.monotonic_ns()

    async def sleep_until(self, t_ns: int) -> None:
        delay_s = (t_ns - self.now_ns()) / NS_PER_S
        if delay_s > 0:
            await asyncio.sleep(delay_s)

    async def sleep(self, dt_s: float) -> None:
        """Sleep ``dt_s`` seconds of service time."""
        await self.sleep_until(self.now_ns() + int(dt_s * NS_PER_S))


class ScaledClock(MonotonicClock):
    """Service time that runs ``speed`` times faster than real time, starting at 0.

    Service time t = (monotonic - start) * speed. Sleeping for service time d sleeps d / speed of
    real time. Used by the simulator and the service together; both see the same clock object.
    """

    def __init__(self, speed: float = 1.0) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"clock speed must be a finite number > 0, got {speed!r}")
        self.speed = float(speed)
        self._start = time.monotonic_ns()

    def now_ns(self) -> int:
        return int((time.monotonic_ns() - self._start) * self.speed)

    async def sleep_until(self, t_ns: int) -> None:
        delay_s = (t_ns - self.now_ns()) / NS_PER_S / self.speed
        if delay_s > 0:
            await asyncio.sleep(delay_s)


class ManualClock:
    """Service time that moves only when told: ``advance(dt_ns)``, ``advance_s(dt_s)`` or
    ``t_ns = ...``.

    ``auto=True`` (default): sleeping moves time to the wake-up time and returns at once (the
    sleeper is all that runs, so a loop under test runs tick after tick without waiting).
    ``auto=False``: a sleeper waits until the test advances time to its wake-up time.
    """

    speed = 1.0

    def __init__(self, start_ns: int = 0, auto: bool = True) -> None:
        self._t_ns = int(start_ns)
        self.auto = auto
        self._sleepers: list[tuple[int, int, asyncio.Future[None]]] = []
        self._order = itertools.count()

    @property
    def t_ns(self) -> int:
        """Service time [ns]."""
        return self._t_ns

    @t_ns.setter
    def t_ns(self, t_ns: int) -> None:
        self._t_ns = int(t_ns)
        self._wake()

    def now_ns(self) -> int:
        return self._t_ns

    def now(self) -> float:
        """Service time [s]."""
        return self._t_ns / NS_PER_S

    def advance(self, dt_ns: int) -> None:
        """Move time on by ``dt_ns`` (>= 0) and wake the sleepers it reaches."""
        if dt_ns < 0:
            raise ValueError(f"a clock does not go back: advance({dt_ns})")
        self.t_ns = self._t_ns + dt_ns

    def advance_s(self, dt_s: float) -> None:
        self.advance(int(round(dt_s * NS_PER_S)))

    async def sleep_until(self, t_ns: int) -> None:
        if t_ns <= self._t_ns:
            return
        if self.auto:
            self._t_ns = int(t_ns)
            return
        fut = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (int(t_ns), next(self._order), fut))
        await fut

    async def sleep(self, dt_s: float) -> None:
        await self.sleep_until(self._t_ns + int(dt_s * NS_PER_S))

    def _wake(self) -> None:
        while self._sleepers and self._sleepers[0][0] <= self._t_ns:
            _, _, fut = heapq.heappop(self._sleepers)
            if not fut.done():
                fut.set_result(None)


@dataclass
class RateStats:
    """What a :class:`Rate` saw: ticks, overruns and period jitter (|period - nominal|) [s]."""

    ticks: int = 0
    overruns: int = 0
    jitter_s: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        """Median, p99 and max of |period - nominal| [s], and counts."""
        if not self.jitter_s:
            return {"ticks": self.ticks, "overruns": self.overruns}
        j = np.asarray(self.jitter_s)
        return {
            "ticks": self.ticks,
            "overruns": self.overruns,
            "jitter_p50_s": float(np.percentile(j, 50)),
            "jitter_p99_s": float(np.percentile(j, 99)),
            "jitter_max_s": float(j.max()),
        }


class Rate:
    """A drift-free periodic schedule on a :class:`Clock`.

    Tick k is due at ``t0 + k * period``. ``await rate.tick()`` sleeps until the next due tick and
    returns the number of ticks missed (0 when on time). A late tick does not shift later ones
    (no drift); when more than one whole period late, the missed ticks are skipped and counted
    as overruns. Periods measured between consecutive ticks (service time) feed the jitter
    statistics, kept for the last ``keep`` ticks.

    ``phase_ns`` puts the schedule on the clock's grid: tick times k * period + phase_ns (the
    first one at or after the first call), so that two rates sharing a thread (the control loop
    and the simulated world) can be kept out of each other's way. None: the first tick is the
    first call.
    """

    def __init__(
        self, clock: Clock, hz: float, keep: int = 10_000, phase_ns: int | None = None
    ) -> None:
        if not (math.isfinite(hz) and hz > 0):
            raise ValueError(f"rate must be a finite frequency > 0 Hz, got {hz!r}")
        self.clock = clock
        self.phase_ns = phase_ns
        self.period_ns = int(round(NS_PER_S / hz))
        self.stats = RateStats()
        self._keep = keep
        self._next_ns: int | None = None
        self._last_ns: int | None = None

    @property
    def period_s(self) -> float:
        return self.period_ns / NS_PER_S

    def _on_grid(self, now: int) -> int:
        """The first grid time k * period + phase at or after ``now`` (phase 0 when unset)."""
        phase = self.phase_ns or 0
        k = -((phase - now) // self.period_ns)  # ceil((now - phase) / period)
        return k * self.period_ns + phase

    async def tick(self) -> int:
        """Sleep until the next tick; return how many ticks were skipped because we were late."""
        now = self.clock.now_ns()
        if self._next_ns is None:
            self._next_ns = now if self.phase_ns is None else self._on_grid(now)
        missed = 0
        if now > self._next_ns + self.period_ns:
            missed = (now - self._next_ns) // self.period_ns
            self._next_ns += missed * self.period_ns
            self.stats.overruns += missed
        await self.clock.sleep_until(self._next_ns)
        t = self.clock.now_ns()
        if self._last_ns is not None:
            self.stats.jitter_s.append(abs((t - self._last_ns) - self.period_ns) / NS_PER_S)
            if len(self.stats.jitter_s) > self._keep:
                del self.stats.jitter_s[: len(self.stats.jitter_s) - self._keep]
        self._last_ns = t
        self._next_ns += self.period_ns
        self.stats.ticks += 1
        return missed
