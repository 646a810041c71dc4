"""The rod's small value types: a clamp, and the status an update returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.rod_geometry import unit


@dataclass(frozen=True)
class Clamp:
    """Hold ``node`` at ``position_m`` (3,); with ``tangent`` (3,) also the rod's direction there
    (direction of increasing node index; normalised here)."""

    node: int
    position_m: np.ndarray
    tangent: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.position_m, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"clamp: expected a finite (3,) position_m, got {self.position_m!r}")
        object.__setattr__(self, "position_m", p)
        if self.tangent is not None:
            object.__setattr__(self, "tangent", unit(self.tangent, "clamp tangent"))


@dataclass(frozen=True)
class RodStatus:
    """Outcome of an update: Newton iterations taken, the largest remaining free force
    component [N], whether it is below the tolerance, the largest axial strain."""

    iterations: int
    residual_n: float
    converged: bool
    max_strain: float
