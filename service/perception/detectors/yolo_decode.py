"""YOLO output decoding: letterbox geometry, the v5 and v8 layouts, NMS, boxes back to the image.

Layouts of an exported detection head (one image, N anchors, C classes; boxes cx, cy, w, h in
letterboxed input pixels):

- YOLOv5: (1, N, 5 + C), rows [cx, cy, w, h, objectness, class scores...]; score =
  objectness × class score.
- YOLOv8: (1, 4 + C, N), columns [cx, cy, w, h, class scores...] (no objectness); score = the
  class score.

"auto" takes v8 when the output has fewer rows than columns (4 + C < N), else v5.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from service.perception.detectors.protocol import Detection

PAD_GRAY = 114


@dataclass(frozen=True)
class Letterbox:
    """Resize by ``scale`` keeping the aspect ratio, then pad by (pad_u, pad_v) [px] to a square:
    u_input = u_image * scale + pad_u."""

    scale: float
    pad_u: int
    pad_v: int
    size_px: int


def letterbox(color: np.ndarray, size_px: int) -> tuple[np.ndarray, Letterbox]:
    """The (size, size, 3) letterboxed image (gray 114 padding, centred) and its geometry."""
    h, w = color.shape[:2]
    scale = min(size_px / w, size_px / h)
    nw, nh = int(round(w * scale)), int(round(h * scale))
    pad_u, pad_v = (size_px - nw) // 2, (size_px - nh) // 2
    out = np.full((size_px, size_px, 3), PAD_GRAY, np.uint8)
    out[pad_v : pad_v + nh, pad_u : pad_u + nw] = cv2.resize(
        color, (nw, nh), interpolation=cv2.INTER_LINEAR
    )
    return out, Letterbox(scale, pad_u, pad_v, size_px)


def rows_of(output: np.ndarray, layout: str) -> tuple[np.ndarray, str]:
    """(N, K) rows of a raw output in either layout, and the layout used ("v5" or "v8")."""
    out = np.asarray(output, dtype=np.float32)
    out = out.reshape(out.shape[-2], out.shape[-1]) if out.ndim == 3 else out
    if out.ndim != 2:
        raise ValueError(f"expected a YOLO output (1, N, 5+C) or (1, 4+C, N), got {output.shape}")
    if layout == "auto":
        layout = "v8" if out.shape[0] < out.shape[1] else "v5"
    rows = out.T if layout == "v8" else out
    if rows.shape[1] < (6 if layout == "v5" else 5):
        raise ValueError(f"{layout} output needs at least one class, got shape {output.shape}")
    return rows, layout


def decode(
    output: np.ndarray,
    lb: Letterbox,
    image_wh: tuple[int, int],
    conf: float,
    iou: float,
    class_id: int | None = None,
    layout: str = "auto",
) -> list[Detection]:
    """Detections in image pixels, best first: score filter, class filter, NMS (cv2.dnn.NMSBoxes),
    letterbox inversion u = (u_input − pad_u) / scale, clipped to the image."""
    rows, layout = rows_of(output, layout)
    cls = rows[:, 5:] if layout == "v5" else rows[:, 4:]
    best = cls.argmax(axis=1)
    score = cls[np.arange(len(rows)), best]
    if layout == "v5":
        score = score * rows[:, 4]
    keep = (score >= conf) & np.isfinite(score) & np.isfinite(rows[:, :4]).all(axis=1)
    if class_id is not None:
        keep &= best == class_id
    r, s, c = rows[keep], score[keep], best[keep]
    if len(r) == 0:
        return []
    xywh = np.stack([r[:, 0] - r[:, 2] / 2, r[:, 1] - r[:, 3] / 2, r[:, 2], r[:, 3]], axis=1)
    idx = np.asarray(cv2.dnn.NMSBoxes(xywh.tolist(), s.tolist(), conf, iou), dtype=int).reshape(-1)
    w, h = image_wh
    found = []
    for i in idx[np.argsort(-s[idx])]:
        x0, y0, bw, bh = xywh[i]
        u0 = float(np.clip((x0 - lb.pad_u) / lb.scale, 0, w))
        v0 = float(np.clip((y0 - lb.pad_v) / lb.scale, 0, h))
        u1 = float(np.clip((x0 + bw - lb.pad_u) / lb.scale, 0, w))
        v1 = float(np.clip((y0 + bh - lb.pad_v) / lb.scale, 0, h))
        if u1 - u0 >= 1 and v1 - v0 >= 1:
            found.append(Detection((u0, v0, u1, v1), float(min(s[i], 1.0)), int(c[i])))
    return found
