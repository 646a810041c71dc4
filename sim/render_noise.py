"""Sensor effects on an ideal depth image: distance-dependent noise, lost returns, range limits;
and the fault knobs of `sim.camera.CameraFaults` (extra noise, an occluding patch, drops).

All randomness comes from the numpy Generator passed in, so a seed fixes every frame. The sensor
noise takes windows of a fixed bank of normal samples (`gaussian_from_bank`); the extra-noise
fault draws fresh images with OpenCV (`cv2.randn`, ~6x faster than numpy's normal at 640x480),
seeded from that Generator for each image (OpenCV's generator is per thread, so concurrent
cameras in worker threads do not disturb each other).
"""

from __future__ import annotations

import threading

import cv2
import numpy as np

from sim.camera import CameraFaults, CameraModel


def apply_depth_noise(
    depth_m: np.ndarray,
    camera: CameraModel,
    rng: np.random.Generator,
    color: np.ndarray | None = None,
) -> np.ndarray:
    """A noisy copy of the ideal ``depth_m`` (H, W) float32 [m] (0 = no return) as
    ``camera.noise`` describes it:

    z' = z + sigma(z) * n,  sigma(z) = sigma0 + k z^2,  n ~ N(0, 1) per pixel,

    rounded to the sensor's depth unit; edge pixels (the far side of a depth jump, dilated)
    and a few random pixels lose their return; returns outside [min_depth_m, max_depth_m]
    become 0. With the real sensor's extras on (`DepthNoise`: flying pixels, disparity steps,
    dark and shiny surfaces; the last two need ``color``, the frame's RGB image) those too.
    The input is not modified. (Whole-image steps are OpenCV calls: numpy's
    temporaries cost more than the arithmetic at 640x480.)
    """
    noise = camera.noise
    z = np.ascontiguousarray(depth_m, dtype=np.float32)
    source = _flying_pixels(z, noise, rng) if noise.flying_pixel_probability > 0 else z
    if noise.sigma0_m > 0 or noise.k_per_m > 0:
        sigma = cv2.multiply(source, source, scale=noise.k_per_m)
        sigma += np.float32(noise.sigma0_m)
        out = cv2.add(cv2.multiply(sigma, gaussian_from_bank(z.shape, rng)), source)
    else:
        out = source.copy()
    if noise.disparity_step_per_m > 0:  # 1 / (q z) rounded to whole steps, back to depth
        inv_q = 1.0 / noise.disparity_step_per_m
        steps = cv2.divide(inv_q, out)  # 0 where out is 0 (OpenCV's division by zero)
        np.rint(steps, out=steps)
        out = cv2.divide(inv_q, steps)
    if noise.quantum_m > 0:
        out *= np.float32(1.0 / noise.quantum_m)
        np.rint(out, out=out)
        out *= np.float32(noise.quantum_m)
    keep = cv2.inRange(out, camera.min_depth_m, camera.max_depth_m)  # uint8 0 / 255
    cv2.bitwise_and(keep, cv2.compare(z, 0.0, cv2.CMP_GT), dst=keep)
    if noise.edge_dropout_probability > 0:
        lost = _far_side_of_edges(z, noise.edge_jump_m, noise.edge_width_px)
        cv2.bitwise_and(lost, _chance(noise.edge_dropout_probability, z.shape, rng), dst=lost)
        cv2.bitwise_and(keep, cv2.bitwise_not(lost), dst=keep)
    if noise.random_dropout_probability > 0:
        lost = _chance(noise.random_dropout_probability, z.shape, rng)
        cv2.bitwise_and(keep, cv2.bitwise_not(lost), dst=keep)
    if color is not None and (
        noise.dark_dropout_probability > 0 or noise.shiny_dropout_probability > 0
    ):
        g = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2GRAY)
        for p, surface in (
            (noise.dark_dropout_probability, cv2.compare(g, noise.dark_gray, cv2.CMP_LT)),
            (noise.shiny_dropout_probability, cv2.compare(g, noise.shiny_gray, cv2.CMP_GE)),
        ):
            if p > 0:
                lost = cv2.bitwise_and(surface, _chance(p, z.shape, rng))
                cv2.bitwise_and(keep, cv2.bitwise_not(lost), dst=keep)
    result = np.zeros_like(out)
    cv2.copyTo(out, keep, result)
    return result


_BANK_SIZE = 1 << 22


class _Bank:
    """A fixed, read-only block of random samples, made once per process from a fixed seed."""

    def __init__(self, make):
        self._make = make
        self._data: np.ndarray | None = None
        self._lock = threading.Lock()

    def get(self, n: int) -> np.ndarray:
        if self._data is None or self._data.size < 2 * n:
            with self._lock:
                if self._data is None or self._data.size < 2 * n:
                    data = self._make(max(_BANK_SIZE, 4 * n))
                    data.flags.writeable = False
                    self._data = data
        return self._data


