"""The JACO's three fingers as one jaw: closure over time, the grasp of the cable, the fingers.

The fingers' closure c runs from 0 (open) to 1 (closed) at a constant rate, taking
``travel_s`` (default 0.4 s: the JACO's fingers close in about half a second at full speed) for
the whole stroke. The jaws' centre is the end-effector origin; the fingers close along its y.
Half the gap between the jaws is ``(1 - c) * OPEN_HALF_GAP_M``.

Grasp: when the closing jaws reach the cable (the gap equals the cable's diameter), the world
checks whether a cable node lies within ``GRASP_RADIUS_M`` (1 cm) of the jaws' centre; if so the
cable is held: the fingers stop there (``holding``), and the world clamps that node, position and
tangent, fixed in the end-effector frame. Without a cable the fingers close fully. Opening
releases the cable at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Half the gap between the open jaws [m] (the 3-finger hand opens to ~9 cm at the tips).
OPEN_HALF_GAP_M = 0.045
#: A cable node this close to the jaws' centre is grasped [m].
GRASP_RADIUS_M = 0.01
#: Finger capsule radius [m] and length along the approach axis: from the palm (z = -0.07 in the
#: end-effector frame) to just past the jaws' centre (z = +0.015).
FINGER_RADIUS_M = 0.009
FINGER_Z_M = (-0.07, 0.015)


@dataclass
class Gripper:
    """Finger closure and grasp state (see the module docstring). ``stop_at`` is the closure where
    the fingers stopped on the cable, None when nothing is held."""

    travel_s: float = 0.4
    closure: float = 0.0
    closing: bool = False
    stop_at: float | None = None

    def __post_init__(self) -> None:
        if not (0.01 <= self.travel_s <= 10.0):
            raise ValueError(f"gripper travel time must be in [0.01, 10] s, got {self.travel_s!r}")

    @property
    def holding(self) -> bool:
        return self.stop_at is not None

    @property
    def moving(self) -> bool:
        end = (self.stop_at if self.stop_at is not None else 1.0) if self.closing else 0.0
        return abs(self.closure - end) > 1e-9

    def command(self, closed: bool) -> bool:
        """Start closing or opening. Returns True when this released a held cable."""
        released = self.holding and not closed
        if released:
            self.stop_at = None
        self.closing = bool(closed)
        return released

    def contact_closure(self, cable_radius_m: float) -> float:
        """The closure at which the jaws touch a cable of this radius."""
        return float(np.clip(1.0 - cable_radius_m / OPEN_HALF_GAP_M, 0.0, 1.0))

    def step(self, dt_s: float, cable_radius_m: float) -> bool:
        """Advance the fingers by ``dt_s``. Returns True when the closing jaws have just reached
        the cable's diameter: the caller then decides (with :meth:`grasp`) whether a cable is
        there."""
        rate = dt_s / self.travel_s
        if not self.closing:
            self.closure = max(0.0, self.closure - rate)
            return False
        end = self.stop_at if self.stop_at is not None else 1.0
        before = self.closure
        self.closure = min(end, self.closure + rate)
        c_contact = self.contact_closure(cable_radius_m)
        return self.stop_at is None and before < c_contact <= self.closure

    def grasp(self, cable_radius_m: float) -> None:
        """The jaws closed on the cable: stop there and hold."""
        self.stop_at = self.contact_closure(cable_radius_m)
        self.closure = self.stop_at

    def finger_capsules_ee(self) -> tuple[np.ndarray, np.ndarray]:
        """Finger segments in the end-effector frame: (3, 3) start and end points [m]. One
        finger (the thumb) on +y, two on -y, 3 cm apart along x."""
        half_gap = (1.0 - self.closure) * OPEN_HALF_GAP_M + FINGER_RADIUS_M
        y = np.array([half_gap, -half_gap, -half_gap])
        x = np.array([0.0, 0.015, -0.015])
        p0 = np.stack([x, y, np.full(3, FINGER_Z_M[0])], axis=1)
        p1 = np.stack([x, y, np.full(3, FINGER_Z_M[1])], axis=1)
        return p0, p1
