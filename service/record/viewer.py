"""`[viewer]`: the recorder's channels live on Foxglove's WebSocket protocol (foxglove-sdk)."""

from __future__ import annotations

import logging
from typing import Any

import foxglove
from foxglove import Context

from service.record.config import ViewerConfig

log = logging.getLogger("cableplug.record")


def start_viewer(cfg: ViewerConfig, context: Context) -> Any:
    """The WebSocket server on ``cfg.host:cfg.port`` serving ``context``'s channels; raises
    RuntimeError naming the address when it cannot listen."""
    try:
        server = foxglove.start_server(name=cfg.name, host=cfg.host, port=cfg.port, context=context)
    except Exception as e:
        raise RuntimeError(
            f"viewer: cannot serve on {cfg.host}:{cfg.port} ([viewer] host, port): {e}"
        ) from None
    log.info(
        "viewer: Foxglove WebSocket on ws://%s:%d (Foxglove: Open connection)",
        cfg.host,
        server.port,
    )
    return server
