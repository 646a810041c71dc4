"""One simulated RGB-D sensor: ideal render, sensor noise, injected faults, counters.

The simulator's camera driver owns one `CameraSensor` per camera and calls `capture(scene)` at
the camera's rate (in a worker thread: a frame pair costs milliseconds). It gets back a
`Capture` with a status (hot loops return status values): DELIVERED with the noisy images and
the delay after which to hand them out (``CameraFaults.latency_s``; the frame's stamp stays the
capture time), or DROPPED, which the driver reports (and counts) and then waits for the next.

Randomness: the noise stream is seeded with ``camera.noise.seed`` and the fault stream with
(seed, 1), so switching a fault on or off does not change the noise of later frames.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass

import numpy as np

from sim.camera import CameraFaults, CameraModel
from sim.render import _DEFAULT, Renderer
from sim.render_noise import apply_depth_noise, apply_faults
from sim.render_scene import SceneGeometry


class CaptureStatus(enum.Enum):
    DELIVERED = "delivered"
    DROPPED = "dropped"


@dataclass(frozen=True)
class Capture:
    """status; color (H, W, 3) uint8 and depth_m (H, W) float32 (None when dropped);
    delay_ns: deliver this long after the capture instant."""

    status: CaptureStatus
    color: np.ndarray | None
    depth_m: np.ndarray | None
    delay_ns: int


class CameraSensor:
    """Renders ``camera`` with noise and faults. ``faults`` may be replaced at any time (the
    next capture uses the new knobs); counters: ``frames_captured``, ``frames_dropped``; timing of
    the last capture [s] (wall): ``last_render_s`` (ideal image), ``last_noise_s`` (noise and
    faults)."""

    def __init__(self, camera: CameraModel, renderer: Renderer | None = None):
        self.camera = camera
        self.faults: CameraFaults = camera.faults
        self._renderer = renderer or _DEFAULT
        self._noise_rng = np.random.default_rng(camera.noise.seed)
        self._fault_rng = np.random.default_rng([camera.noise.seed, 1])
        self.frames_captured = 0
        self.frames_dropped = 0
        self.last_render_s = 0.0
        self.last_noise_s = 0.0

    def capture(self, scene: SceneGeometry) -> Capture:
        """Render one frame of ``scene``; see the module docstring."""
        self.frames_captured += 1
        t0 = time.perf_counter()
        color, depth = self._renderer.render(scene, self.camera)
        t1 = time.perf_counter()
        depth = apply_depth_noise(depth, self.camera, self._noise_rng, color)
        faults = self.faults
        delivered = apply_faults(color, depth, faults, self._fault_rng)
        self.last_render_s, self.last_noise_s = t1 - t0, time.perf_counter() - t1
        if not delivered:
            self.frames_dropped += 1
            return Capture(CaptureStatus.DROPPED, None, None, 0)
        return Capture(CaptureStatus.DELIVERED, color, depth, faults.latency_ns)
