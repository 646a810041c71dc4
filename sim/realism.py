"""Photometric statistics that compare simulated frames with real camera frames.

The same measurement runs on both, so that the comparison does not depend on labels the real
frames lack:

- ``thin_dark_mask``: pixels of thin dark structures (cables): the morphological black-hat of
  the grey image (closing minus image, an ellipse of ``KERNEL_PX``) at least ``CONTRAST`` grey
  levels deep, in 8-connected components long (``MIN_LENGTH_PX``) and elongated (box diagonal
  squared over area >= ``MIN_ELONGATION``; a tube of length L and width w has ~L / w): a cable,
  not a blob;
- ``frame_stats``: the median grey of those pixels, the wall's brightness (the 90th percentile of
  the image), and the fraction of dark pixels (grey <= ``DARK_GRAY``) that are not thin
  structures (the dark furniture, shadows, a bag: what a fixed dark threshold would take for the
  cable). With ground truth (a simulated frame's cable mask) the same figures are computed over
  the true cable pixels too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

KERNEL_PX = 15
CONTRAST = 40
MIN_LENGTH_PX = 60
MIN_ELONGATION = 8.0
DARK_GRAY = 60


@dataclass(frozen=True)
class FrameStats:
    """Figures of one frame (grey levels 0..255; None where there is nothing to measure)."""

    cable_median_gray: float | None
    cable_pixels: int
    wall_p90_gray: float
    dark_not_cable_fraction: float | None
    true_cable_median_gray: float | None = None
    true_dark_not_cable_fraction: float | None = None


def gray(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def thin_dark_mask(g: np.ndarray) -> np.ndarray:
    """bool mask of thin dark structures of a grey image (module docstring)."""
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (KERNEL_PX, KERNEL_PX))
    blackhat = cv2.morphologyEx(g, cv2.MORPH_BLACKHAT, kernel)
    m = (blackhat >= CONTRAST).astype(np.uint8)
    n, lab, st, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    w, h, area = st[:, 2], st[:, 3], st[:, 4]
    diagonal2 = w.astype(float) ** 2 + h.astype(float) ** 2
    keep = (np.maximum(w, h) >= MIN_LENGTH_PX) & (diagonal2 >= MIN_ELONGATION * area)
    keep[0] = False
    return keep[lab]


def frame_stats(rgb: np.ndarray, true_cable: np.ndarray | None = None) -> FrameStats:
    """`FrameStats` of an RGB uint8 frame; ``true_cable``: bool mask of the cable(s) if known."""
    g = gray(rgb)
    mask = thin_dark_mask(g)
    dark = g <= DARK_GRAY
    out: dict[str, Any] = dict(
        cable_median_gray=float(np.median(g[mask])) if mask.any() else None,
        cable_pixels=int(mask.sum()),
        wall_p90_gray=float(np.percentile(g, 90)),
        dark_not_cable_fraction=float((dark & ~mask).sum() / dark.sum()) if dark.any() else None,
    )
    if true_cable is not None:
        out["true_cable_median_gray"] = (
            float(np.median(g[true_cable])) if true_cable.any() else None
        )
        out["true_dark_not_cable_fraction"] = (
            float((dark & ~true_cable).sum() / dark.sum()) if dark.any() else None
        )
    return FrameStats(**out)


def sim_cable_on_wall(scene, camera, cable_labels: range) -> tuple[np.ndarray, np.ndarray]:
    """(rgb, mask) of a simulated frame: its ideal colour image (tone and all) and the pixels
    of the task's cable (labels ``cable_labels``) whose background is the wall (the static
    layer's label under them; the cable over furniture or the floor is left out)."""
    from dataclasses import replace as _replace

    from sim.render import LABEL_WALL, render_with_labels

    rgb, _, label = render_with_labels(scene, camera)
    bare = _replace(
        scene,
        capsules_p0=scene.capsules_p0[:0],
        capsules_p1=scene.capsules_p1[:0],
        capsules_radius_m=scene.capsules_radius_m[:0],
        capsules_color=scene.capsules_color[:0],
        capsules_gloss=None,
    )
    _, _, under = render_with_labels(bare, camera)
    cable = (label >= cable_labels.start) & (label < cable_labels.stop)
    return rgb, cable & (under == LABEL_WALL)


def real_frames_stats(folder) -> list[tuple[str, FrameStats]]:
    """`frame_stats` of every PNG in ``folder`` (real camera frames, BGR files)."""
    from pathlib import Path

    out = []
    for path in sorted(Path(folder).glob("*.png")):
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is not None:
            out.append((path.name, frame_stats(bgr[:, :, ::-1].copy())))
    return out
