"""`cableplug sim cable-shape` as a user runs it (a subprocess), against the analytic cantilever."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from service.cli import sim as sim_cli

G = 9.81
SCRIPT = Path(sys.executable).with_name("cableplug")


def cableplug(*args: str) -> subprocess.CompletedProcess:
    command = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "service.cli.main"]
    return subprocess.run(
        [*command, "sim", "cable-shape", *args], capture_output=True, text=True, timeout=60
    )


def test_json_shape_is_the_small_deflection_cantilever():
    L, ei, m, tip, pitch_deg, nodes = 0.5, 5.0, 0.1, 0.05, 30.0, 41
    out = cableplug(
        "--no-plug",
        "--length-m",
        str(L),
        "--ei-nm2",
        str(ei),
        "--mass-per-m-kg",
        str(m),
        "--tip-mass-kg",
        str(tip),
        "--clamp-pitch-deg",
        str(pitch_deg),
        "--nodes",
        str(nodes),
        "--json",
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    points = np.array(doc["points_m"])
    assert points.shape == (nodes, 3)
    assert points[0] == pytest.approx([0, 0, 0], abs=1e-12)  # the clamp
    assert np.all(np.abs(points[:, 1]) < 1e-12)  # in the x-z plane
    assert doc["tip_position_m"] == pytest.approx(points[-1].tolist(), abs=1e-12)
    spacing = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert spacing == pytest.approx(np.full(nodes - 1, L / (nodes - 1)), rel=1e-3)
    # Euler-Bernoulli, loads across the pitched axis scaled by cos(pitch)
    pitch = math.radians(pitch_deg)
    w, P, c = m * G, tip * G, math.cos(pitch)
    delta = c * (w * L**4 / (8 * ei) + P * L**3 / (3 * ei))
    theta = c * (w * L**3 / (6 * ei) + P * L**2 / (2 * ei))
    axis, up = (
        np.array([math.cos(pitch), 0, math.sin(pitch)]),
        np.array([-math.sin(pitch), 0, math.cos(pitch)]),
    )
    tip = np.array(doc["tip_position_m"])
    assert -(tip @ up) == pytest.approx(delta, rel=0.05)
    assert tip @ axis == pytest.approx(L, rel=1e-3)
    assert pitch - doc["tip_angle_rad"] == pytest.approx(theta, rel=0.05)


def test_summary_of_a_profile_compares_with_the_formula():
    out = cableplug("--profile", "power")
    assert out.returncode == 0, out.stderr
    assert "small-deflection formula" in out.stdout and "converged" in out.stdout
    deflection_mm = float(out.stdout.split("tip deflection")[1].split("mm")[0])
    assert 10.0 < deflection_mm < 40.0  # the power cable sags visibly but moderately


def test_bad_option_exits_2_with_a_reason():
    out = cableplug("--nodes", "2")
    assert out.returncode == 2
    assert "expected a node count in [3, 2000], got '2'" in out.stderr


@pytest.mark.parametrize(
    "bad",
    [
        ["--length-m", "-0.1"],
        ["--profile", "usb"],
        ["--ei-nm2", "nan"],
        ["--clamp-pitch-deg", "120"],
        ["--tip-mass-kg", "x"],
    ],
)
def test_bad_options_are_rejected_by_the_parser(bad, capsys):
    """The same parser in-process (a subprocess each would cost seconds)."""
    parser = argparse.ArgumentParser(prog="cableplug")
    sim_cli.register(parser.add_subparsers())
    with pytest.raises(SystemExit) as exit_info:
        parser.parse_args(["sim", "cable-shape", *bad])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "expected" in err or "invalid choice" in err
