"""``sim.harness.split``'s files: the TOML it writes reads back as the same data (tomllib), and
each of the three processes' files is a valid configuration that places the nodes and drivers
as ``deploy/examples/split/`` does, with the trial's scene in every one, on fresh loopback
ports that connect each process to the earlier ones."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from service.config import ServiceConfig, load_config
from sim.harness.split import NODES, deployment_files, to_toml
from sim.harness.trials import trial_config


def test_to_toml_reads_back_as_the_same_data() -> None:
    data = {
        "robot": 'a "quoted" name',
        "top": {"n": 3, "x": 0.1, "flag": False, "list": [1, 2.5, "s"], "none": None},
        "nested": {"a": {"b": {"c": -1e-9}}, "inf": float("inf")},
        "empty": {},
    }
    back = tomllib.loads(to_toml(data))
    expected = {**data, "top": {k: v for k, v in data["top"].items() if v is not None}}
    assert back == expected


def test_to_toml_refuses_what_toml_cannot_hold() -> None:
    with pytest.raises(TypeError, match="cannot write"):
        to_toml({"x": object()})


def test_the_three_files_place_the_nodes_and_carry_the_trials_scene(tmp_path: Path) -> None:
    cfg = trial_config(ServiceConfig(), 7, "hdmi", "left", 1.0)
    dep = deployment_files(cfg, tmp_path)
    sim, control, perception = (load_config(dep.files[n]) for n in ("sim", "control", "perception"))
    for c in (sim, control, perception):
        assert c.robot == dep.robot
        assert (c.sim.seed, c.sim.cable_name, c.sim.initial) == (7, "hdmi", "left")
        assert c.clock.speed == 1.0 and not c.bus.multicast_scouting
        assert all(e.startswith("tcp/127.0.0.1:") for e in c.bus.listen + c.bus.connect)
    assert sim.arm.driver == "sim" and set(sim.service.nodes) == {
        "perception",
        "modeling",
        "control",
        "task",
    }  # `sim serve` runs no node: the defaults are never used there
    assert control.service.nodes == NODES["control"] and control.arm.driver == "bus"
    assert perception.service.nodes == NODES["perception"]
    assert perception.cameras.wrist.driver == perception.cameras.head.driver == "bus"
    port = {n: f"tcp/127.0.0.1:{p}" for n, p in dep.ports.items()}
    assert sim.bus.listen == [port["sim"]] and sim.bus.connect == []
    assert control.bus.connect == [port["sim"]]
    assert perception.bus.connect == [port["sim"], port["control"]]
    assert len(set(dep.ports.values())) == 3
