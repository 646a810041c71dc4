"""The Zenoh session's configuration from ``[bus]`` (:class:`service.config.BusConfig`).

Order: the json5 file ``zenoh_config`` if given, then ``mode``, ``listen`` / ``connect``
endpoints (replacing the file's when non-empty) and the multicast scouting flag (always set:
off unless asked, so that nothing leaks onto a LAN).
"""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from service.bus.config import BusConfig
from service.bus.errors import BusConfigError


def zenoh_config(config: BusConfig) -> zenoh.Config:
    """A ``zenoh.Config`` for ``config``; :class:`BusConfigError` naming the setting if bad."""
    if config.zenoh_config:
        path = Path(config.zenoh_config)
        if not path.is_file():
            raise BusConfigError(f"bus.zenoh_config: no such file {str(path)!r}")
        try:
            conf = zenoh.Config.from_file(str(path))
        except Exception as e:  # zenoh raises ZError with the parser's message
            raise BusConfigError(f"bus.zenoh_config: {path}: {e}") from None
    else:
        conf = zenoh.Config()
    _insert(conf, "mode", config.mode)
    if config.listen:
        _insert(conf, "listen/endpoints", list(config.listen))
    if config.connect:
        _insert(conf, "connect/endpoints", list(config.connect))
    _insert(conf, "scouting/multicast/enabled", bool(config.multicast_scouting))
    return conf


def _insert(conf: zenoh.Config, key: str, value: object) -> None:
    try:
        conf.insert_json5(key, json.dumps(value))
    except Exception as e:
        raise BusConfigError(f"bus: zenoh rejected {key} = {value!r}: {e}") from None
