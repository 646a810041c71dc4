"""Sensor effects on an ideal depth image: distance-dependent noise, lost returns, range limits;
and the fault knobs of `sim.camera.CameraFaults` (extra noise, an occluding patch, drops).

All randomness comes from the numpy Generator passed in, so a seed fixes every frame. The sensor
noise takes windows of fixed banks of normal and uniform samples (`gaussian_from_bank`) and runs
as one fused pass over the pixels (`sim.render_noise_kernels`); the extra-noise
fault draws fresh images with OpenCV (`cv2.randn`, ~6x faster than numpy's normal at 640x480),
seeded from that Generator for each image (OpenCV's generator is per thread, so concurrent
cameras in worker threads do not disturb each other).
"""

from __future__ import annotations

import functools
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
    The input is not modified. The steps run fused in one pass over the pixels
    (`sim.render_noise_kernels`); the random draws are windows of fixed banks, taken from
    ``rng`` in a fixed order whatever the knobs.
    """
    from sim import render_noise_kernels as kernels

    noise = camera.noise
    z = np.ascontiguousarray(depth_m, dtype=np.float32)
    shape = z.shape
    gauss = gaussian_from_bank(shape, rng)
    u_fly, u_edge, u_random, u_surface = (_window(_uniform_bank, shape, rng) for _ in range(4))
    t_fly = _threshold(noise.flying_pixel_probability)
    near, far = z, z
    if t_fly > 0:
        near, far = _scratch("near", shape, np.float32), _scratch("far", shape, np.float32)
        kernels.near_far(z, near, far)
    t_edge = _threshold(noise.edge_dropout_probability)
    edge = _far_side_of_edges(z, noise.edge_jump_m, noise.edge_width_px) if t_edge else None
    t_dark = _threshold(noise.dark_dropout_probability)
    t_shiny = _threshold(noise.shiny_dropout_probability)
    gray = None
    if color is not None and (t_dark or t_shiny):
        color = np.ascontiguousarray(color, dtype=np.uint8)
        if color.shape != shape + (3,):
            raise ValueError(f"expected a colour image {shape + (3,)}, got {color.shape}")
        gray = cv2.cvtColor(color, cv2.COLOR_RGB2GRAY, dst=_scratch("gray", shape, np.uint8))
    else:
        t_dark = t_shiny = 0
    step = noise.disparity_step_per_m
    params = np.array(
        [
            noise.sigma0_m,
            noise.k_per_m,
            1.0 / step if step > 0 else 0.0,
            noise.quantum_m,
            camera.min_depth_m,
            camera.max_depth_m,
            noise.edge_jump_m,
            noise.flying_pixel_probability,
            t_fly,
            t_edge,
            _threshold(noise.random_dropout_probability),
            t_dark,
            t_shiny,
            noise.dark_gray,
            noise.shiny_gray,
        ]
    )
    out = np.empty_like(z)
    zeros = _zeros(shape)
    flat = [a.reshape(-1) for a in (z, near, far, gauss, u_fly, u_edge, u_random, u_surface)]
    masks = [(zeros if a is None else a).reshape(-1) for a in (edge, gray)]
    kernels.depth_noise(*flat, *masks, params, out.reshape(-1))  # type: ignore[call-arg]  # numba's Dispatcher
    return out


_ZEROS: dict[tuple[int, ...], np.ndarray] = {}
_SCRATCH = threading.local()


def _scratch(name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """A per-thread work image of ``shape`` (contents undefined), reused from frame to frame:
    a fresh 640x480 float32 image is above the allocator's mmap threshold, so every frame
    would map and page-fault it anew. Only for images that do not leave the noise pass."""
    cache = getattr(_SCRATCH, "images", None)
    if cache is None:
        cache = _SCRATCH.images = {}
    a = cache.get(name)
    if a is None or a.shape != shape or a.dtype != dtype:
        a = cache[name] = np.empty(shape, dtype)
    return a


def _zeros(shape: tuple[int, ...]) -> np.ndarray:
    """A read-only uint8 zero image of ``shape`` (the masks of switched-off effects)."""
    z = _ZEROS.get(shape)
    if z is None:
        z = np.zeros(shape, np.uint8)
        z.flags.writeable = False
        _ZEROS[shape] = z
    return z


def _threshold(probability: float) -> int:
    """A probability as a threshold on uint16 uniform draws (resolution 2^-16; 1.0 becomes
    65535/65536)."""
    return min(int(round(probability * 65536.0)), 65535)


def _far_side_of_edges(z: np.ndarray, jump_m: float, width_px: int) -> np.ndarray:
    """uint8 mask (255) of the far sides of depth discontinuities: a pixel deeper than one of
    its 4-neighbours by more than ``jump_m`` (a pixel without return is never one; one next to a
    pixel without return is, which frays the borders of missing regions as real sensors do),
    dilated by ``width_px`` (a square of 2 w + 1)."""
    from sim import render_noise_kernels as kernels

    edge = _scratch("edge", z.shape, np.uint8)
    kernels.far_side(z, jump_m, edge)
    if width_px > 0:
        edge = cv2.dilate(edge, _square(width_px), dst=_scratch("edge_wide", z.shape, np.uint8))
    return edge


@functools.cache
def _square(width_px: int) -> np.ndarray:
    """The (2 w + 1)-square structuring element of the edges' dilation."""
    return np.ones((2 * width_px + 1, 2 * width_px + 1), np.uint8)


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
    cv2.randn(g, 0.0, 1.0)  # type: ignore[call-overload]  # OpenCV's stubs want sequences for the mean and sigma
    return g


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
