"""The velocity sender's spacing promise under injected lateness, on a manual clock.

The sender runs its loop in the test's thread on a clock only the test advances: each wait
advances it by the requested delay plus a scripted lateness (the scheduler waking the thread
late), and each SDK call by a scripted duration (a slow USB transfer). Whatever the script, two
points must reach the SDK at least half a period apart, and a late tick must be skipped, not
followed by a second point right after it.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from drivers.jaco.sender import PERIOD_NS, VelocitySender

MS = 1_000_000


class ManualClock:
    speed = 1.0

    def __init__(self) -> None:
        self.t_ns = 1_000 * MS

    def now_ns(self) -> int:
        return self.t_ns


class RecordingSdk:
    """Records the clock at each send's entry; a send takes ``duration_ns``."""

    def __init__(self, clock: ManualClock, duration_ns: int = 0) -> None:
        self.clock, self.duration_ns, self.sent_ns = clock, duration_ns, []

    def send_advance_trajectory(self, point: object) -> None:
        self.sent_ns.append(self.clock.t_ns)
        self.clock.t_ns += self.duration_ns


def run_sender(lateness_ns: list[int], duration_ns: int = 0) -> tuple[VelocitySender, list[int]]:
    """Run the loop until every lateness of the script was used; the SDK's entry times."""
    clock = ManualClock()
    sdk = RecordingSdk(clock, duration_ns)
    script = iter(lateness_ns)
    sender: VelocitySender

    def sleep(delay_s: float) -> None:
        late = next(script, None)
        if late is None:
            sender._stop.set()
            return
        clock.t_ns += int(round(delay_s * 1e9)) + late

    sender = VelocitySender(sdk, threading.Lock(), clock, sleep=sleep)
    sender.command(np.zeros(6))
    sender._run()
    return sender, [t - sdk.sent_ns[0] for t in sdk.sent_ns]


def test_on_time_ticks_send_one_point_per_period() -> None:
    sender, t = run_sender([0] * 9)
    assert t == [k * PERIOD_NS for k in range(10)]
    assert sender.stats.too_close == sender.stats.overruns == 0


def test_a_tick_late_by_most_of_a_period_is_not_followed_by_a_second_point() -> None:
    # the third wait wakes 9 ms late: its point goes at 39 ms; the tick due at 40 ms would be
    # 1 ms after it and is skipped; the schedule goes on at 50 ms (no drift)
    sender, t = run_sender([0, 0, 9 * MS, 0, 0, 0])
    assert t == [0, 10 * MS, 20 * MS, 39 * MS, 50 * MS, 60 * MS]
    assert sender.stats.too_close == 1 and sender.stats.min_spacing_ns == 10 * MS


def test_a_tick_late_by_more_than_a_period_skips_the_missed_ones() -> None:
    # the second wait wakes 25 ms late (at 45 ms): the ticks due at 20 and 30 ms are gone, the
    # one due at 40 ms goes late; 50 ms is exactly half a period after it
    sender, t = run_sender([0, 25 * MS, 0, 0])
    assert t == [0, 10 * MS, 45 * MS, 50 * MS, 60 * MS]
    assert sender.stats.overruns == 2 and sender.stats.too_close == 0


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("duration_ms", [0.0, 3.0, 12.0])
def test_points_are_at_least_half_a_period_apart_whatever_the_lateness(
    seed: int, duration_ms: float
) -> None:
    rng = np.random.default_rng(seed)
    # mostly on time, some late by up to 2.5 periods, as on a loaded machine
    late = [int(v) for v in rng.choice([0, 1, 4, 6, 9, 9.9, 14, 25], size=400) * MS]
    sender, t = run_sender(late, duration_ns=int(duration_ms * MS))
    spacing_ns = np.diff(t)
    assert spacing_ns.min() >= PERIOD_NS // 2
    assert sender.stats.min_spacing_ns == spacing_ns.min()
    # the schedule is kept: sent + skipped ticks account for the elapsed periods
    elapsed_periods = t[-1] / PERIOD_NS
    accounted = sender.stats.sent + sender.stats.too_close + sender.stats.overruns
    assert elapsed_periods <= accounted <= elapsed_periods + 5
