"""The Zenoh configuration built from [bus]: file first, then the section's settings."""

from __future__ import annotations

import json

from service.bus.config import BusConfig
from service.bus.zenoh_config import zenoh_config


def get(conf, key):
    return json.loads(conf.get_json(key))


def test_defaults_are_a_peer_without_multicast() -> None:
    conf = zenoh_config(BusConfig())
    assert get(conf, "mode") == "peer"
    assert get(conf, "scouting/multicast/enabled") is False


def test_file_then_section(tmp_path) -> None:
    path = tmp_path / "z.json5"
    path.write_text(
        "{ mode: 'client', listen: { endpoints: ['tcp/127.0.0.1:1111'] },"
        " scouting: { multicast: { enabled: true } }, queries_default_timeout: 1234 }"
    )
    from_file = zenoh_config(BusConfig(zenoh_config=str(path), mode="peer"))
    assert get(from_file, "listen/endpoints") == ["tcp/127.0.0.1:1111"]  # kept: section empty
    assert get(from_file, "queries_default_timeout") == 1234  # the file's own settings stay
    assert get(from_file, "mode") == "peer"  # the section wins
    assert get(from_file, "scouting/multicast/enabled") is False  # always set from the section
    both = zenoh_config(
        BusConfig(
            zenoh_config=str(path),
            listen=["tcp/127.0.0.1:2222"],
            connect=["tcp/127.0.0.1:3333"],
            multicast_scouting=True,
        )
    )
    assert get(both, "listen/endpoints") == ["tcp/127.0.0.1:2222"]
    assert get(both, "connect/endpoints") == ["tcp/127.0.0.1:3333"]
    assert get(both, "scouting/multicast/enabled") is True
