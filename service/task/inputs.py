"""What the task watches: the latest socket pose, cable model and arm state, with freshness."""

from __future__ import annotations

from typing import Any

import numpy as np

from schemas.messages import ArmState, CableModel, SocketPose
from service.clock import NS_PER_S, Clock


class TaskInputs:
    """Latest-value readers of `perception/socket`, `model/cable`, `arm/state`."""

    def __init__(self, bus: Any, clock: Clock, max_age_s: float) -> None:
        self.clock = clock
        self.max_age_s = max_age_s
        self.socket = bus.latest("perception/socket", SocketPose)
        self.model = bus.latest("model/cable", CableModel)
        self.arm = bus.latest("arm/state", ArmState)

    def age_s(self, stamp_ns: int) -> float:
        return (self.clock.now_ns() - stamp_ns) / NS_PER_S

    def fresh_model(self, after_ns: int = 0) -> CableModel | None:
        """The latest valid model whose cloud is fresh and newer than ``after_ns``, or None."""
        m = self.model.get()
        if m is None or not m.valid or m.T_world_tip is None:
            return None
        if m.cloud_stamp_ns < after_ns or self.age_s(m.cloud_stamp_ns) > self.max_age_s:
            return None
        return m

    def fresh_arm(self) -> ArmState | None:
        a = self.arm.get()
        if a is None or self.age_s(a.header.stamp_ns) > self.max_age_s:
            return None
        return a

    async def wait_arm(self, timeout_s: float, after_ns: int = 0) -> ArmState | None:
        """Wait (service time) for an arm state stamped after ``after_ns``."""
        deadline = self.clock.now_ns() + int(timeout_s * NS_PER_S)
        while True:
            a = self.fresh_arm()
            if a is not None and a.header.stamp_ns >= after_ns:
                return a
            if self.clock.now_ns() >= deadline:
                return None
            await self.clock.sleep(0.01)

    async def wait_model(self, timeout_s: float, after_ns: int = 0) -> CableModel | None:
        """Wait (service time) for a fresh valid model newer than ``after_ns``."""
        deadline = self.clock.now_ns() + int(timeout_s * NS_PER_S)
        while True:
            m = self.fresh_model(after_ns)
            if m is not None:
                return m
            if self.clock.now_ns() >= deadline:
                return None
            await self.clock.sleep(0.02)

    async def wait_plug_tip(self, timeout_s: float, after_ns: int = 0) -> np.ndarray | None:
        """Wait (service time) for a fresh model newer than ``after_ns`` that places the plug's
        tip: perception's measured plug tip (carried by valid and invalid models alike), else
        the tip of a valid model; None when none came."""
        deadline = self.clock.now_ns() + int(timeout_s * NS_PER_S)
        while True:
            m = self.model.get()
            if (
                m is not None
                and m.cloud_stamp_ns >= after_ns
                and self.age_s(m.cloud_stamp_ns) <= self.max_age_s
            ):
                if m.plug_tip_m is not None:
                    return np.asarray(m.plug_tip_m, dtype=float)
                if m.valid and m.T_world_tip is not None:
                    return np.asarray(m.T_world_tip.position_m, dtype=float)
            if self.clock.now_ns() >= deadline:
                return None
            await self.clock.sleep(0.02)

    async def wait_sockets(
        self, n: int, min_confidence: float, timeout_s: float, after_ns: int = 0
    ) -> list[SocketPose]:
        """Collect ``n`` distinct found socket estimates (by stamp), stamped after
        ``after_ns``, within ``timeout_s``."""
        deadline = self.clock.now_ns() + int(timeout_s * NS_PER_S)
        seen: dict[int, SocketPose] = {}
        while len(seen) < n and self.clock.now_ns() < deadline:
            s = self.socket.get()
            if (
                s is not None
                and s.found
                and s.header.stamp_ns >= after_ns
                and s.pose is not None
                and s.confidence >= min_confidence
                and self.age_s(s.header.stamp_ns) <= max(self.max_age_s, 2.0)
            ):
                seen[s.header.stamp_ns] = s
            await self.clock.sleep(0.05)
        return list(seen.values())
