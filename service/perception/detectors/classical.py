"""A cable detector that needs no training data: the thin, long, smooth curve of local contrast
(``service.perception.cable_instances``: black-hat / top-hat, thresholds per image, skeleton
instances split at junctions, chosen by continuity, width and shape, never by blob size).

``detect(color)`` runs the 2-D stages alone; ``find(frame, prior)`` adds the depth tests
(width against the cable's diameter at its depth, the workspace) and the previous frame's cable
(``prior``) for continuity. Each accepted candidate is a detection, best first, with its box
(the corridor around its skeleton) and its pixels (``Detection.mask``); score: 1 for the chosen
one, then the runner-ups' score relative to it.
"""

from __future__ import annotations

import numpy as np

from drivers.protocol import RGBDFrame
from service.perception.cable_instances import CableChoice, Candidate, find_cable
from service.perception.config import DetectorConfig
from service.perception.detectors.protocol import Detection

MAX_DETECTIONS = 3


class ClassicalCableDetector:
    """Local-contrast curve instances (see the module docstring)."""

    def __init__(self, cfg: DetectorConfig | None = None) -> None:
        self.cfg = cfg or DetectorConfig()

    def detect(self, color: np.ndarray) -> list[Detection]:
        if not isinstance(color, np.ndarray) or color.ndim != 3 or color.shape[2] != 3:
            return []
        return detections(color, find_cable(color, self.cfg))

    def find(self, frame: RGBDFrame, prior: Candidate | None = None) -> CableChoice:
        """The choice on a whole RGB-D frame (depth tests on, continuity with ``prior``, the
        previous frame's chosen cable)."""
        return find_cable(frame.color, self.cfg, frame.depth_m, frame.intrinsics, prior)


def detections(color: np.ndarray, choice: CableChoice) -> list[Detection]:
    """The accepted candidates of ``choice`` as detections, best first (box, score, mask)."""
    return list(iter_detections(color, choice))


def iter_detections(color: np.ndarray, choice: CableChoice):
    """:func:`detections` one at a time: each one's pixels are worked out when it is reached
    (the cable stage stops at the first that holds the cable and its plug)."""
    for _, det in iter_candidate_detections(color, choice):
        yield det


def iter_candidate_detections(color: np.ndarray, choice: CableChoice):
    """(candidate, its detection) pairs, as :func:`iter_detections`."""
    if not choice.found or choice.chosen is None:
        return
    top = choice.chosen.score
    for c in choice.candidates[:MAX_DETECTIONS]:
        if c.reason:
            return
        c = choice.told_apart(c)
        box = choice.box_uv(c)
        if box is None:
            continue
        score = float(min(1.0, c.score / top)) if top > 0 else 0.0
        mask = choice.mask(color, c, box)
        u0, v0, u1, v1 = (float(b) for b in box)
        yield c, Detection((u0, v0, u1, v1), score, 0, mask)
