"""`cableplug doctor`: passes on the simulator's defaults; names the problem and exits non-zero
on a missing SDK, a taken listen port and a bad recording."""

from __future__ import annotations

import argparse
import json
import socket
from pathlib import Path

import pytest

from service.cli import doctor

pytestmark = pytest.mark.timeout(120)


def run(capsys: pytest.CaptureFixture[str], config: Path | None) -> tuple[int, list[str]]:
    code = doctor.main(argparse.Namespace(config=str(config) if config else None))
    return code, capsys.readouterr().out.splitlines()


def problems(lines: list[str]) -> list[str]:
    return [ln for ln in lines if ln.startswith("problem")]


def test_the_default_simulator_configuration_passes(capsys: pytest.CaptureFixture[str]) -> None:
    code, lines = run(capsys, None)
    assert code == 0 and not problems(lines), lines
    assert any(ln.startswith("ok       numba cache: ") for ln in lines)
    assert any(ln.startswith("skip     arm: ") for ln in lines)


def test_a_missing_sdk_is_named_with_the_fix(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    cfg = tmp_path / "jaco.toml"
    missing = tmp_path / "nowhere" / "USBCommandLayerUbuntu.so"
    cfg.write_text(f'[arm]\ndriver = "jaco"\n[arm.jaco]\nsdk_lib = "{missing}"\n')
    code, lines = run(capsys, cfg)
    assert code == 1
    [line] = [ln for ln in problems(lines) if "SDK command layer" in ln]
    assert f"{missing} not found" in line and "sdk_lib" in line
    assert any(ln.startswith("skip     arm on the bus") for ln in lines)


def test_a_taken_listen_port_is_named(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, free_port
) -> None:
    port = free_port()
    cfg = tmp_path / "bus.toml"
    cfg.write_text(f'[bus]\nlisten = ["tcp/127.0.0.1:{port}"]\n')
    with socket.socket() as other:  # another process's listener, as far as the port goes
        other.bind(("127.0.0.1", port))
        other.listen()
        code, lines = run(capsys, cfg)
    assert code == 1
    [line] = problems(lines)
    assert f"zenoh: tcp/127.0.0.1:{port} is taken by another process" in line
    code, lines = run(capsys, cfg)  # released: free again
    assert code == 0 and f"ok       zenoh: tcp/127.0.0.1:{port} free" in lines


def test_a_bad_recording_is_named(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    extrinsics = tmp_path / "head.json"
    eye = [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]
    extrinsics.write_text(json.dumps({"parent": "world", "T_parent_camera": eye}))
    bag = tmp_path / "head.bag"
    bag.write_bytes(b"")  # an empty file: a recorder that never wrote
    cfg = tmp_path / "replay.toml"
    cfg.write_text(
        f'[cameras.head]\ndriver = "realsense"\n[cameras.head.realsense]\nbag = "{bag}"\n'
        f'extrinsics = "{extrinsics}"\n'
    )
    code, lines = run(capsys, cfg)
    assert code != 0
    assert any("head.bag" in ln and "empty" in ln for ln in problems(lines)), lines
