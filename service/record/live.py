"""The recorder and viewer inside the service (`[record]`, `[viewer]`), started by
``service.app`` right after the bus opens and closed after the nodes stopped, so a recording
holds every message the nodes published."""

from __future__ import annotations

import logging
from typing import Any

from service.bus.allocator import keep_large_blocks
from service.record.recorder import Recorder, resolve_path

log = logging.getLogger("cableplug.record")


def start_in_service(cfg: Any, bus: Any, clock: Any) -> Recorder | None:
    """A started Recorder when `[record]` or `[viewer]` is enabled, else None."""
    rec, viewer = cfg.record, cfg.viewer
    if not (rec.enabled or viewer.enabled):
        return None
    path = resolve_path(rec.path) if rec.enabled else None
    meta = {"source": "service", "clock_speed": f"{clock.speed:g}"}
    return Recorder(
        bus,
        clock,
        rec.keys,
        path=path,
        options=rec,
        viewer=viewer if viewer.enabled else None,
        metadata=meta,
    ).start()


def frame_cameras(cfg: Any) -> list[str]:
    """The cameras perception publishes its input frames of (`[record] camera_frames`): all
    but those whose driver reads frames from the bus already."""
    if not cfg.record.camera_frames:
        return []
    keep_large_blocks()  # ~2 MB encoded per frame at 30 Hz: buffers reused, not faulted in
    cams = cfg.cameras
    return [n for n in ("wrist", "head") if getattr(cams, n).driver != "bus"]
