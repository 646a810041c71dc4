"""A picture of the cable stage's decision: the chosen cable and every rejected candidate with
the reason it lost (for ``cableplug perceive cable --overlay`` and the real-image bench)."""

from __future__ import annotations

import cv2
import numpy as np

from service.perception.cable_instances import CableChoice

CHOSEN_RGB = (0, 220, 0)
REJECTED_RGB = (230, 40, 40)
ACCEPTED_RGB = (255, 200, 0)  # accepted but not chosen (a second cable)
MAX_LABELS = 12


def draw_choice(color: np.ndarray, choice: CableChoice) -> np.ndarray:
    """RGB uint8 copy of ``color`` with the chosen cable's pixels tinted green and its skeleton
    drawn, accepted runners-up in amber, the rejected candidates in red, each labelled with
    its reason (the longest MAX_LABELS), and the verdict at the top."""
    out = color.copy()
    h, w = out.shape[:2]
    scale = max(1.0, min(h, w) / 480.0)
    thick = max(1, int(round(scale)))
    if choice.found:
        m = choice.full_mask(color) > 0
        out[m] = (0.4 * out[m] + 0.6 * np.array(CHOSEN_RGB)).astype(np.uint8)
    labelled = 0
    for c in sorted(choice.candidates, key=lambda c: -c.length_px):
        paths = [np.round(p).astype(np.int32).reshape(-1, 1, 2) for p in c.paths()]
        if c is choice.chosen:
            cv2.polylines(out, paths, False, CHOSEN_RGB, thick)
            continue
        rgb = ACCEPTED_RGB if not c.reason else REJECTED_RGB
        cv2.polylines(out, paths, False, rgb, thick)
        if labelled < MAX_LABELS:
            labelled += 1
            longest = max(paths, key=len)
            u, v = longest[len(longest) // 2, 0]
            _text(out, c.reason or f"runner-up (score {c.score:.0f})", (int(u), int(v)), scale, rgb)
    verdict = "cable" if choice.found else choice.reason
    _text(out, verdict, (6, int(18 * scale)), scale, CHOSEN_RGB if choice.found else REJECTED_RGB)
    return out


def _text(img, text, org, scale, rgb) -> None:
    size = 0.4 * scale
    cv2.putText(img, text[:90], org, cv2.FONT_HERSHEY_SIMPLEX, size, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text[:90], org, cv2.FONT_HERSHEY_SIMPLEX, size, rgb, 1, cv2.LINE_AA)
