"""Device stamps onto the service clock: constant offset recovered, never after arrival."""

from __future__ import annotations

import numpy as np

from drivers.stamp_mapper import StampMapper


def test_recovers_the_offset_from_jittery_arrivals() -> None:
    rng = np.random.default_rng(3)
    offset_ns, period_ns = 5_000_000_000, 33_333_333
    device = np.arange(200) * period_ns
    latency = rng.uniform(2e6, 12e6, size=200).astype(np.int64)  # 2..12 ms transport delay
    latency[10] = 1_000_000  # the fastest frame: 1 ms
    m = StampMapper(window=300)
    arrival = device + offset_ns + latency
    mapped = np.array([m.map(int(d), int(a)) for d, a in zip(device, arrival, strict=True)])
    assert np.all(mapped <= arrival)  # never after arrival
    # after the fastest frame, every stamp is the device time + offset + 1 ms
    np.testing.assert_array_equal(mapped[10:] - device[10:], offset_ns + 1_000_000)


def test_window_follows_drift() -> None:
    m = StampMapper(window=10)
    for k in range(100):  # the camera clock runs 1 % slow: the true offset grows
        d = k * 10_000_000
        m.map(d, d + k * 100_000 + 500_000)
    d = 100 * 10_000_000
    arrival = d + 100 * 100_000 + 500_000
    assert arrival - m.map(d, arrival) <= 10 * 100_000  # within the window's drift
