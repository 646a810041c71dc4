"""Sensor effects on an ideal depth image: distance-dependent noise, lost returns, range limits;
and the fault knobs of `sim.camera.CameraFaults` (extra noise, an occluding patch, drops).

All randomness comes from the numpy Generator passed in, so a seed fixes every frame. Gaussian
images are drawn by OpenCV (`cv2.randn`, ~6x faster than numpy's normal at 640x480), seeded from
that Generator for each image; OpenCV's generator is per thread, so concurrent cameras in
worker threads do not disturb each other.
"""

from __future__ import annotations

import cv2
import numpy as np

from sim.camera import CameraFaults, CameraModel


def apply_depth_noise(depth_m: np.ndarray, camera: CameraModel,
                      rng: np.random.Generator) -> np.ndarray:
    """A noisy copy of the ideal ``depth_m`` (H, W) float32 [m] (0 = no return) as
    ``camera.noise`` describes it:

    z' = z + sigma(z) * n,  sigma(z) = sigma0 + k z^2,  n ~ N(0, 1) per pixel,

    rounded to the sensor's depth unit; edge pixels (the far side of a depth jump, dilated)
    and a few random pixels lose their return; returns outside [min_depth_m, max_depth_m]
    become 0. The input is not modified.
    """
    noise = camera.noise
    z = np.asarray(depth_m, dtype=np.float32)
    valid = z > 0
    out = z.copy()
    if noise.sigma0_m > 0 or noise.k_per_m > 0:
        sigma = noise.sigma0_m + noise.k_per_m * (z * z)
        out += sigma * gaussian_image(z.shape, rng)
    if noise.quantum_m > 0:
        out = np.rint(out / noise.quantum_m) * np.float32(noise.quantum_m)
    drop = _edge_dropouts(z, noise.edge_jump_m, noise.edge_width_px,
                          noise.edge_dropout_probability, rng)
    if noise.random_dropout_probability > 0:
        count = rng.binomial(z.size, noise.random_dropout_probability)
        drop.flat[rng.integers(0, z.size, size=count)] = True
    out[drop | ~valid | (out < camera.min_depth_m) | (out > camera.max_depth_m)] = 0.0
    return out


def gaussian_image(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Standard normal float32 image of ``shape``, determined by ``rng``'s next draw."""
    g = np.empty(shape, dtype=np.float32)
    cv2.setRNGSeed(int(rng.integers(1, 2**31 - 1)))
    cv2.randn(g, 0.0, 1.0)
    return g


def _edge_dropouts(z: np.ndarray, jump_m: float, width_px: int, probability: float,
                   rng: np.random.Generator) -> np.ndarray:
    """Boolean mask of the pixels whose return is lost at depth discontinuities: of each pair of
    4-neighbours whose depths differ by more than ``jump_m`` (a missing return counts as far),
    the farther one, dilated by ``width_px``, each lost with ``probability``."""
    drop = np.zeros(z.shape, dtype=bool)
    if probability <= 0:
        return drop
    far = np.where(z > 0, z, np.float32(1e6))
    edge = np.zeros(z.shape, dtype=np.uint8)
    for axis in (0, 1):
        dz = np.diff(far, axis=axis)
        lo = [slice(None), slice(None)]
        hi = [slice(None), slice(None)]
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        edge[tuple(hi)] |= dz > jump_m  # the second pixel is the farther
        edge[tuple(lo)] |= dz < -jump_m  # the first pixel is the farther
    edge[z <= 0] = 0  # already without a return
    if width_px > 0:
        edge = cv2.dilate(edge, np.ones((2 * width_px + 1, 2 * width_px + 1), np.uint8))
    idx = np.flatnonzero(edge)
    drop.flat[idx[rng.random(idx.size) < probability]] = True
    return drop


def apply_faults(color: np.ndarray, depth_m: np.ndarray, faults: CameraFaults,
                 rng: np.random.Generator) -> bool:
    """Inject ``faults`` into one frame in place; False when the frame is dropped (its images
    are then left untouched). Extra noise: N(0, extra_noise_m^2) on valid depth. Occluder: the
    patch becomes ``occluder_color`` with no depth return. Latency is the caller's to apply
    (`CameraFaults.latency_ns`). One uniform draw is taken per frame whatever the knobs, so the
    drop sequence of a seed does not depend on the other knobs."""
    if rng.random() < faults.drop_probability:
        return False
    if faults.extra_noise_m > 0:
        valid = depth_m > 0
        noisy = depth_m + np.float32(faults.extra_noise_m) * gaussian_image(depth_m.shape, rng)
        depth_m[valid] = np.maximum(noisy[valid], 0.0)
    if faults.occluder_px is not None:
        u0, v0, u1, v1 = faults.occluder_px
        color[v0:v1, u0:u1] = faults.occluder_color
        depth_m[v0:v1, u0:u1] = 0.0
    return True
