"""The arm probe in a child process against the SDK stub: the safe call order, and a crash of
the SDK reported instead of taking the caller down."""

from __future__ import annotations

from pathlib import Path

import pytest
from kinova_stub_build import build_stub

from drivers.jaco.probe import probe


@pytest.fixture(scope="module")
def sdk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_stub(tmp_path_factory.mktemp("sdk"))


def test_no_device_after_a_successful_init(sdk: Path) -> None:
    assert probe(str(sdk)) == {"init": 1, "devices": [], "close": 1}


def test_a_failed_init_is_followed_by_close_only(
    sdk: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("KINOVA_STUB_RESULTS", "InitAPI=2002")
    monkeypatch.setenv("KINOVA_STUB_SEGFAULT", "1")  # any other call would crash the child
    assert probe(str(sdk)) == {"init": 2002, "close": 1}


def test_a_crash_inside_the_sdk_is_reported(sdk: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a library whose CloseAPI is broken after this InitAPI code: the stub crashes on
    # GetDevices when its comm layer is "not loaded" yet InitAPI said success
    monkeypatch.setenv("KINOVA_STUB_RESULTS", "InitAPI=1,GetDevices=1")
    monkeypatch.setenv("KINOVA_STUB_SEGFAULT", "1")
    monkeypatch.setenv("KINOVA_STUB_COMM_MISSING", "1")
    assert probe(str(sdk)) == {"error": "the SDK crashed (signal 11) while probing"}


def test_a_missing_library_is_an_error(tmp_path: Path) -> None:
    r = probe(str(tmp_path / "none.so"))
    assert "not found" in r["error"]
