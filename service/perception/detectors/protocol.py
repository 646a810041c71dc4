"""What every cable detector gives: boxes with scores, best first."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


class DetectorError(RuntimeError):
    """A detector that cannot be set up (a missing or unreadable model); raised at setup only."""


@dataclass(frozen=True)
class Detection:
    """box_uv: (u0, v0, u1, v1) [px] in the input image, u0 < u1, v0 < v1 (u1, v1 exclusive);
    score in [0, 1]; class_id: the model's class (0 for the classical detector); mask: the
    cable's pixels in the box (uint8 0/255, the box's integer size) when the detector knows
    them (the classical one does), else None: the cable stage then takes the box's dark pixels."""

    box_uv: tuple[float, float, float, float]
    score: float
    class_id: int = 0
    mask: np.ndarray | None = field(default=None, compare=False, repr=False)


@runtime_checkable
class CableDetector(Protocol):
    """Finds the cable in an RGB uint8 (H, W, 3) image. Never raises for image content: an image
    without a cable gives an empty list."""

    def detect(self, color: np.ndarray) -> list[Detection]:
        """Detections, best first."""
        ...
