"""Device timestamps onto the service clock.

A camera stamps each frame on its own clock (RealSense: milliseconds, hardware or host-synced
domain; a recording: the recorded times). The offset service − device is estimated as the
smallest ``arrival_ns − device_ns`` over the last ``window`` frames: arrival is always after
capture, so the smallest difference is the one with the least transport delay, and a window
(rather than all history) follows a slow drift between the two clocks. A mapped stamp is
therefore never later than its frame's arrival.
"""

from __future__ import annotations

from collections import deque


class StampMapper:
    """``map(device_ns, arrival_ns) -> service_ns`` with a sliding-minimum offset."""

    def __init__(self, window: int = 300) -> None:
        if window < 1:
            raise ValueError(f"window must be at least 1 frame, got {window}")
        self._offsets: deque[int] = deque(maxlen=window)

    def map(self, device_ns: int, arrival_ns: int) -> int:
        """The service-clock time [ns] of a frame stamped ``device_ns`` that arrived at
        ``arrival_ns`` (service clock)."""
        self._offsets.append(arrival_ns - device_ns)
        return device_ns + min(self._offsets)

    def reset(self) -> None:
        self._offsets.clear()
