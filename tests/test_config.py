"""Configuration: defaults, the shipped file, and rejection of bad files with file+key+expected."""

from __future__ import annotations

from pathlib import Path

import pytest

from service.config import ConfigError, ServiceConfig, load_config

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cableplug.toml"
    path.write_text(text)
    return path


def test_defaults_run_the_simulator() -> None:
    cfg = load_config(None)
    assert cfg == ServiceConfig()
    assert cfg.arm.driver == "sim" and cfg.cameras.wrist.driver == "sim"
    assert cfg.bus.multicast_scouting is False


def test_the_shipped_config_loads_and_points_at_the_shipped_zenoh_config() -> None:
    cfg = load_config(DEPLOY / "cableplug.toml")
    assert Path(cfg.bus.zenoh_config) == DEPLOY / "zenoh.json5"
    assert cfg.robot == "jaco"


def test_the_shipped_zenoh_config_is_loopback_without_multicast() -> None:
    import json

    import zenoh

    conf = zenoh.Config.from_file(str(DEPLOY / "zenoh.json5"))
    assert json.loads(conf.get_json("mode")) == "peer"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    endpoints = json.loads(conf.get_json("listen/endpoints"))
    assert endpoints and all(e.startswith("tcp/127.0.0.1:") for e in endpoints)


def test_unknown_key_names_file_and_key(tmp_path: Path) -> None:
    path = write(tmp_path, "[bus]\nmode = 'peer'\nlisten_on = ['tcp/127.0.0.1:1']\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg and "bus.listen_on" in msg and "Extra inputs are not permitted" in msg


def test_bad_value_names_file_key_expected_and_got(tmp_path: Path) -> None:
    path = write(tmp_path, "[clock]\nspeed = -2.0\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg and "clock.speed" in msg
    assert "greater than 0" in msg and "got -2.0" in msg


def test_every_error_is_reported_at_once(tmp_path: Path) -> None:
    path = write(tmp_path, "robot = 'a b'\n[bus]\nmode = 'hub'\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    lines = str(err.value).splitlines()
    assert any(line.startswith(f"{path}: robot:") for line in lines)
    assert any(line.startswith(f"{path}: bus.mode:") and "'hub'" in line for line in lines)


def test_wrong_type_of_section(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"bus: Input should be a valid dictionary"):
        load_config(write(tmp_path, "bus = 3\n"))


def test_not_toml_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(write(tmp_path, "[bus\n"))
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "absent.toml")


def test_relative_zenoh_config_is_taken_from_the_config_folder(tmp_path: Path) -> None:
    cfg = load_config(write(tmp_path, "[bus]\nzenoh_config = 'z.json5'\n"))
    assert cfg.bus.zenoh_config == str(tmp_path / "z.json5")
    absolute = load_config(write(tmp_path, "[bus]\nzenoh_config = '/etc/z.json5'\n"))
    assert absolute.bus.zenoh_config == "/etc/z.json5"


def test_service_nodes_default_to_all_four_and_are_checked(tmp_path: Path) -> None:
    assert ServiceConfig().service.nodes == ["task", "control", "perception", "modeling"]
    cfg = load_config(write(tmp_path, '[service]\nnodes = ["perception", "modelling"]\n'))
    assert cfg.service.nodes == ["perception", "modeling"]  # either spelling
    for bad, why in (
        ('["control", "planner"]', "service.nodes.1"),
        ('["control", "control"]', "named twice"),
        ("[]", "service.nodes"),
    ):
        with pytest.raises(ConfigError, match=why):
            load_config(write(tmp_path, f"[service]\nnodes = {bad}\n"))


def test_only_the_simulator_in_one_process_runs_on_a_scaled_clock() -> None:
    from service.app import make_clock
    from service.clock import MonotonicClock, ScaledClock

    assert isinstance(make_clock(ServiceConfig()), ScaledClock)  # one process: its own time
    split = ServiceConfig.model_validate({"service": {"nodes": ["control", "task"]}})
    bus_arm = ServiceConfig.model_validate({"arm": {"driver": "bus"}})
    for cfg in (split, bus_arm):  # processes that compare stamps: the host's clock
        assert type(make_clock(cfg)) is MonotonicClock
        fast = cfg.model_copy(update={"clock": cfg.clock.model_copy(update={"speed": 2.0})})
        with pytest.raises(ValueError, match="real time"):
            make_clock(fast)
