"""What each step of the cable stage costs: thread CPU per frame, by timing wrappers.

`StepTimer` replaces, while it is entered, the cable stage's functions (where their callers look
them up: a module's global or a class's attribute) by wrappers that add their thread CPU time
(``time.thread_time_ns``: the work of this thread alone, which load from other processes
disturbs less than wall time) to the current frame's sums. ``frame()`` starts a frame;
`StepTimer.summary` gives per step the median over the frames that ran it and how many did.
Steps nest (``find_cable`` holds the candidates, which hold the hysteresis): each figure
includes its inner steps. A wrapper costs about a microsecond a call.
"""

from __future__ import annotations

import functools
import importlib
import time
from collections import defaultdict

import numpy as np

#: (module, attribute path where the caller looks it up, the step's name), outermost first
STEPS = (
    ("service.perception.node", "mask_arm", "mask_arm (held: self-filter, held slab)"),
    ("service.perception.detectors.classical", "ClassicalCableDetector.find",
     "find_cable (2-D stages + depth tests)"),
    ("service.perception.cable_instances", "_small_image", "  the region's area average"),
    ("service.perception.cable_instances", "_candidates",
     "  candidates (hysteresis, skeleton, widths, links)"),
    ("service.perception.cable_instances", "hysteresis", "    thresholds + hysteresis"),
    ("service.perception.cable_instances", "_branches", "    skeleton and branches"),
    ("service.perception.cable_instances", "_judged", "  rules 5-6 per candidate"),
    ("service.perception.cable_instances", "CableChoice.mask", "the chosen cable's pixels"),
    ("service.perception.cable_cloud", "with_plug_pixels", "the held plug's pixels"),
    ("service.perception.cable_cloud", "cable_pixels", "the box's pixels (cable_pixels)"),
    ("service.perception.cable_cloud", "axis_points_world", "deprojection to world"),
    ("service.perception.cable_cloud", "held_stretch", "the held stretch"),
    ("service.perception.cable_cloud", "split_plug", "the plug (split_plug)"),
    ("service.perception.cable_cloud", "body_outline", "  the body's pinholes filled"),
)  # fmt: skip


class StepTimer:
    """Context manager: the cable stage's steps timed (see the module docstring)."""

    def __init__(self) -> None:
        self._frames: list[dict[str, int]] = []
        self._kinds: list[str] = []
        self._undo: list[tuple[object, str, object]] = []

    def frame(self, kind: str) -> None:
        """Start the next frame's sums; ``kind`` groups frames in `summary` (tracked, first,
        held)."""
        self._frames.append(defaultdict(int))
        self._kinds.append(kind)

    def __enter__(self) -> StepTimer:
        for module, path, name in STEPS:
            owner = importlib.import_module(module)
            *outer, attr = path.split(".")
            for part in outer:
                owner = getattr(owner, part)
            fn = owner.__dict__[attr] if isinstance(owner, type) else getattr(owner, attr)
            self._undo.append((owner, attr, fn))
            setattr(owner, attr, self._wrapped(fn, name))
        return self

    def __exit__(self, *exc) -> None:
        for owner, attr, fn in reversed(self._undo):
            setattr(owner, attr, fn)
        self._undo.clear()

    def _wrapped(self, fn, name: str):
        frames = self._frames

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            t0 = time.thread_time_ns()
            try:
                return fn(*args, **kwargs)
            finally:
                if frames:
                    frames[-1][name] += time.thread_time_ns() - t0

        return timed

    def summary(self, kind: str) -> list[tuple[str, float, int]]:
        """(step, median thread CPU [ms] per frame over the ``kind`` frames that ran it, those
        frames), in `STEPS`' order."""
        out = []
        frames = [f for f, k in zip(self._frames, self._kinds, strict=True) if k == kind]
        for _, _, name in STEPS:
            ns = [f[name] for f in frames if name in f]
            if ns:
                out.append((name, float(np.median(ns)) / 1e6, len(ns)))
        return out
