"""Drivers and their configuration: per-device choice, mixed set-ups, files checked at load."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from drivers.jaco import JacoArm
from drivers.protocol import DriverError
from drivers.realsense import RealSenseCamera
from service.clock import MonotonicClock
from service.config import ConfigError, load_config
from service.devices import make_arm, make_camera


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    ext = tmp_path / "head.json"
    ext.write_text(json.dumps({"parent": "world", "T_parent_camera": np.eye(4).tolist()}))
    bag = tmp_path / "head.db3"
    with sqlite3.connect(bag) as db:  # a rosbag2 file is SQLite, which the configuration checks
        db.execute("CREATE TABLE topics (id INTEGER PRIMARY KEY, name TEXT)")
    return {"ext": ext, "bag": bag, "dir": tmp_path}


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cableplug.toml"
    path.write_text(text)
    return path


def test_mixed_setup_recorded_head_simulated_arm_and_wrist(files) -> None:
    path = write(
        files["dir"],
        f"""
[arm]
driver = "sim"
[cameras.head]
driver = "realsense"
[cameras.head.realsense]
bag = "{files["bag"]}"
realtime = false
extrinsics = "{files["ext"]}"
""",
    )
    cfg = load_config(path)
    assert (cfg.arm.driver, cfg.cameras.wrist.driver, cfg.cameras.head.driver) == (
        "sim",
        "sim",
        "realsense",
    )
    head = make_camera("head", cfg.cameras.head, MonotonicClock())
    assert isinstance(head, RealSenseCamera) and head.cfg.realtime is False
    from sim.drivers import SimArm

    assert isinstance(make_arm(cfg.arm, MonotonicClock(), world=object()), SimArm)


def test_jaco_section_builds_a_jaco_arm_without_connecting(files) -> None:
    path = write(
        files["dir"],
        '[arm]\ndriver = "jaco"\n[arm.jaco]\nserial = "PJ00900006"\njoint_speed_scale = 0.2\n',
    )
    cfg = load_config(path)
    arm = make_arm(cfg.arm, MonotonicClock())
    assert isinstance(arm, JacoArm)
    np.testing.assert_allclose(np.degrees(arm.limits_radps), [7.2, 7.2, 7.2, 9.6, 9.6, 9.6])


def test_simulated_devices_need_the_world() -> None:
    cfg = load_config(None)
    with pytest.raises(DriverError, match="needs the simulated world"):
        make_arm(cfg.arm, MonotonicClock())
    with pytest.raises(DriverError, match="needs the simulated world"):
        make_camera("wrist", cfg.cameras.wrist, MonotonicClock())


def test_missing_bag_is_a_config_error_naming_the_file(files) -> None:
    missing = files["dir"] / "gone.db3"
    text = f"""[cameras.head]
driver = "realsense"
[cameras.head.realsense]
bag = "{missing}"
extrinsics = "{files["ext"]}"
"""
    with pytest.raises(ConfigError, match=rf"cameras.head: .*{missing.name} not found"):
        load_config(write(files["dir"], text))


def test_bad_extrinsics_is_a_config_error_naming_the_file(files) -> None:
    bad = files["dir"] / "bad.json"
    bad.write_text(json.dumps({"T_parent_camera": np.diag([2.0, 2.0, 2.0, 1.0]).tolist()}))
    text = (
        f'[cameras.wrist]\ndriver = "realsense"\n[cameras.wrist.realsense]\nextrinsics = "{bad}"\n'
    )
    with pytest.raises(ConfigError, match=r"bad.json: T_parent_camera: expected a rotation"):
        load_config(write(files["dir"], text))
    text = '[cameras.wrist]\ndriver = "realsense"\n'
    with pytest.raises(ConfigError, match="needs an extrinsics file"):
        load_config(write(files["dir"], text))


def test_unknown_hardware_keys_are_refused(files) -> None:
    with pytest.raises(ConfigError, match="arm.jaco.sdk_path"):
        load_config(write(files["dir"], '[arm]\ndriver = "jaco"\n[arm.jaco]\nsdk_path = "x"\n'))
    with pytest.raises(ConfigError, match="joint_speed_scale"):
        load_config(write(files["dir"], "[arm.jaco]\njoint_speed_scale = 2.0\n"))


def test_simulated_camera_ignores_an_unchecked_realsense_section(files) -> None:
    # a realsense section is only checked when that driver is chosen
    text = '[cameras.head.realsense]\nbag = "/nowhere.db3"\n'
    assert load_config(write(files["dir"], text)).cameras.head.driver == "sim"
