"""A short history of the end effector's measured pose, to look it up at a cloud's stamp.

The cable model describes the tip at the time its cloud was captured (``cloud_stamp_ns``), up to
a few periods ago; T_ee_ct must pair it with the end effector's pose at that time, not now, or the
alignment servo chases its own motion (the latency of perception + modelling).
"""

from __future__ import annotations

from collections import deque

import numpy as np


class PoseHistory:
    """(stamp_ns, T_world_ee) of the last ``size`` periods; lookup by nearest stamp."""

    def __init__(self, size: int = 100) -> None:
        self._items: deque[tuple[int, np.ndarray]] = deque(maxlen=size)

    def append(self, stamp_ns: int, T_world_ee: np.ndarray) -> None:
        self._items.append((stamp_ns, T_world_ee))

    def clear(self) -> None:
        self._items.clear()

    def at(self, stamp_ns: int) -> np.ndarray | None:
        """The pose recorded nearest ``stamp_ns``; None when the history is empty or the stamp
        is older than everything kept (the caller treats that as stale)."""
        if not self._items or stamp_ns < self._items[0][0] - 20_000_000:
            return None
        best = min(self._items, key=lambda item: abs(item[0] - stamp_ns))
        return best[1]
