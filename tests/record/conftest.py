"""A recorded simulated task, shared by the recording tests (made once: ~15 s of simulation)."""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from pathlib import Path

import pytest

from schemas.base import Header
from schemas.messages import TaskRequest, TaskResult
from service.bus.loopback import loopback_config
from service.bus.publisher import Publisher
from service.config import ServiceConfig

STILL_S = 3.0  # the arm holds still first: perception and modelling run on a steady scene


@dataclass
class RecordedTask:
    path: Path
    sent: dict[str, int]  # messages each publisher of the service put on the bus
    stats: dict
    result: TaskResult
    cfg: ServiceConfig


def recording_config(path: Path) -> ServiceConfig:
    cfg = ServiceConfig(bus=loopback_config())
    cfg.record.enabled = True
    cfg.record.path = str(path)
    cfg.record.camera_frames = True
    cfg.record.depth_images = True
    cfg.record.queue_mb = 2048  # nothing dropped, even on a loaded machine
    return cfg


async def _record(cfg: ServiceConfig) -> tuple[dict[str, int], dict, TaskResult]:
    from service.app import Service

    service = Service(cfg)
    async with service:
        bus = service.bus
        await service.clock.sleep(STILL_S)
        request = TaskRequest(
            header=Header(stamp_ns=service.clock.now_ns()),
            cable_profile="power",
            timeout_s=30.0,
            stop_after="initialize",
        )
        result = await bus.query("task/run", request, TaskResult, timeout_s=40.0)
        pubs = [e for e in bus._entities if isinstance(e, Publisher)]
    sent: dict[str, int] = {}
    for p in pubs:
        key = p.key[len(bus.prefix) + 1 :]
        sent[key] = sent.get(key, 0) + p.seq
    return sent, service.recorder.stats(), result


@pytest.fixture(scope="session")
def recorded_task(tmp_path_factory: pytest.TempPathFactory) -> RecordedTask:
    path = tmp_path_factory.mktemp("record") / "task.mcap"
    cfg = recording_config(path)
    sent, stats, result = asyncio.run(_record(cfg))
    return RecordedTask(path, sent, stats, result, cfg)
