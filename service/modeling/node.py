"""The modelling coroutine: on each cable cloud, publish the cable model (`model/cable`).

Subscribes `perception/cable_cloud` with a queue of one (the latest cloud wins: a model of an old
cloud is worth nothing once a newer one is waiting) and `model/profile` (the task selects the
cable). Clouds of more than ``thread_min_points`` points are fitted in a worker thread, so the
event loop (and the 100 Hz control loop on it) is never held by a fit.

Never raises for bad data: a cloud perception marked not found, a bad cloud, or a fit that fails
in an unexpected way gives an invalid model with the reason (logged at a limited rate, counted in
:attr:`ModelingNode.counts`).
"""

from __future__ import annotations

import asyncio
import logging
from collections import Counter

import numpy as np

from schemas.messages import CableCloud, CableModel, CableProfileSelect
from service.bus import Bus
from service.bus.ratelog import RateLimitedLog
from service.clock import Clock
from service.modeling.config import ModelingConfig
from service.modeling.kernels import warm_up
from service.modeling.model import CableFit, fit_cable, to_message

log = logging.getLogger("cableplug.modeling")


class ModelingNode:
    """`model/cable` from `perception/cable_cloud` (paper III-C, III-D)."""

    def __init__(self, cfg: ModelingConfig, bus: Bus, clock: Clock) -> None:
        self.cfg = cfg
        self.bus = bus
        self.clock = clock
        self.profile = cfg.default_profile
        self.counts: Counter[str] = Counter()  # clouds, valid, invalid, not_found, errors
        self.last_model: CableModel | None = None
        self._ratelog = RateLimitedLog(log)
        # The fit's compiled kernels, now: the service builds its nodes before any loop runs, so
        # their compilation (~2 s on a fresh machine, ~0.4 s from numba's cache) never lands on
        # the event loop, where small clouds are fitted inline.
        warm_up()

    async def run(self) -> None:
        """Model every cloud until cancelled (or the bus closes)."""
        clouds = self.bus.subscribe("perception/cable_cloud", CableCloud, maxsize=1)
        profiles = self.bus.latest("model/profile", CableProfileSelect)
        out = self.bus.publisher("model/cable", CableModel)
        try:
            async for cloud in clouds:
                self._select_profile(profiles.get())
                model = await self.step(cloud)
                out.put(model)
                self.last_model = model
        finally:
            clouds.close()
            profiles.close()

    def _select_profile(self, select: CableProfileSelect | None) -> None:
        if select is not None and select.profile != self.profile:
            log.info("cable profile: %s -> %s", self.profile, select.profile)
            self.profile = select.profile

    async def step(self, cloud: CableCloud) -> CableModel:
        """The model of one cloud (never raises for bad data)."""
        self.counts["clouds"] += 1
        fit = await self._fit(cloud)
        if not fit.valid:
            self.counts["invalid"] += 1
            self._ratelog.warning(
                f"invalid:{fit.reason[:40]}", f"invalid cable model: {fit.reason}"
            )
        else:
            self.counts["valid"] += 1
        plug_tip_m = cloud.plug_tip_m if cloud.found else None
        return to_message(fit, self.clock.now_ns(), cloud.header.stamp_ns, plug_tip_m)

    async def _fit(self, cloud: CableCloud) -> CableFit:
        if not cloud.found:
            self.counts["not_found"] += 1
            return CableFit(False, f"no cable cloud: {cloud.reason or 'not found'}", self.profile)
        hint = None if cloud.plug_tip_m is None else np.asarray(cloud.plug_tip_m)
        cam = None if cloud.camera_position_m is None else np.asarray(cloud.camera_position_m)
        axis = None if cloud.plug_direction is None else np.asarray(cloud.plug_direction)
        args = (cloud.points_m, self.cfg, self.profile, hint, cam, axis)
        try:
            if len(cloud.points_m) >= self.cfg.thread_min_points:
                return await asyncio.to_thread(fit_cable, *args)
            return fit_cable(*args)
        except Exception as e:  # a defect, not bad data: say so, keep modelling
            self.counts["errors"] += 1
            self._ratelog.warning("error", f"the cable fit failed: {type(e).__name__}: {e}")
            return CableFit(False, f"the fit failed: {type(e).__name__}: {e}", self.profile)
