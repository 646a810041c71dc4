"""`[sim.cable]`: any cable by configuration, validated at load, the short form, the modelling
profile it implies, and the simulated rod's shape against Euler-Bernoulli for a custom cable."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from service.cli.main import main
from service.cli.sim import cable_shape
from service.config import ConfigError, ServiceConfig, load_config
from sim.cable import HDMI, POWER
from sim.config import SimCableConfig, SimConfig
from sim.scenario import Scenario, make_world

G = 9.81


def write(tmp_path, text: str):
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


def test_short_form_and_table_name_the_same_preset(tmp_path):
    short = load_config(write(tmp_path, '[sim]\ncable = "hdmi"\n')).sim
    table = load_config(write(tmp_path, '[sim.cable]\npreset = "hdmi"\n')).sim
    assert short.cable_config == table.cable_config
    assert short.cable_name == "hdmi" and short.cable_config.profile() is HDMI
    assert SimConfig().cable_config.profile() is POWER


def test_custom_values_make_the_profile(tmp_path):
    cfg = load_config(
        write(
            tmp_path,
            '[sim.cable]\npreset = "power"\nlength_m = 1.2\ndiameter_m = 0.005\n'
            "ei_nm2 = 0.003\nmass_per_m_kg = 0.03\ncolor_rgb = [240, 240, 235]\n"
            "plug_length_m = 0.03\nplug_diameter_m = 0.012\n",
        )
    )
    p = cfg.sim.cable_config.profile()
    assert (p.length_m, p.radius_m, p.ei_nm2, p.mass_per_m_kg) == (1.2, 0.0025, 0.003, 0.03)
    assert (p.plug_length_m, p.plug_radius_m, p.color_rgb) == (0.03, 0.006, (240, 240, 235))
    # the plug's mass scales with its volume from the preset's
    volume = lambda q: q.plug_length_m * q.plug_radius_m**2  # noqa: E731
    assert p.plug_mass_kg == pytest.approx(POWER.plug_mass_kg * volume(p) / volume(POWER))


@pytest.mark.parametrize(
    ("body", "key"),
    [
        ("ei_nm2 = -0.1", "ei_nm2"),
        ("diameter_m = 0.2", "diameter_m"),
        ("color_rgb = [300, 0, 0]", "color_rgb"),
        ("plug_color_rgb = [0, -1, 0]", "plug_color_rgb"),
        ("plug_color_rgb = [0, 0]", "plug_color_rgb"),
        ('preset = "usb"', "preset"),
        ("stiffness = 3", "stiffness"),
        ("diameter_m = 0.012\nplug_diameter_m = 0.01", "plug_diameter_m"),
        ("length_m = 0.1", "length_m"),
    ],
)
def test_bad_cables_are_rejected_at_load_naming_the_key(tmp_path, body, key):
    with pytest.raises(ConfigError, match=key):
        load_config(write(tmp_path, f"[sim.cable]\n{body}\n"))


def test_the_modelling_profile_follows_the_configured_cable(tmp_path):
    cfg = load_config(write(tmp_path, "[sim.cable]\nplug_length_m = 0.07\ndiameter_m = 0.006\n"))
    prof = cfg.modeling.profiles["power"]
    default = ServiceConfig().modeling.profiles["power"]
    assert prof.plug_length_m == 0.07 and prof.cable_radius_m == 0.003
    # the same stretch behind the plug is held: the window moves with the plug's length
    assert prof.d_min_m == pytest.approx(default.d_min_m + 0.02)
    assert prof.d_max_m == pytest.approx(default.d_max_m + 0.02)
    assert cfg.modeling.profiles["hdmi"] == ServiceConfig().modeling.profiles["hdmi"]
    # perception expects this cable: its plug, its radius, its width in the image
    assert cfg.perception.cable.plug_length_m == 0.07
    assert cfg.perception.cable.axis_offset_m == pytest.approx(0.003)
    assert cfg.perception.detector.cable_diameter_m == pytest.approx(0.006)
    own = load_config(
        write(
            tmp_path,
            "[sim.cable]\ndiameter_m = 0.006\n[perception.detector]\ncable_diameter_m = 0.01\n",
        )
    )
    assert own.perception.detector.cable_diameter_m == 0.01  # a value set by hand stays
    # a preset alone changes nothing; the user's own modelling profile wins
    assert load_config(write(tmp_path, '[sim]\ncable = "power"\n')).modeling == (
        ServiceConfig().modeling
    )
    own = load_config(
        write(
            tmp_path,
            "[sim.cable]\nplug_length_m = 0.07\n[modeling.profiles.power]\n"
            "plug_length_m = 0.06\nd_min_m = 0.2\nd_max_m = 0.3\n",
        )
    )
    assert own.modeling.profiles["power"].plug_length_m == 0.06


def test_custom_stiff_cable_sags_as_euler_bernoulli():
    """A bare 25 cm cantilever of a custom cable: w L^4 / (8 EI) (small deflection)."""
    cable = SimCableConfig(ei_nm2=0.5, mass_per_m_kg=0.04, diameter_m=0.008)
    length = 0.25
    prof = cable.profile().with_changes(
        length_m=length, plug_length_m=0.0, plug_mass_kg=0.0, plug_radius_m=0.0
    )
    _, status, doc = cable_shape(prof, 0.0, 0.0, 41)
    assert status.converged
    expected = 0.04 * G * length**4 / (8 * 0.5)
    assert -doc["tip_position_m"][2] == pytest.approx(expected, rel=0.02)
    # and the tip's slope w L^3 / (6 EI)
    assert -doc["tip_angle_rad"] == pytest.approx(0.04 * G * length**3 / (6 * 0.5), rel=0.02)


def test_cable_shape_takes_the_configurations_cable(tmp_path, capsys):
    path = write(tmp_path, "[sim.cable]\nei_nm2 = 0.4\nmass_per_m_kg = 0.05\n")
    assert main(["sim", "cable-shape", "--config", str(path), "--no-plug", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    expected = 0.05 * G * 0.2**4 / (8 * 0.4)
    assert -doc["tip_position_m"][2] == pytest.approx(expected, rel=0.02)
    # the same keys on the command line, validated as the configuration is
    assert main(["sim", "cable-shape", "--plug-diameter-m", "0.004", "--json"]) == 2
    assert "plug_diameter_m" in capsys.readouterr().err


def test_a_custom_cable_is_the_worlds_rod_and_colour():
    cable = SimCableConfig(diameter_m=0.003, ei_nm2=0.002, color_rgb=(235, 235, 230))
    sc = Scenario.from_seed(2, cable, "middle")
    world = make_world(sc)
    assert sc.cable == "power" and world.profile.ei_nm2 == 0.002
    X = world.rod.positions_m
    arc = np.sum(np.linalg.norm(np.diff(X, axis=0), axis=1))
    assert arc == pytest.approx(world.profile.total_length_m, rel=1e-3)
    scene = world.scene_geometry()
    assert tuple(scene.capsules_color[0]) == (235, 235, 230)
    assert scene.capsules_radius_m[0] == pytest.approx(0.0015)
    assert math.isclose(np.linalg.norm(X[0] - sc.source_m), 0.0, abs_tol=1e-3)
