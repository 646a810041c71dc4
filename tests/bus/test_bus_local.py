"""What only the Zenoh bus has: its session's configuration errors. (Behaviour between two
sessions, on Zenoh and on the memory bus alike, is in test_contract.py.)"""

from __future__ import annotations

import pytest

from service.bus import Bus, BusConfigError
from service.bus.config import BusConfig


def test_missing_zenoh_config_file_is_named(tmp_path) -> None:
    with pytest.raises(BusConfigError, match="no such file"):
        Bus.open(BusConfig(zenoh_config=str(tmp_path / "nope.json5")))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: 'peer', ")
    with pytest.raises(BusConfigError, match="bad.json5"):
        Bus.open(BusConfig(zenoh_config=str(bad)))


def test_a_listener_already_in_use_is_a_config_error(loopback_config) -> None:
    cfg = loopback_config()
    first = Bus.open(cfg)
    try:
        with pytest.raises(BusConfigError, match="cannot open the Zenoh session.*in use"):
            Bus.open(cfg)
    finally:
        first.close()
