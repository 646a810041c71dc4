"""The JACO on USB from a fake sysfs: unplugged, attached but not accessible, attached."""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.jaco import usb


def attach(sysfs: Path, name: str, vendor: str, bus: int, dev: int, product: str = "") -> None:
    d = sysfs / name
    d.mkdir(parents=True)
    (d / "idVendor").write_text(f"{vendor}\n")
    (d / "busnum").write_text(f"{bus}\n")
    (d / "devnum").write_text(f"{dev}\n")
    if product:
        (d / "product").write_text(product + "\n")


@pytest.fixture
def sysfs(tmp_path: Path) -> Path:
    root = tmp_path / "sys"
    attach(root, "1-1", "8086", 1, 2)  # a RealSense: not the arm
    (root / "usb1").mkdir()  # a root hub without the files
    return root


def test_finds_only_vendor_22cd_with_its_device_node(sysfs: Path, tmp_path: Path) -> None:
    attach(sysfs, "3-2", "22CD", 3, 17, "Jaco2 USB")
    found = usb.kinova_devices(sysfs, tmp_path / "dev")
    assert [(d.node, d.product) for d in found] == [(tmp_path / "dev/003/017", "Jaco2 USB")]


def test_nothing_attached_says_cable_and_power(sysfs: Path, tmp_path: Path) -> None:
    verdict = usb.usb_verdict(sysfs, tmp_path / "dev")
    assert "no USB device of vendor 22cd" in verdict and "USB cable" in verdict


def test_attached_but_not_accessible_says_permission_udev_plugdev(
    sysfs: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    attach(sysfs, "3-2", "22cd", 3, 17)
    node = tmp_path / "dev/003/017"
    node.parent.mkdir(parents=True)
    node.write_bytes(b"")
    # root passes every access check: the test plays an unprivileged user
    monkeypatch.setattr(usb.os, "access", lambda path, mode: False)
    verdict = usb.usb_verdict(sysfs, tmp_path / "dev")
    assert f"permission denied on {node}" in verdict
    assert "udev rule" in verdict and "plugdev" in verdict


def test_attached_and_accessible_points_at_another_program(sysfs: Path, tmp_path: Path) -> None:
    attach(sysfs, "3-2", "22cd", 3, 17)
    node = tmp_path / "dev/003/017"
    node.parent.mkdir(parents=True)
    node.write_bytes(b"")
    assert "another program" in usb.usb_verdict(sysfs, tmp_path / "dev")


def test_udev_rules_mentioning_the_vendor_are_found(tmp_path: Path) -> None:
    (tmp_path / "10-kinova-arm.rules").write_text(usb.UDEV_RULE + "\n")
    (tmp_path / "99-other.rules").write_text('ATTR{idVendor}=="8086"\n')
    assert usb.udev_rules((tmp_path, tmp_path / "missing")) == [tmp_path / "10-kinova-arm.rules"]
