"""Compile (or load from numba's cache) the renderer's and the noise's kernels, for the types the
simulated cameras pass: the bootstrap runs ``main()`` so that no test or simulator pays the
compile. Apart from the kernels' modules, which the renderer imports."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from drivers.protocol import Intrinsics
from sim.camera import D435_DISPARITY_STEP_PER_M, D435_NOISE, NO_NOISE, wrist_camera
from sim.render import render
from sim.render_example import example_scene
from sim.render_noise import apply_depth_noise


def warm_up_noise() -> None:
    """The noise passes' kernels (both noise models, with and without a colour image)."""
    camera = wrist_camera(noise=D435_NOISE.realistic(D435_DISPARITY_STEP_PER_M))
    z = np.ones((8, 8), np.float32)
    z[:, :4] = 0.5
    rng = np.random.default_rng(0)
    for cam in (camera, replace(camera, noise=D435_NOISE)):
        apply_depth_noise(z, cam, rng, np.zeros((8, 8, 3), np.uint8))
        apply_depth_noise(z, cam, rng)


def warm_up() -> None:
    """The renderer's kernels (a dressed and a clean scene on a tiny camera), then the noise's."""
    cam = replace(
        wrist_camera(noise=NO_NOISE),
        intrinsics=Intrinsics(width=32, height=24, fx=30.0, fy=30.0, cx=15.5, cy=11.5),
    )
    for dressed in (True, False):
        render(example_scene(dressed=dressed), cam)
    warm_up_noise()


def main() -> int:
    """Fill numba's cache and say how long it took."""
    t0 = time.perf_counter()
    warm_up()
    print(f"renderer kernels ready in {time.perf_counter() - t0:.1f} s (numba cache)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
