"""Perception and modelling run again on a recording (``cableplug replay --rerun``).

The recording must hold the cameras' frames (`[record] camera_frames = true`). In this
process: both cameras read `camera/{name}/frame` from the bus (driver ``bus``), perception and
modelling run as in the service, the recording is replayed without their outputs
(`perception/*`, `model/cable`) and every model they make is compared with the recorded one of
the same cloud stamp (:func:`compare_models`).
"""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from schemas.codec import decode
from schemas.messages import CableModel
from service.record.replay import ReplayStats, read_recording, replay

OUTPUTS = ["perception/**", "model/cable"]
"""What perception and modelling publish: not replayed, made again."""


@dataclass
class ModelDiff:
    """Regenerated vs recorded models, matched by ``cloud_stamp_ns``."""

    recorded: int = 0
    regenerated: int = 0
    matched: int = 0
    same_validity: int = 0
    max_coef_diff: float = 0.0  # max |a, b| difference
    max_sample_diff_m: float = 0.0
    max_tip_diff_m: float = 0.0
    mismatched_sample_counts: int = 0
    examples: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def recorded_models(path: str | Path) -> list[CableModel]:
    return [decode(r.data, CableModel, r.key) for r in read_recording(path, ["model/cable"])]


def compare_models(recorded: list[CableModel], regenerated: list[CableModel]) -> ModelDiff:
    """How far the regenerated models are from the recorded ones of the same cloud."""
    d = ModelDiff(recorded=len(recorded), regenerated=len(regenerated))
    by_stamp = {m.cloud_stamp_ns: m for m in recorded}
    for new in regenerated:
        old = by_stamp.get(new.cloud_stamp_ns)
        if old is None:
            continue
        d.matched += 1
        if old.valid != new.valid:
            d.examples.append(f"cloud {new.cloud_stamp_ns}: valid {old.valid} -> {new.valid}")
            continue
        d.same_validity += 1
        coef = np.abs(np.subtract((*old.a, *old.b), (*new.a, *new.b))).max()
        d.max_coef_diff = max(d.max_coef_diff, float(coef))
        if old.samples_m.shape != new.samples_m.shape:
            d.mismatched_sample_counts += 1
        elif old.samples_m.size:
            diff = float(np.abs(old.samples_m - new.samples_m).max())
            d.max_sample_diff_m = max(d.max_sample_diff_m, diff)
        if old.T_world_tip is not None and new.T_world_tip is not None:
            tip = np.subtract(old.T_world_tip.position_m, new.T_world_tip.position_m)
            d.max_tip_diff_m = max(d.max_tip_diff_m, float(np.abs(tip).max()))
    return d


async def rerun(
    bus: Any, cfg: Any, path: str | Path, speed: float = 1.0, settle_s: float = 2.0
) -> tuple[ReplayStats, list[CableModel], Any]:
    """Replay ``path`` into perception and modelling built from ``cfg`` (a ServiceConfig) on
    ``bus``; returns the replay's stats, the models made, and the perception node."""
    from drivers.bus_camera import BusCamera
    from drivers.config import BusCameraConfig
    from service.modeling.node import ModelingNode
    from service.perception.node import PerceptionNode

    clock = bus.clock
    models = bus.subscribe("model/cable", CableModel, maxsize=100_000)
    async with contextlib.AsyncExitStack() as stack:
        cams = {}
        for name in ("wrist", "head"):
            cam_cfg = getattr(cfg.cameras, name)
            bus_cfg = cam_cfg.bus if cam_cfg.driver == "bus" else BusCameraConfig()
            # replayed at its own pace: keep every frame until perception takes it
            bus_cfg = bus_cfg.model_copy(update={"queue_frames": 1000})
            cams[name] = await stack.enter_async_context(BusCamera(name, bus_cfg, bus, clock))
        perception = PerceptionNode(cfg.perception, bus, clock, cams["wrist"], cams["head"])
        modeling = ModelingNode(cfg.modeling, bus, clock)
        tasks = [asyncio.create_task(n.run()) for n in (perception, modeling)]
        try:
            stats = await replay(bus, path, exclude=OUTPUTS, speed=speed)
            # let the last frames through perception and modelling
            seen = -1
            while models.received != seen:
                seen = models.received
                await asyncio.sleep(settle_s)
        finally:
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
    out = []
    while (m := models.get_nowait()) is not None:
        out.append(m)
    models.close()
    return stats, out, perception
