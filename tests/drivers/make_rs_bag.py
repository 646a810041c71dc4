"""Writes tests/drivers/data/synthetic_106x60.bag, the ROS 1 ``.bag`` fixture of test_realsense_bag.

pyrealsense2 2.59 (the project's) only records ROS 2 ``.db3``; the ROS 1 ``.bag`` that the
RealSense Viewer and older SDKs write needs an older pyrealsense2, in a scratch venv::

    python3.11 -m venv /tmp/rs254
    /tmp/rs254/bin/pip install pyrealsense2==2.54.2.5684 numpy
    /tmp/rs254/bin/python tests/drivers/make_rs_bag.py

(the fixture was written this way with pyrealsense2 2.54.2.5684 and numpy 2.4.6, Python 3.11).
The content is ``synthetic()`` below, which the test compares the replay against: 848×480 / 8
(not 640×480, so a replay must take the recording's resolution), 5 frames at 30 Hz, an
integer-hash color noise (no random generator, so any numpy gives the same pixels) and a
tilted depth plane moving away, depth units 0.25 mm. The recording is made in real time, as a
camera would (about 0.2 s).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import rs_recording

FIXTURE = Path(__file__).parent / "data" / "synthetic_106x60.bag"
W, H, N = 106, 60, 5
PERIOD_MS = 1000.0 / 30.0


def color(k: int) -> np.ndarray:
    """Frame ``k``'s rgb8 image: the splitmix64 finalizer of the byte's index in the recording,
    noise-like (a swapped channel, a flip or a stale frame all differ) and numpy-independent."""
    x = np.arange(k * H * W * 3, (k + 1) * H * W * 3, dtype=np.uint64)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return (x ^ (x >> np.uint64(31))).astype(np.uint8).reshape(H, W, 3)


def synthetic() -> rs_recording.Synthetic:
    scale = 0.00025  # neither the D4xx default (0.001) nor the .db3 test's (0.0005)
    u = np.arange(W)[None, :].repeat(H, 0)
    depth_m = [0.6 + 0.002 * u + 0.01 * k for k in range(N)]
    return rs_recording.Synthetic(
        color=[color(k) for k in range(N)],
        depth_units=[np.round(d / scale).astype(np.uint16) for d in depth_m],
        stamps_ms=[12000.0 + k * PERIOD_MS for k in range(N)],
        depth_scale_m=scale,
        fx=76.5,
        fy=76.25,
        cx=52.75,
        cy=29.5,
        serial="935322079999",
    )


def main() -> int:
    FIXTURE.parent.mkdir(exist_ok=True)
    FIXTURE.unlink(missing_ok=True)
    rs_recording.write_recording(FIXTURE, synthetic())
    head = FIXTURE.read_bytes()[:13]
    if head != b"#ROSBAG V2.0\n":
        print(f"expected a ROS 1 bag (#ROSBAG V2.0), got {head!r}: use pyrealsense2 2.54")
        return 1
    print(f"wrote {FIXTURE} ({FIXTURE.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