_gauss_bank = _Bank(lambda n: gaussian_image((n, 1), np.random.default_rng(20240601)).ravel())
_uniform_bank = _Bank(
    lambda n: np.random.default_rng(20240602).integers(0, 65536, size=n, dtype=np.uint16)
)


def _window(bank: _Bank, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    n = int(np.prod(shape))
    data = bank.get(n)
    offset = int(rng.integers(0, data.size - n))
    return data[offset : offset + n].reshape(shape)


def gaussian_from_bank(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A standard normal float32 image of ``shape`` (read-only): a window at a random offset
    (``rng``'s next draw) into a fixed bank of 4 Mi independent N(0, 1) samples. Within a frame
    the samples are independent; two frames see shifted windows of the same bank, so a pixel's
    noise still differs from frame to frame (unless two offsets coincide: p ~ 1e-7 a pair).
    Drawing fresh 640x480 normals would cost ~1.5 ms a frame; this costs nothing. Uniform draws
    (dropouts) come from a bank of uint16 the same way."""
    return _window(_gauss_bank, shape, rng)


def gaussian_image(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Standard normal float32 image of ``shape``, determined by ``rng``'s next draw."""
    g = np.empty(shape, dtype=np.float32)
    cv2.setRNGSeed(int(rng.integers(1, 2**31 - 1)))
    cv2.randn(g, 0.0, 1.0)
    return g


_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
_SQUARE = np.ones((3, 3), np.uint8)


def _flying_pixels(z: np.ndarray, noise, rng: np.random.Generator) -> np.ndarray:
    """A copy of ``z`` whose depth-edge pixels (3x3 neighbourhood spanning more than
    ``edge_jump_m`` and 5 % of the depth between returns) take, with
    ``flying_pixel_probability``, a depth uniform between the nearest and the farthest of their
    neighbourhood (computed on the edge pixels only: a few percent of the image)."""
    near = cv2.erode(z, _SQUARE, borderType=cv2.BORDER_REPLICATE)
    far = cv2.dilate(z, _SQUARE, borderType=cv2.BORDER_REPLICATE)
    span = cv2.subtract(far, near)
    # a jump, not a steep surface: more than edge_jump_m and 5 % of the depth
    threshold = cv2.scaleAdd(near, 0.05, np.full_like(near, noise.edge_jump_m))
    mask = cv2.bitwise_and(
        cv2.compare(span, threshold, cv2.CMP_GT), cv2.compare(near, 0.0, cv2.CMP_GT)
    )
    points = cv2.findNonZero(mask)  # (N, 2) x, y; much faster than np.flatnonzero here
    if points is None:
        return z
    points = points.reshape(-1, 2)
    edge = points[:, 1].astype(np.intp) * z.shape[1] + points[:, 0]
    u = _window(_uniform_bank, (1, edge.size), rng).ravel() * (1.0 / 65536.0)
    chosen = edge[u < noise.flying_pixel_probability]
    mix = (u[u < noise.flying_pixel_probability] / noise.flying_pixel_probability).astype(
        np.float32
    )  # uniform in [0, 1) again, given the choice
    out = z.copy()
    out.reshape(-1)[chosen] = near.reshape(-1)[chosen] + mix * span.reshape(-1)[chosen]
    return out


def _far_side_of_edges(z: np.ndarray, jump_m: float, width_px: int) -> np.ndarray:
    """uint8 mask (255) of the far sides of depth discontinuities: a pixel deeper than one of
    its 4-neighbours by more than ``jump_m`` (a pixel without return is never one; one next to a
    pixel without return is, which frays the borders of missing regions as real sensors do),
    dilated by ``width_px`` (a square of 2 w + 1)."""
    nearest = cv2.erode(z, _CROSS, borderType=cv2.BORDER_REPLICATE)
    edge = cv2.compare(cv2.subtract(z, nearest), jump_m, cv2.CMP_GT)
    if width_px > 0:
        edge = cv2.dilate(edge, np.ones((2 * width_px + 1, 2 * width_px + 1), np.uint8))
    return edge


def _chance(probability: float, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """uint8 mask (255) of pixels drawn independently with ``probability`` (resolution 2^-16),
    from a window of the uniform bank."""
    u = _window(_uniform_bank, shape, rng)
    return cv2.compare(u, float(round(probability * 65536.0)), cv2.CMP_LT)


def apply_faults(
    color: np.ndarray, depth_m: np.ndarray, faults: CameraFaults, rng: np.random.Generator
) -> bool:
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
