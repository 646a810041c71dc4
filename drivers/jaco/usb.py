"""The JACO on USB as Linux sees it: attached? its device nodes accessible? udev rule, plugdev.

Kinova's SDK says "no device found" (1015) whether the arm is unplugged, off, or attached but
not accessible to this user (its comm layer skips a device it cannot open). The kernel's view
tells these apart: ``/sys/bus/usb/devices/*/idVendor`` lists what is attached, and each device's
node ``/dev/bus/usb/BBB/DDD`` must be readable and writable by the service's user, which the udev
rule (vendor 22cd, group plugdev) grants.
"""

from __future__ import annotations

import grp
import os
from dataclasses import dataclass
from pathlib import Path

KINOVA_VENDOR_ID = "22cd"
SYSFS_USB = Path("/sys/bus/usb/devices")
DEV_USB = Path("/dev/bus/usb")
UDEV_RULE_DIRS = (Path("/etc/udev/rules.d"), Path("/lib/udev/rules.d"), Path("/run/udev/rules.d"))
UDEV_RULE = (
    'SUBSYSTEM=="usb", ENV{DEVTYPE}=="usb_device", ATTR{idVendor}=="22cd", MODE:="0660", '
    'GROUP:="plugdev"'
)


@dataclass(frozen=True)
class UsbDevice:
    """One attached USB device of Kinova's vendor id and its device node."""

    sysfs: Path
    node: Path
    product: str

    @property
    def accessible(self) -> bool:
        return os.access(self.node, os.R_OK | os.W_OK)


def kinova_devices(sysfs: Path = SYSFS_USB, dev: Path = DEV_USB) -> list[UsbDevice]:
    """The attached USB devices of vendor 0x22cd (empty when sysfs is not readable)."""
    found: list = []
    try:
        entries = sorted(sysfs.iterdir())
    except OSError:
        return found
    for d in entries:
        try:
            if (d / "idVendor").read_text().strip().lower() != KINOVA_VENDOR_ID:
                continue
            bus, num = int((d / "busnum").read_text()), int((d / "devnum").read_text())
        except (OSError, ValueError):
            continue
        product = _read(d / "product") or _read(d / "idProduct") or "?"
        found.append(UsbDevice(d, dev / f"{bus:03d}" / f"{num:03d}", product))
    return found


def _read(path: Path) -> str:
    try:
        return path.read_text().strip()
    except OSError:
        return ""


def udev_rules(dirs: tuple[Path, ...] = UDEV_RULE_DIRS) -> list[Path]:
    """Rule files that mention vendor 22cd."""
    out = []
    for folder in dirs:
        try:
            files = sorted(folder.glob("*.rules"))
        except OSError:
            continue
        for f in files:
            try:
                if KINOVA_VENDOR_ID in f.read_text().lower():
                    out.append(f)
            except OSError:
                continue
    return out


def in_plugdev() -> bool | None:
    """Whether this process has the plugdev group (None when the group does not exist)."""
    try:
        gid = grp.getgrnam("plugdev").gr_gid
    except KeyError:
        return None
    return gid in os.getgroups() or os.getegid() == gid


def usb_verdict(sysfs: Path = SYSFS_USB, dev: Path = DEV_USB) -> str:
    """What to check when the SDK finds no arm, from the kernel's view of USB."""
    if not sysfs.is_dir():
        return (
            "check the arm's USB cable and power, the udev rule for vendor 22cd and that the "
            "user is in plugdev (USB not visible in sysfs here)"
        )
    devices = kinova_devices(sysfs, dev)
    if not devices:
        return (
            "no USB device of vendor 22cd (Kinova) is attached: check the USB cable and that "
            "the arm's controller is powered on"
        )
    denied = [d for d in devices if not d.accessible]
    if denied:
        nodes = ", ".join(str(d.node) for d in denied)
        return (
            f"permission denied on {nodes} (vendor 22cd): install the udev rule "
            f"({UDEV_RULE}) in /etc/udev/rules.d/10-kinova-arm.rules, reload udev, replug the "
            "arm and add the user to the plugdev group"
        )
    return (
        f"a vendor 22cd device is attached and accessible ({devices[0].node}) but the SDK found "
        "no arm: another program may hold it (Kinova's Development Center, kinova-ros); "
        "replug the arm or power-cycle its controller"
    )
