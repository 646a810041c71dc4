"""The Zenoh session's configuration from ``[bus]`` (:class:`service.config.BusConfig`).

Order: the json5 file ``zenoh_config`` if given (its relative file paths, the TLS keys and
certificates and the user/password dictionary, taken from the file's folder), then ``mode``
(when set; else the file's, else peer), ``listen`` / ``connect`` endpoints (replacing the file's
when non-empty) and the multicast scouting flag (always set: off unless asked, so that nothing
leaks onto a LAN).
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
        _resolve_paths(conf, path.parent)
    else:
        conf = zenoh.Config()
    if config.mode is not None or not config.zenoh_config:
        _insert(conf, "mode", config.mode or "peer")
    if config.listen:
        _insert(conf, "listen/endpoints", list(config.listen))
    if config.connect:
        _insert(conf, "connect/endpoints", list(config.connect))
    _insert(conf, "scouting/multicast/enabled", bool(config.multicast_scouting))
    return conf


#: The file paths of a Zenoh config (TLS and QUIC share ``transport/link/tls``).
PATH_KEYS = (
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/connect_private_key",
    "transport/link/tls/connect_certificate",
    "transport/auth/usrpwd/dictionary_file",
)


def _resolve_paths(conf: zenoh.Config, folder: Path) -> None:
    """Relative file paths of the file's config made absolute from ``folder`` (Zenoh itself
    would take them from the process's working directory); a missing file is an error here,
    naming the setting, rather than a failed handshake later."""
    for key in PATH_KEYS:
        value = json.loads(conf.get_json(key))
        if value is None:
            continue
        path = Path(value).expanduser()
        if not path.is_absolute():
            path = folder / path
        if not path.is_file():
            raise BusConfigError(f"bus.zenoh_config: {key}: no such file {str(path)!r}")
        _insert(conf, key, str(path))


def _insert(conf: zenoh.Config, key: str, value: object) -> None:
    try:
        conf.insert_json5(key, json.dumps(value))
    except Exception as e:
        raise BusConfigError(f"bus: zenoh rejected {key} = {value!r}: {e}") from None
