"""What the task watches: the latest socket pose, cable model and arm state, with freshness."""

from __future__ import annotations

from typing import Any

import numpy as np

from schemas.messages import ArmState, CableCloud, CableModel, SocketPose
from service.clock import NS_PER_S, Clock
from service.task.seated import Look

#: How many recent clouds' plug axes are kept to pair with the models made from them.
PLUG_AXES_KEPT = 64


class TaskInputs:
    """Latest-value readers of `perception/socket`, `model/cable`, `arm/state`."""

    def __init__(self, bus: Any, clock: Clock, max_age_s: float) -> None:
        self.clock = clock
        self.max_age_s = max_age_s
        self.socket = bus.latest("perception/socket", SocketPose)
        self.model = bus.latest("model/cable", CableModel)
        self.arm = bus.latest("arm/state", ArmState)
        # perception's measured plug axis per cloud (the model carries only the plug's tip)
        self._clouds = bus.subscribe("perception/cable_cloud", CableCloud, maxsize=PLUG_AXES_KEPT)
        self._plug_axes: dict[int, np.ndarray] = {}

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

    def plug_axis(self, cloud_stamp_ns: int) -> np.ndarray | None:
        """Perception's measured plug axis (unit, out of the cable) in the cloud stamped
        ``cloud_stamp_ns``; None when the plug was not identified there or the cloud is gone."""
        while (c := self._clouds.get_nowait()) is not None:
            if c.found and c.plug_direction is not None:
                a = np.asarray(c.plug_direction, dtype=float)
                norm = float(np.linalg.norm(a))
                if np.isfinite(norm) and norm > 1e-9:
                    self._plug_axes[c.header.stamp_ns] = a / norm
        while len(self._plug_axes) > PLUG_AXES_KEPT:
            del self._plug_axes[min(self._plug_axes)]
        return self._plug_axes.get(cloud_stamp_ns)

    async def wait_look(self, timeout_s: float, after_ns: int) -> Look | None:
        """Wait (service time) for a fresh model of a cloud captured after ``after_ns`` and
        return the look at the plug it gives (:class:`service.task.seated.Look`); None when
        none came."""
        deadline = self.clock.now_ns() + int(timeout_s * NS_PER_S)
        while True:
            m = self.model.get()
            if (
                m is not None
                and m.cloud_stamp_ns > after_ns
                and self.age_s(m.cloud_stamp_ns) <= self.max_age_s
            ):
                valid = m.valid and m.T_world_tip is not None
                T = m.T_world_tip.matrix() if valid and m.T_world_tip is not None else None
                return Look(
                    cloud_stamp_ns=m.cloud_stamp_ns,
                    plug_tip_m=None if m.plug_tip_m is None else np.asarray(m.plug_tip_m, float),
                    plug_axis=self.plug_axis(m.cloud_stamp_ns) if m.plug_tip_m else None,
                    model_tip_m=None if T is None else T[:3, 3].copy(),
                    model_axis=None if T is None else T[:3, 0].copy(),
                    model_samples_m=np.asarray(m.samples_m, float) if valid else None,
                    plug_length_m=float(m.arc_lengths_m[0]) if len(m.arc_lengths_m) else 0.0,
                )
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
