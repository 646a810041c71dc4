"""A room's dressing: what a cluttered scene adds to the clean wall, and how the room is lit.

A `Dressing` is static data attached to a `sim.render_scene.SceneGeometry` (``dressing=``):

- ``boxes``: axis-aligned boxes (furniture on the floor, wall boxes, switch and socket plates
  and their dark slots), each with its colour and label (``LABEL_FURNITURE`` ...);
- ``cable_*``: a second, static cable (capsules) that is not the task's;
- the wall's colour, low-frequency texture and stains, the floor (its height and colour);
- the light: a ceiling lamp (``light_m``, ``light_radius_m`` for soft shadows) that lights the
  wall, the floor and the boxes (shadows of the furniture are baked into world-space light maps
  once per dressing), and the key-light direction, gloss and edge coverage of the capsules;
- the camera's look: per-channel gains (white balance x exposure) and a tone curve applied to
  the final image.

A scene without dressing renders as the clean scene always did (flat colours, headlight
shading, no tone curve). ``key()`` identifies the dressing for the static-layer cache.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

T = TypeVar("T")

#: Labels of the dressing's surfaces (the clean scene's are -1..-5, capsules 0..M-1).
LABEL_FURNITURE, LABEL_WALL_BOX, LABEL_PLATE, LABEL_CLUTTER_CABLE = -6, -7, -8, -9
DISTRACTOR_LABELS = (LABEL_FURNITURE, LABEL_WALL_BOX, LABEL_PLATE, LABEL_CLUTTER_CABLE)

_ids = itertools.count(1)


@dataclass(frozen=True, eq=False)
class BoxGeometry:
    """An axis-aligned box from ``min_m`` to ``max_m`` (world, metres); ``color`` RGB 0..255
    (its albedo), ``label`` one of the LABEL_* constants, ``gloss`` 0..1 (a specular sheen)."""

    min_m: np.ndarray
    max_m: np.ndarray
    color: tuple[int, int, int]
    label: int
    gloss: float = 0.0

    def __post_init__(self) -> None:
        lo = np.asarray(self.min_m, dtype=float).reshape(3)
        hi = np.asarray(self.max_m, dtype=float).reshape(3)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError(f"expected a box with finite min_m < max_m, got {lo}, {hi}")
        object.__setattr__(self, "min_m", lo)
        object.__setattr__(self, "max_m", hi)


@dataclass(frozen=True)
class Stain:
    """A soft darker (factor < 1) or lighter spot on the wall at (x, z) [m], of ``sigma_m``."""

    x_m: float
    z_m: float
    sigma_m: float
    factor: float


@dataclass(frozen=True, eq=False)
class Dressing:
    """See the module docstring. Colours RGB 0..255. The camera: ``flare`` (veiling glare, the
    light scattered in the lens that lifts dark pixels) is added, the gains multiply the
    channels, then the tone curve: ``out = 255 (clip(g (in + flare) / 255 - black, 0, 1) /
    (1 - black)) ** gamma``."""

    boxes: tuple[BoxGeometry, ...] = ()
    cable_p0: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cable_p1: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cable_radius_m: float = 0.003
    cable_color: tuple[int, int, int] = (30, 30, 32)
    wall_color: tuple[int, int, int] = (225, 224, 220)
    wall_texture: tuple[tuple[float, float, float, float], ...] = ()  # (kx, kz, phase, amp)
    stains: tuple[Stain, ...] = ()
    floor_z: float | None = None
    floor_color: tuple[int, int, int] = (150, 150, 148)
    light_m: tuple[float, float, float] = (0.0, 0.2, 2.2)
    light_radius_m: float = 0.25
    ambient: float = 0.45
    key_light_dir: tuple[float, float, float] = (0.3, 0.5, 0.8)
    cable_gloss: float = 0.35
    gains: tuple[float, float, float] = (1.0, 1.0, 1.0)
    black: float = 0.0
    flare: float = 0.0
    gamma: float = 1.0
    grain: float = 1.5
    seed: int = 0
    id: int = field(default_factory=lambda: next(_ids))
    _maps: dict = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __post_init__(self) -> None:
        p0 = np.asarray(self.cable_p0, dtype=float).reshape(-1, 3)
        p1 = np.asarray(self.cable_p1, dtype=float).reshape(-1, 3)
        if p0.shape != p1.shape or not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))):
            raise ValueError("expected finite cable_p0 and cable_p1 of the same shape (N, 3)")
        object.__setattr__(self, "cable_p0", p0)
        object.__setattr__(self, "cable_p1", p1)

    def key(self) -> tuple:
        return ("dressing", self.id)

    def wall_albedo(self, x_m: np.ndarray, z_m: np.ndarray) -> np.ndarray:
        """Wall colour (..., 3) float at wall points (x, z): base colour x texture x stains."""
        f = np.ones(np.broadcast(x_m, z_m).shape)
        for kx, kz, phase, amp in self.wall_texture:
            f += amp * np.sin(kx * x_m + kz * z_m + phase)
        for s in self.stains:
            g = np.exp(-((x_m - s.x_m) ** 2 + (z_m - s.z_m) ** 2) / (2 * s.sigma_m**2))
            f *= 1.0 + (s.factor - 1.0) * g
        return f[..., None] * np.asarray(self.wall_color, dtype=float)

    def tone_lut(self) -> np.ndarray:
        """(1, 256, 3) uint8: the camera's white balance, exposure and tone curve per channel."""
        lut = self._maps.get("lut")
        if lut is None:
            x = (np.arange(256, dtype=float)[:, None] + self.flare) / 255.0 * np.asarray(self.gains)
            y = np.clip(x - self.black, 0.0, 1.0) / (1.0 - self.black)
            lut = np.clip(np.rint(255.0 * y**self.gamma), 0, 255).astype(np.uint8)[None]
            self._maps["lut"] = lut
        return lut

    def light_map(self, name: str, build: Callable[[], T]) -> T:
        """A cached world-space light map (built once per dressing by ``build()``)."""
        with self._lock:
            m = self._maps.get(name)
            if m is None:
                m = build()
                self._maps[name] = m
        return m
