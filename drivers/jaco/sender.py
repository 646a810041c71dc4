"""The 100 Hz sender of the JACO's joint-velocity trajectory points.

The JACO consumes one point of its 2000-point trajectory FIFO every 10 ms. A velocity point must
therefore be sent at exactly that rate: faster fills the FIFO (the arm goes on moving after the
commands stop), slower never reaches the commanded speed. A dedicated thread sends one
``ANGULAR_VELOCITY`` point per period on a drift-free schedule of the service clock, whatever
the event loop is doing; the controller only replaces the command it sends.

A command older than ``stale_after_ns`` (two periods) is replaced by zero velocity, so a
controller that stops renewing its command stops the arm within 20 ms plus the FIFO's one point.

Under load the thread wakes late. The promise holds whatever the lateness: two consecutive points
reach the SDK at least ``min_spacing_ns`` (half a period) apart, measured from the end of the
previous send to the start of the next one (both inside the SDK lock, so a read holding the
lock cannot squeeze them together); a tick that would come closer is skipped, not sent, and the
schedule stays drift-free (ticks missed by more than a period are skipped and counted too).
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drivers.jaco.sdk import HandMode, KinovaSDK, PositionType, TrajectoryPoint
from drivers.protocol import DriverError
from service.clock import NS_PER_S, Clock

log = logging.getLogger(__name__)

PERIOD_NS = 10_000_000
#: Consecutive failed sends after which the sender gives up and faults the driver.
MAX_CONSECUTIVE_ERRORS = 5


def velocity_point(
    qdot_degps: np.ndarray, hand_mode: HandMode = HandMode.HAND_NOMOVEMENT, finger_ups: float = 0.0
) -> TrajectoryPoint:
    """An ``ANGULAR_VELOCITY`` trajectory point: actuators 1–6 [deg/s], fingers [units/s]."""
    point = TrajectoryPoint()  # ctypes zero-fills: no limitations, no delay, actuator 7 = 0
    point.Position.Type = PositionType.ANGULAR_VELOCITY
    a = point.Position.Actuators
    (a.Actuator1, a.Actuator2, a.Actuator3, a.Actuator4, a.Actuator5, a.Actuator6) = (
        float(v) for v in qdot_degps
    )
    point.Position.HandMode = hand_mode
    f = point.Position.Fingers
    f.Finger1 = f.Finger2 = f.Finger3 = float(finger_ups)
    return point


@dataclass
class SenderStats:
    """What the sender did: points sent, of which stale zeros, missed periods, failed sends,
    ticks skipped because they came too close to the previous point, and the smallest spacing
    between two consecutive points [ns] (start of one send to the start of the next)."""

    sent: int = 0
    stale_zeros: int = 0
    overruns: int = 0
    errors: int = 0
    too_close: int = 0
    min_spacing_ns: int | None = None


class VelocitySender:
    """Sends the current command every period from its own thread.

    ``sdk_lock`` serialises every SDK call of the driver. ``command`` / ``set_fingers`` may be
    called from any thread. ``on_fault`` is called (in the sender thread) when sending failed
    ``MAX_CONSECUTIVE_ERRORS`` times in a row; the sender then stops.
    """

    def __init__(
        self,
        sdk: KinovaSDK,
        sdk_lock: threading.Lock,
        clock: Clock,
        on_fault: Callable[[DriverError], None] | None = None,
        period_ns: int = PERIOD_NS,
        rt_priority: int = 0,
        sleep: Callable[[float], object] | None = None,
    ) -> None:
        self._sdk, self._sdk_lock, self._clock = sdk, sdk_lock, clock
        self._on_fault = on_fault
        self.period_ns = period_ns
        self.min_spacing_ns = period_ns // 2
        self.rt_priority = rt_priority
        self.stale_after_ns = 2 * period_ns
        self.stats = SenderStats()
        self._lock = threading.Lock()
        self._qdot_degps = np.zeros(6)
        self._cmd_stamp_ns: int | None = None
        self._hand_mode, self._finger_ups = HandMode.HAND_NOMOVEMENT, 0.0
        self._stop = threading.Event()
        #: How the thread waits [s of real time]; returns early when stopped (tests inject one).
        self._sleep = sleep or self._stop.wait
        self._thread: threading.Thread | None = None
        self._last_start_ns: int | None = None
        self._consecutive_errors = 0
        self._last_end_ns: int | None = None

    def command(self, qdot_degps: np.ndarray) -> None:
        """Replace the command [deg/s], valid for ``stale_after_ns`` from now."""
        with self._lock:
            self._qdot_degps = np.array(qdot_degps, dtype=float)
            self._cmd_stamp_ns = self._clock.now_ns()

    def zero(self) -> None:
        """Drop the command: zero velocity from the next point on."""
        with self._lock:
            self._qdot_degps = np.zeros(6)
            self._cmd_stamp_ns = None

    def set_fingers(self, finger_ups: float) -> None:
        """Move the fingers at ``finger_ups`` [units/s] (> 0 closes) in every point from now."""
        with self._lock:
            self._hand_mode, self._finger_ups = HandMode.VELOCITY_MODE, float(finger_ups)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="jaco-velocity-sender", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop the thread (the caller then sends its own final zero)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def current_point(self, now_ns: int) -> TrajectoryPoint:
        """The point to send at ``now_ns``: the command, or zero when it is stale."""
        with self._lock:
            fresh = (
                self._cmd_stamp_ns is not None
                and now_ns - self._cmd_stamp_ns <= self.stale_after_ns
            )
            qdot = self._qdot_degps if fresh else np.zeros(6)
            if not fresh and self._cmd_stamp_ns is not None:
                self.stats.stale_zeros += 1
            return velocity_point(qdot, self._hand_mode, self._finger_ups)

    def _send_once(self, now_ns: int) -> bool:
        """Send one point unless it would follow the previous one too closely; False when the
        sender must give up."""
        try:
            point = self.current_point(now_ns)
            with self._sdk_lock:
                start = self._clock.now_ns()
                if (
                    self._last_end_ns is not None
                    and start - self._last_end_ns < self.min_spacing_ns
                ):
                    self.stats.too_close += 1  # a late tick: skipped, not doubled
                    return True
                try:
                    self._sdk.send_advance_trajectory(point)
                finally:
                    self._note_send(start, self._clock.now_ns())
        except DriverError as e:
            self.stats.errors += 1
            self._consecutive_errors += 1
            log.warning("JACO velocity sender: %s", e)
            if self._consecutive_errors >= MAX_CONSECUTIVE_ERRORS:
                if self._on_fault is not None:
                    self._on_fault(DriverError(f"JACO: velocity sender stopped after {e}"))
                return False
            return True
        self._consecutive_errors = 0
        self.stats.sent += 1
        return True

    def _note_send(self, start_ns: int, end_ns: int) -> None:
        if self._last_start_ns is not None:
            spacing = start_ns - self._last_start_ns
            if self.stats.min_spacing_ns is None or spacing < self.stats.min_spacing_ns:
                self.stats.min_spacing_ns = spacing
        self._last_start_ns, self._last_end_ns = start_ns, end_ns

    def _raise_priority(self) -> None:
        """SCHED_FIFO at ``rt_priority`` for this thread (Linux; needs CAP_SYS_NICE or an
        RLIMIT_RTPRIO, e.g. systemd's LimitRTPRIO=). A failure is logged, not fatal."""
        if self.rt_priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.rt_priority))
        except (AttributeError, OSError) as e:
            log.warning("JACO velocity sender: cannot use SCHED_FIFO %d: %s", self.rt_priority, e)

    def _run(self) -> None:
        self._raise_priority()
        self._consecutive_errors = 0
        next_ns = self._clock.now_ns()
        while not self._stop.is_set():
            now = self._clock.now_ns()
            if now > next_ns + self.period_ns:  # late by more than a period: skip, do not burst
                missed = (now - next_ns) // self.period_ns
                self.stats.overruns += int(missed)
                next_ns += missed * self.period_ns
            if not self._send_once(now):
                return
            next_ns += self.period_ns
            delay_s = (next_ns - self._clock.now_ns()) / NS_PER_S / self._clock.speed
            if delay_s > 0:
                self._sleep(delay_s)
