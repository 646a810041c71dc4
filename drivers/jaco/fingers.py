"""The JACO's three fingers: what was commanded and what the finger readings say.

Finger readings are in API units, 0 (open) … about 6800 (closed). The hand is ``holding`` when it
was told to close, its fingers have stopped, and they stopped more than ``holding_margin_units``
short of the empty closed reading (something is between them), but clearly away from open.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.protocol import GripperState
from service.clock import NS_PER_S

#: A command younger than this counts as moving even if the fingers have not started yet [ns].
START_GRACE_NS = 150_000_000
#: Fingers slower than this fraction of the commanded finger speed count as stopped.
STOPPED_FRACTION = 0.05


@dataclass
class _Reading:
    stamp_ns: int
    mean_units: float


class FingerTracker:
    """Keeps the commanded state and the last two finger readings."""

    def __init__(self, closed_units: float, holding_margin_units: float, speed_ups: float) -> None:
        self.closed_units = closed_units
        self.holding_margin_units = holding_margin_units
        self.speed_ups = speed_ups
        self.closed_cmd = False
        self._cmd_stamp_ns: int | None = None
        self._last: _Reading | None = None
        self._speed_ups = 0.0

    def command(self, closed: bool, stamp_ns: int) -> None:
        self.closed_cmd = bool(closed)
        self._cmd_stamp_ns = stamp_ns

    def update(self, fingers_units: np.ndarray, stamp_ns: int) -> None:
        """A new reading of the three fingers [units] at ``stamp_ns``."""
        mean = float(np.mean(fingers_units))
        last = self._last
        if last is not None and stamp_ns > last.stamp_ns:
            self._speed_ups = abs(mean - last.mean_units) / ((stamp_ns - last.stamp_ns) / NS_PER_S)
        self._last = _Reading(stamp_ns, mean)

    def state(self, stamp_ns: int) -> GripperState:
        starting = self._cmd_stamp_ns is not None and stamp_ns - self._cmd_stamp_ns < START_GRACE_NS
        moving = starting or self._speed_ups > STOPPED_FRACTION * self.speed_ups
        mean = self._last.mean_units if self._last is not None else 0.0
        short_of_closed = mean < self.closed_units - self.holding_margin_units
        away_from_open = mean > self.holding_margin_units
        holding = self.closed_cmd and not moving and short_of_closed and away_from_open
        return GripperState(
            stamp_ns=stamp_ns, closed=self.closed_cmd, holding=holding, moving=moving
        )
