"""Capsules that did not move: drawn once into a cached background, like the static layer.

The arm often stands still while the cable sways (or the cable lies still while the arm moves);
a frame then only needs the capsules that moved. Per camera and static scene, `StillLayers`
remembers the previous frame's capsules; when the same set of capsules has stayed unchanged
(bit for bit: ends, radius, colour, gloss) over two frames, it draws them once into a copy of
the static layer (the background) and keeps it while they stay unchanged; each frame then draws
only the other capsules over that background, with the same z-test.

What is exact: depth and labels (nearest hit wins, in any order) and, in the clean scene, the
colour. In a dressed scene a moving capsule's anti-aliased edge is blended over the background
pixel, which may already blend a still capsule's edge (a full render keeps the single largest
coverage): the two differ only on pixels where the silhouettes of a still and a moving capsule
overlap.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from sim.render_capsules import draw_capsule_subset
from sim.render_rays import CameraRays
from sim.render_scene import SceneGeometry
from sim.render_static import StaticLayer


@dataclass(frozen=True, eq=False)
class _Entry:
    """prev: the previous frame's capsule rows; prev_still: which of them had not moved since
    the frame before; still / still_rows / layer: the background's capsules and the layer
    (None: no background)."""

    prev: np.ndarray
    prev_still: np.ndarray | None
    still: np.ndarray | None = None
    still_rows: np.ndarray | None = None
    layer: StaticLayer | None = None


def capsule_rows(scene: SceneGeometry) -> np.ndarray:
    """(M, 11) float64: p0, p1, radius, colour, gloss of every capsule (what a capsule's pixels
    depend on), for bitwise comparison across frames."""
    m = len(scene.capsules_p0)
    gloss = np.zeros(m) if scene.capsules_gloss is None else scene.capsules_gloss
    return np.column_stack(
        [
            scene.capsules_p0,
            scene.capsules_p1,
            scene.capsules_radius_m,
            scene.capsules_color.astype(np.float64),
            gloss,
        ]
    )


class StillLayers:
    """The backgrounds (static layer + still capsules) of up to ``size`` (camera, static scene)
    keys; ``builds`` counts the backgrounds drawn."""

    def __init__(self, size: int = 8):
        self._size = size
        self._entries: dict[tuple, _Entry] = {}
        self._lock = threading.Lock()
        self.builds = 0

    def background(
        self, key: tuple, scene: SceneGeometry, rays: CameraRays, static: StaticLayer
    ) -> tuple[StaticLayer, np.ndarray]:
        """(layer to draw on, indices of the capsules still to draw)."""
        rows = capsule_rows(scene)
        m = len(rows)
        with self._lock:
            entry = self._entries.get(key)
        everything = np.arange(m)
        if entry is None or entry.prev.shape != rows.shape:
            self._put(key, _Entry(rows, None))
            return static, everything
        same = np.all(entry.prev == rows, axis=1)
        if (
            entry.layer is not None
            and entry.still is not None
            and entry.still_rows is not None
            and np.array_equal(rows[entry.still], entry.still_rows)
        ):
            self._put(key, _Entry(rows, same, entry.still, entry.still_rows, entry.layer))
            return entry.layer, np.flatnonzero(~_mask(entry.still, m))
        persisted = entry.prev_still is not None and np.array_equal(same, entry.prev_still)
        if not (persisted and same.any()):
            self._put(key, _Entry(rows, same))
            return static, everything
        still = np.flatnonzero(same)
        layer = _draw_background(scene, still, rays, static)
        with self._lock:
            self.builds += 1
        self._put(key, _Entry(rows, same, still, rows[still].copy(), layer))
        return layer, np.flatnonzero(~same)

    def _put(self, key: tuple, entry: _Entry) -> None:
        with self._lock:
            if key not in self._entries and len(self._entries) >= self._size:
                self._entries.pop(next(iter(self._entries)))
            self._entries[key] = entry


def _mask(index: np.ndarray, m: int) -> np.ndarray:
    out = np.zeros(m, dtype=bool)
    out[index] = True
    return out


def _draw_background(
    scene: SceneGeometry, still: np.ndarray, rays: CameraRays, static: StaticLayer
) -> StaticLayer:
    color, depth, zbuf = static.color.copy(), static.depth_m.copy(), static.zbuf_m.copy()
    label = static.label.copy()
    draw_capsule_subset(scene, still, rays, color, depth, zbuf, label, static.zbuf_m)
    return StaticLayer(color, depth, zbuf, label)
