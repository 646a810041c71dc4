"""`cableplug serve` with the JACO driver and no arm, against the SDK stub in a subprocess.

The stub (tests/drivers/kinova_stub.c) returns the code Kinova's library returns without its comm
layer on the library path (InitAPI 2002) or without an arm (1015), and, like the real library,
segfaults on any call but CloseAPI after an InitAPI that did not load the comm layer.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from kinova_stub_build import build_stub

from service.bus.loopback import free_port

pytestmark = pytest.mark.timeout(120)
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sdk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_stub(tmp_path_factory.mktemp("sdk"))


def serve(sdk: Path, tmp_path: Path, results: str) -> subprocess.CompletedProcess[str]:
    cfg = tmp_path / "jaco.toml"
    port = free_port()
    cfg.write_text(
        f'robot = "t{port}"\n[bus]\nlisten = ["tcp/127.0.0.1:{port}"]\n'
        f'[arm]\ndriver = "jaco"\n[arm.jaco]\nsdk_lib = "{sdk}"\ninit_fingers = false\n'
    )
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    env.update(KINOVA_STUB_RESULTS=results, KINOVA_STUB_SEGFAULT="1")
    return subprocess.run(
        [sys.executable, "-m", "service.cli.main", "serve", "--config", str(cfg)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=100,
    )


def error_lines(proc: subprocess.CompletedProcess[str]) -> list[str]:
    return [ln for ln in (proc.stdout + proc.stderr).splitlines() if " ERROR " in ln]


def test_comm_layer_not_found_is_one_error_line_with_the_fix_and_exit_1(
    sdk: Path, tmp_path: Path
) -> None:
    proc = serve(sdk, tmp_path, "InitAPI=2002")
    assert proc.returncode == 1, proc.stdout + proc.stderr  # not -11 (SIGSEGV)
    [line] = error_lines(proc)
    assert "InitAPI returned 2002 (ERROR_LOAD_COMM_DLL" in line
    assert "USBCommLayerUbuntu.so" in line and "LD_LIBRARY_PATH" in line


def test_no_arm_is_one_error_line_with_the_checks_and_exit_1(sdk: Path, tmp_path: Path) -> None:
    proc = serve(sdk, tmp_path, "InitAPI=1015")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    [line] = error_lines(proc)
    assert "InitAPI returned 1015 (ERROR_NO_DEVICE_FOUND" in line
    assert "USB" in line and ("udev" in line or "cable" in line)
