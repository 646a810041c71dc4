"""Clocks and Rate: the scaled clock's speed, drift-free ticks, overruns, jitter; the manual
clock that tests move."""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from service.clock import NS_PER_S, ManualClock, MonotonicClock, Rate, ScaledClock


async def test_scaled_clock_runs_speed_times_real_time() -> None:
    clock = ScaledClock(speed=10.0)
    r0, s0 = time.monotonic_ns(), clock.now_ns()
    await clock.sleep(0.5)  # 0.5 s of service time = 50 ms of real time
    r1, s1 = time.monotonic_ns(), clock.now_ns()
    assert s1 - s0 >= 0.5 * NS_PER_S
    assert (s1 - s0) == pytest.approx(10.0 * (r1 - r0), rel=0.02)
    assert (r1 - r0) < 0.25 * NS_PER_S  # it did not sleep 0.5 s of real time


@pytest.mark.parametrize("speed", [0.0, -1.0, math.nan, math.inf])
def test_scaled_clock_rejects_bad_speed(speed: float) -> None:
    with pytest.raises(ValueError, match="finite number > 0"):
        ScaledClock(speed)


@pytest.mark.parametrize("hz", [0.0, -5.0, math.nan])
def test_rate_rejects_bad_frequency(hz: float) -> None:
    with pytest.raises(ValueError, match="finite frequency > 0"):
        Rate(MonotonicClock(), hz)


async def test_rate_is_drift_free_on_a_scaled_clock() -> None:
    clock = ScaledClock(speed=5.0)
    rate = Rate(clock, hz=20.0)  # 50 ms of service time = 10 ms of real time
    t0 = clock.now_ns()  # tick 0 is due at the first tick() call, at or after t0
    await rate.tick()
    errors = []
    for k in range(1, 41):
        await rate.tick()
        due = t0 + (k + rate.stats.overruns) * rate.period_ns  # on the grid of tick 0
        errors.append((clock.now_ns() - due) / rate.period_ns)
        time.sleep(0.004)  # work: 20 ms of service time, under the period
    # never early, mostly on time, and the lateness does not add up: a loop that sleeps one
    # period after its work would end 40 x 20 ms = 16 periods late
    assert min(errors) > -0.01  # (asyncio may wake a timer up to its clock resolution early)
    assert sorted(errors)[len(errors) // 2] < 0.5
    assert sum(errors[-10:]) / 10 < 2.0
    assert rate.stats.ticks == 41
    assert rate.stats.summary()["ticks"] == 41


async def test_late_ticks_are_counted_and_do_not_shift_the_schedule() -> None:
    clock = ScaledClock(speed=2.0)
    rate = Rate(clock, hz=10.0)  # 100 ms service = 50 ms real (wake-up delays are small next to it)
    t0 = clock.now_ns()
    await rate.tick()
    assert await rate.tick() == 0  # tick 1 at t0 + P
    time.sleep(0.175)  # 3.5 periods of work: ticks 2 and 3 are missed, 4 comes late
    missed = await rate.tick()
    assert missed in (2, 3)  # 3 only if this shared machine stretched the sleep past 4 periods
    assert rate.stats.overruns == missed
    assert await rate.tick() == 0  # the next tick is back on the grid
    k = 3 + missed
    t_k = clock.now_ns() - t0
    # on the grid (a rate that restarted its schedule at the late tick would be 0.5 P off)
    assert -0.01 * rate.period_ns < t_k - k * rate.period_ns < 0.4 * rate.period_ns
    assert rate.stats.ticks == 4


async def test_overrun_counts_are_exact_on_a_manual_clock() -> None:
    clock = ManualClock()
    rate = Rate(clock, hz=100.0)  # due at 0, 10, 20, ... ms
    assert await rate.tick() == 0 and clock.t_ns == 0
    assert await rate.tick() == 0 and clock.t_ns == 10_000_000
    clock.t_ns = 45_000_000  # late: 20 and 30 missed, 40 is taken late
    assert await rate.tick() == 2 and clock.t_ns == 45_000_000
    assert await rate.tick() == 0 and clock.t_ns == 50_000_000  # on the grid again
    clock.t_ns = 59_000_000  # late by less than a period: nothing skipped
    assert await rate.tick() == 0 and clock.t_ns == 60_000_000
    assert rate.stats.overruns == 2 and rate.stats.ticks == 5
    assert rate.stats.jitter_s[-1] == pytest.approx(0.0)  # 50 -> 60 ms: exactly one period


async def test_a_manual_clock_without_auto_wakes_sleepers_when_advanced() -> None:
    clock = ManualClock(start_ns=5, auto=False)
    woke: list[tuple[str, int]] = []

    async def sleeper(name: str, dt_s: float) -> None:
        await clock.sleep(dt_s)
        woke.append((name, clock.now_ns()))

    tasks = [asyncio.create_task(sleeper("late", 0.02)), asyncio.create_task(sleeper("soon", 0.01))]
    await asyncio.sleep(0)
    assert woke == [] and clock.now_ns() == 5  # nothing moves by itself
    clock.advance_s(0.01)
    await asyncio.sleep(0)
    assert woke == [("soon", 10_000_005)]
    clock.t_ns = 10**9
    await asyncio.gather(*tasks)
    assert woke[-1] == ("late", 10**9)
    await clock.sleep_until(0)  # in the past: at once
    with pytest.raises(ValueError, match="does not go back"):
        clock.advance(-1)


async def test_a_manual_clock_with_auto_jumps_to_the_wake_up_time() -> None:
    clock = ManualClock()
    await clock.sleep(0.5)
    assert clock.now_ns() == NS_PER_S // 2 and clock.now() == 0.5
    await clock.sleep_until(NS_PER_S // 4)  # the past: time stays
    assert clock.now_ns() == NS_PER_S // 2


async def test_a_phased_rate_ticks_on_the_clocks_grid() -> None:
    clock = ManualClock()
    clock.t_ns = 23_400_000
    rate = Rate(clock, hz=200.0, phase_ns=500_000)  # grid: 0.5, 5.5, 10.5, ... ms
    await rate.tick()
    assert clock.t_ns == 25_500_000  # the first grid time at or after 23.4 ms
    await rate.tick()
    assert clock.t_ns == 30_500_000
    late = Rate(clock, hz=100.0, phase_ns=0)
    await late.tick()
    assert clock.t_ns == 40_000_000  # 30.5 ms is off the 10 ms grid: the next one
