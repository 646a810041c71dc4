"""Rendering of the simulated RGB-D cameras from the world's true geometry.

    color, depth_m = render(scene, camera)                  # ideal frame
    depth_m = apply_depth_noise(depth_m, camera, rng)       # what a D435 / Kinect would report

`render` returns the ideal color image (H, W, 3) uint8 RGB and depth (H, W) float32: metres
along the optical axis of the first surface on each pixel's ray, 0 where the ray meets nothing.
The wall is light, socket faces lighter with dark recessed holes (a hole pixel returns the depth
of the bore's wall or bottom, behind the face), capsules (cable, plug, gripper, links) carry
their own colors, with headlight Lambert shading that keeps light surfaces light and dark ones
dark.

How it is fast: the static layer (wall, sockets, floor, and in a cluttered room the furniture,
lamp-lit textured wall and second cable) of a fixed camera never changes, so it is ray cast once
per (camera, static scene) and cached (`Renderer`, a small LRU; a camera that moves, such as the
eye-in-hand wrist camera, is a new key); capsules that stayed unchanged over two frames (the arm
at rest, a cable lying still) are drawn once more into a cached background (`sim.render_still`);
each frame copies that and ray casts the capsules that moved analytically inside their
projected boxes only (`sim.render_capsules`, numba kernels in `sim.render_kernels`). A
module-level renderer serves `render`; it is safe to call from several threads (the caches are
dicts guarded by locks; frames are independent arrays).

Modules: `sim.camera` (camera models, noise and fault knobs), `sim.render_scene` (scene
geometry), `sim.render_rays`, `sim.render_static`, `sim.render_capsules` (the casts),
`sim.render_still` (the still capsules' background), `sim.render_noise` (sensor noise and
faults, `sim.render_noise_kernels`).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

import numpy as np

from sim.camera import CameraModel
from sim.render_capsules import draw_capsule_subset
from sim.render_dressing import (
    DISTRACTOR_LABELS,
    LABEL_CLUTTER_CABLE,
    LABEL_FURNITURE,
    LABEL_PLATE,
    LABEL_WALL_BOX,
    Dressing,
)
from sim.render_noise import apply_depth_noise
from sim.render_rays import CameraRays
from sim.render_room import render_room
from sim.render_scene import SceneGeometry, SceneGeometryError, SocketGeometry
from sim.render_static import (
    LABEL_FLOOR,
    LABEL_HOLE,
    LABEL_NONE,
    LABEL_SOCKET_FACE,
    LABEL_WALL,
    StaticLayer,
    render_static,
)
from sim.render_still import StillLayers

__all__ = [
    "DISTRACTOR_LABELS",
    "LABEL_CLUTTER_CABLE",
    "LABEL_FURNITURE",
    "LABEL_PLATE",
    "LABEL_WALL_BOX",
    "Dressing",
    "LABEL_FLOOR",
    "LABEL_HOLE",
    "LABEL_NONE",
    "LABEL_SOCKET_FACE",
    "LABEL_WALL",
    "Renderer",
    "SceneGeometry",
    "SceneGeometryError",
    "SocketGeometry",
    "apply_depth_noise",
    "render",
    "render_with_labels",
]


class Renderer:
    """Renders scenes for any number of cameras, caching per camera its rays and static layer.

    cache_size: how many (camera, static scene) layers to keep (each ~2.5 MB at 640x480).
    """

    def __init__(self, cache_size: int = 8):
        self._cache_size = cache_size
        self._rays: dict[int, tuple[CameraModel, CameraRays]] = {}
        self._static: OrderedDict[tuple, StaticLayer] = OrderedDict()
        self._lock = threading.Lock()
        self._still = StillLayers(cache_size)
        self.static_builds = 0

    def render(
        self, scene: SceneGeometry, camera: CameraModel, labels: bool = False
    ) -> tuple[Any, ...]:
        """(color, depth_m) or, with ``labels``, (color, depth_m, label): label (H, W) int16 is
        the capsule index where a capsule is seen, else one of the LABEL_* constants."""
        rays = self._rays_of(camera)
        static = self._static_of(scene, rays)
        layer, moving = self._still.background(
            (rays.key(), scene.static_key()), scene, rays, static
        )
        color = layer.color.copy()
        depth = layer.depth_m.copy()
        label = layer.label.copy() if labels else None
        zbuf = layer.zbuf_m.copy()
        draw_capsule_subset(scene, moving, rays, color, depth, zbuf, label, layer.zbuf_m)
        return (color, depth, label) if labels else (color, depth)

    @property
    def still_builds(self) -> int:
        """How many backgrounds of still capsules were drawn (`sim.render_still`)."""
        return self._still.builds

    def _rays_of(self, camera: CameraModel) -> CameraRays:
        entry = self._rays.get(id(camera))
        if entry is None or entry[0] is not camera:  # id reuse after garbage collection
            entry = (camera, CameraRays.of(camera))
            with self._lock:
                if len(self._rays) > 4 * self._cache_size:
                    self._rays.clear()
                self._rays[id(camera)] = entry
        return entry[1]

    def _static_of(self, scene: SceneGeometry, rays: CameraRays) -> StaticLayer:
        key = (rays.key(), scene.static_key())
        with self._lock:
            layer = self._static.get(key)
            if layer is not None:
                self._static.move_to_end(key)
                return layer
        layer = render_static(scene, rays) if scene.dressing is None else render_room(scene, rays)
        with self._lock:
            self.static_builds += 1
            self._static[key] = layer
            while len(self._static) > self._cache_size:
                self._static.popitem(last=False)
        return layer


_DEFAULT = Renderer()


def render(scene: SceneGeometry, camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Ideal color (H, W, 3) uint8 RGB and depth (H, W) float32 metres along the optical axis
    (0 = no return) of ``scene`` seen by ``camera`` (no noise, no range limits, no faults)."""
    color, depth = _DEFAULT.render(scene, camera)
    return color, depth


def render_with_labels(scene: SceneGeometry, camera: CameraModel):
    """(color, depth_m, label) as `Renderer.render` with labels: ground truth for tests and
    benchmarks (which pixels are cable), never for the service."""
    return _DEFAULT.render(scene, camera, labels=True)
