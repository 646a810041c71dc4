"""Build tests/drivers/kinova_stub.c into a shared library with gcc (skip the test without it)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

STUB_C = Path(__file__).with_name("kinova_stub.c")
#: The name kinova-ros ships the command layer under.
LIB_NAME = "USBCommandLayerUbuntu.so"


def build_stub(folder: Path) -> Path:
    """``folder/USBCommandLayerUbuntu.so`` built from the stub's source."""
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not found: cannot build the Kinova SDK stub")
    out = folder / LIB_NAME
    subprocess.run(
        [gcc, "-shared", "-fPIC", "-O1", "-Wall", "-o", str(out), str(STUB_C), "-lpthread"],
        check=True,
        capture_output=True,
    )
    return out
