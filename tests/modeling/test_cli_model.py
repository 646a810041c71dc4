"""`cableplug model fit` as a subprocess: JSON out, exit codes, bad files."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from modeling.clouds import A_TRUE, B_TRUE, quadratic_cloud

ROOT = Path(__file__).resolve().parents[2]


def _run(*args):
    """As a user runs it: a subprocess (each costs ~2 s of imports, so only a few)."""
    return subprocess.run(
        [sys.executable, "-m", "service.cli.main", "model", "fit", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )


def _call(capsys, *args):
    """In this process, through the same parser: (exit code, stdout, stderr)."""
    from service.cli.main import main

    code = main(["model", "fit", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def cloud_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("clouds") / "cable.npy"
    np.save(path, quadratic_cloud(noise_m=0.001, n=3000))
    return path


def test_fit_prints_the_model_as_json(cloud_file):
    r = _run("--points", str(cloud_file), "--profile", "hdmi", "--samples", "12", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["valid"] is True and out["profile"] == "hdmi"
    np.testing.assert_allclose(out["a"], A_TRUE, atol=0.02)
    np.testing.assert_allclose(out["b"], B_TRUE, atol=0.02)
    assert len(out["samples_m"]) == 12
    assert set(out["tip"]) == {"position_m", "quat_xyzw"}
    assert set(out["grasp"]) == {"index", "arc_length_m", "position_m", "quat_xyzw"}
    assert 0.12 <= out["grasp"]["arc_length_m"] <= 0.24
    assert 0 < out["residual_rms_m"] < 0.003


def test_a_bad_file_exits_2_with_a_clear_error(tmp_path):
    path = tmp_path / "bad.npy"
    path.write_bytes(b"not numpy at all")
    r = _run("--points", str(path), "--json")
    assert r.returncode == 2
    assert "not a .npy" in r.stderr and "Traceback" not in r.stderr


def test_invalid_model_exits_1_with_the_reason(tmp_path, capsys):
    path = tmp_path / "few.npy"
    np.save(path, quadratic_cloud(n=5))
    code, out, _ = _call(capsys, "--points", str(path), "--json")
    assert code == 1
    out = json.loads(out)
    assert out["valid"] is False and "5 points" in out["reason"] and out["tip"] is None


@pytest.mark.parametrize(
    "content, message",
    [(None, "no such file"), (np.zeros((10, 2)), "expected an (N, 3) array")],
)
def test_unusable_arrays_exit_2(tmp_path, capsys, content, message):
    path = tmp_path / "bad.npy"
    if content is not None:
        np.save(path, content)
    code, _, err = _call(capsys, "--points", str(path), "--json")
    assert code == 2 and message in err


def test_bad_arguments_exit_2(cloud_file, capsys):
    assert _call(capsys, "--points", str(cloud_file), "--profile", "usb")[0] == 2
    assert _call(capsys, "--points", str(cloud_file), "--samples", "1")[0] == 2


def test_plug_and_camera_positions_reach_the_model(cloud_file, capsys):
    base = json.loads(_call(capsys, "--points", str(cloud_file), "--json")[1])
    code, out, _ = _call(
        capsys,
        "--points",
        str(cloud_file),
        "--json",
        "--camera-position",
        "-0.6",
        "0.1",
        "0.8",
        "--plug-position",
        "0.05",
        "-0.62",
        "0.18",
    )
    moved = json.loads(out)
    assert code == 0
    assert moved["tip"]["position_m"] != base["tip"]["position_m"]
    assert moved["samples_m"] != base["samples_m"]


def test_the_summary_without_json(cloud_file, capsys):
    code, out, _ = _call(capsys, "--points", str(cloud_file))
    assert code == 0 and "valid: True" in out and "cable_tip" in out and "grasp: sample" in out
