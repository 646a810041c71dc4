"""`cableplug doctor [--config FILE]`: the preflight a person runs before the first run.

One line per check: ``ok``, ``problem`` (with the fix) or ``skip`` (not used by this
configuration); the exit status is 1 when any check found a problem, 2 when the configuration
cannot be loaded. The checks, in order:

- the configuration (loaded and validated as `cableplug serve` would);
- the arm (``[arm] driver = "jaco"``): Kinova's command layer (found, loadable, its functions),
  its comm layer (found on the library path as the command layer will look for it, its
  functions), USB (a vendor 0x22cd device attached, its device node readable and writable, a
  udev rule for it, the plugdev group), and an arm on the bus (InitAPI and the device list, in a
  child process, in the safe order: drivers/jaco/probe.py);
- the cameras (``driver = "realsense"``): the recording readable, or pyrealsense2 installed and
  the configured serial among the devices present;
- the Zenoh endpoints this service listens on: free (no other process bound to the port);
- numba's cache of the modelling kernels: filled (else the first start compiles for tens of
  seconds), and writable.
"""

from __future__ import annotations

import argparse
import ctypes
import errno
import os
import socket
import sys
from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass
from pathlib import Path

from service.cli.common import add_config_arg
from service.config import ConfigError, ServiceConfig, load_config

#: Functions the command layer takes from its comm layer (it fails with 2006-2015 without them).
COMM_LAYER_FUNCTIONS = (
    "InitCommunication",
    "CloseCommunication",
    "GetDeviceCount",
    "SendPacket",
    "SetActiveDevice",
    "GetActiveDevice",
    "GetDevices",
    "ScanForNewDevice",
    "OpenRS485_Activate",
)


@dataclass(frozen=True)
class Check:
    """One line of the report: status is "ok", "problem" or "skip"."""

    status: str
    name: str
    detail: str
    fix: str = ""

    def line(self) -> str:
        text = f"{self.status:<8} {self.name}: {self.detail}"
        return f"{text} -> {self.fix}" if self.fix else text


def ok(name: str, detail: str) -> Check:
    return Check("ok", name, detail)


def problem(name: str, detail: str, fix: str = "") -> Check:
    return Check("problem", name, detail, fix)


def skip(name: str, detail: str) -> Check:
    return Check("skip", name, detail)


# -- the arm ------------------------------------------------------------------------------------


def check_arm(cfg: ServiceConfig) -> Iterator[Check]:
    if cfg.arm.driver != "jaco":
        yield skip("arm", f"driver {cfg.arm.driver!r}: no SDK, no USB needed")
        return
    from drivers.jaco.sdk import PROTOTYPES, resolve_library_path

    path = resolve_library_path(cfg.arm.jaco.sdk_lib)
    lib = yield from _command_layer(path, PROTOTYPES)
    comm = yield from _comm_layer(path)
    yield from check_usb()
    if lib and comm:
        yield _arm_on_bus(path, cfg.arm.jaco.serial)
    else:
        yield skip("arm on the bus", "not asked: the SDK is not usable (above)")


def _command_layer(path: Path, prototypes: dict) -> Generator[Check, None, bool]:
    name = "SDK command layer"
    if not path.is_file():
        yield problem(
            name,
            f"{path} not found",
            "install Kinova's SDK (USBCommandLayerUbuntu.so) and set [arm.jaco] sdk_lib or "
            "$KINOVA_SDK_LIB to its path",
        )
        return False
    try:
        lib = ctypes.CDLL(str(path), mode=ctypes.RTLD_LOCAL)
    except OSError as e:
        yield problem(name, f"{path} cannot be loaded: {e}", "use the x86_64 library of the SDK")
        return False
    missing = [f for f in prototypes if not hasattr(lib, f)]
    if missing:
        yield problem(name, f"{path} lacks {', '.join(missing)}", "not Kinova's command layer?")
        return False
    yield ok(name, f"{path} loads, its {len(prototypes)} functions present")
    return True


def _comm_layer(command_layer: Path) -> Generator[Check, None, bool]:
    from drivers.jaco.errors import COMM_LAYER_NAME, comm_layer_hint

    name = "SDK comm layer"
    try:  # by name, as the command layer dlopens it: LD_LIBRARY_PATH, then the system folders
        lib = ctypes.CDLL(COMM_LAYER_NAME, mode=ctypes.RTLD_LOCAL)
    except OSError as e:
        yield problem(
            name, f"{COMM_LAYER_NAME} not loadable by name ({e})", comm_layer_hint(command_layer)
        )
        return False
    missing = [f for f in COMM_LAYER_FUNCTIONS if not hasattr(lib, f)]
    if missing:
        yield problem(
            name,
            f"{COMM_LAYER_NAME} lacks {', '.join(missing)}",
            "use the comm layer of the same SDK release as the command layer",
        )
        return False
    yield ok(name, f"{COMM_LAYER_NAME} found on the library path, its functions present")
    return True


def check_usb() -> Iterator[Check]:
    from drivers.jaco import usb

    devices = usb.kinova_devices()
    if not devices:
        yield problem(
            "USB",
            "no device of vendor 22cd (Kinova) attached",
            "check the arm's USB cable and that its controller is powered on",
        )
    for d in devices:
        if d.accessible:
            yield ok("USB", f"{d.product} at {d.node}: readable and writable")
        else:
            yield problem(
                "USB",
                f"{d.product} at {d.node}: permission denied",
                "install the udev rule (below), reload udev, replug the arm",
            )
    rules = usb.udev_rules()
    if rules:
        yield ok("udev rule", ", ".join(str(r) for r in rules))
    else:
        yield problem(
            "udev rule",
            "no rule for vendor 22cd in /etc/udev/rules.d",
            f"/etc/udev/rules.d/10-kinova-arm.rules: {usb.UDEV_RULE}; then "
            "`udevadm control --reload-rules` and replug",
        )
    member = usb.in_plugdev()
    if os.geteuid() == 0:
        yield ok("plugdev", "running as root (the service's user needs the group)")
    elif member:
        yield ok("plugdev", "this user is in plugdev")
    else:
        yield problem(
            "plugdev",
            "this user is not in plugdev" if member is False else "no plugdev group",
            "usermod -aG plugdev $USER (then log in again)",
        )


def _arm_on_bus(path: Path, serial: str | None) -> Check:
    from drivers.jaco.errors import NO_ERROR_KINOVA, explain
    from drivers.jaco.probe import probe

    name = "arm on the bus"
    r = probe(str(path))
    if "error" in r:
        return problem(name, r["error"])
    if r["init"] != NO_ERROR_KINOVA:
        return problem(name, explain("InitAPI", r["init"], path).removeprefix("JACO: "))
    if "devices_error" in r:
        return problem(name, r["devices_error"].removeprefix("JACO: "))
    serials = r.get("devices", [])
    if not serials:
        return problem(name, "InitAPI succeeded but GetDevices found no arm", "replug the arm")
    if serial is not None and serial not in serials:
        return problem(name, f"no arm with serial {serial!r}; found {serials}", "[arm.jaco] serial")
    return ok(name, f"found {', '.join(serials)}")


# -- the cameras --------------------------------------------------------------------------------


def check_cameras(cfg: ServiceConfig) -> Iterator[Check]:
    for which in ("wrist", "head"):
        cam = getattr(cfg.cameras, which)
        name = f"camera {which}"
        if cam.driver != "realsense":
            yield skip(name, f"driver {cam.driver!r}")
        elif cam.realsense.bag is not None:
            yield _recording(name, Path(cam.realsense.bag))
        else:
            yield _live(name, cam.realsense.serial)


def _recording(name: str, path: Path) -> Check:
    from drivers.recording_format import recording_format

    try:
        kind = recording_format(path)
        with open(path, "rb") as f:
            f.read(1)
    except (OSError, ValueError) as e:
        return problem(name, f"recording {path}: {e}", "record it again or fix the path")
    return ok(name, f"recording {path} readable ({kind})")


def _live(name: str, serial: str | None) -> Check:
    try:
        import pyrealsense2 as rs
    except ImportError:
        return problem(name, "pyrealsense2 is not installed", "pip install 'cableplug[realsense]'")
    try:
        serials = [d.get_info(rs.camera_info.serial_number) for d in rs.context().query_devices()]
    except RuntimeError as e:
        return problem(name, f"librealsense cannot list devices: {e}", "Intel's udev rules")
    if not serials:
        return problem(name, "no RealSense attached", "USB 3 cable; Intel's udev rules")
    if serial is not None and serial not in serials:
        return problem(name, f"serial {serial} not attached; found {serials}", "the serial")
    return ok(name, f"RealSense {serial or serials[0]} attached")


# -- the bus ------------------------------------------------------------------------------------


def listen_endpoints(cfg: ServiceConfig) -> list[str]:
    """The endpoints the service's Zenoh session will listen on (its mode's, if per mode)."""
    import json

    from service.bus.zenoh_config import zenoh_config

    conf = zenoh_config(cfg.bus)
    raw = json.loads(conf.get_json("listen/endpoints"))
    if isinstance(raw, dict):
        raw = raw.get(json.loads(conf.get_json("mode")) or "peer", [])
    return [str(e) for e in raw]


def port_taken(host: str, port: int, kind: int) -> bool:
    """Whether binding ``host:port`` fails with EADDRINUSE (another process listens there)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, kind) as s:
        try:
            s.bind((host, port))
        except OSError as e:
            if e.errno == errno.EADDRINUSE:
                return True
            raise
    return False


def check_bus(cfg: ServiceConfig) -> Iterator[Check]:
    try:
        endpoints = listen_endpoints(cfg)
    except Exception as e:  # noqa: BLE001 - a bad bus section is the finding
        yield problem("zenoh", f"the session's configuration: {e}", "fix [bus] or its json5 file")
        return
    fixed = False
    for ep in endpoints:
        proto, _, addr = ep.partition("/")
        host, _, port_s = addr.split("#")[0].rpartition(":")
        host = host.strip("[]")
        if proto not in ("tcp", "udp") or not port_s.isdigit() or int(port_s) == 0:
            continue
        fixed = True
        kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
        try:
            taken = port_taken(host, int(port_s), kind)
        except OSError as e:
            yield problem("zenoh", f"{ep}: cannot listen there: {e}", "an address of this host")
            continue
        if taken:
            yield problem(
                "zenoh",
                f"{ep} is taken by another process",
                "stop it (another cableplug? `ss -ltnp`) or listen elsewhere ([bus] listen)",
            )
        else:
            yield ok("zenoh", f"{ep} free")
    if not fixed:
        yield ok("zenoh", "no fixed listen port (the session picks a free one)")


# -- numba --------------------------------------------------------------------------------------


def check_numba() -> Iterator[Check]:
    import numba

    from service.modeling import kernels, prepare_kernels

    kernels.warm_up()
    used = [
        v
        for m in (kernels, prepare_kernels)
        for v in vars(m).values()
        if isinstance(v, numba.core.registry.CPUDispatcher)
        and v.stats.cache_hits | v.stats.cache_misses
    ]
    misses = sum(sum(d.stats.cache_misses.values()) for d in used)
    # numba keeps a dispatcher's cache locator on a private attribute; "?" when it moves
    cache = getattr(used[0], "_cache", None) if used else None
    folder = Path(getattr(cache, "_cache_path", "?"))
    writable = os.access(folder, os.W_OK) if folder.exists() else os.access(folder.parent, os.W_OK)
    if misses:
        if writable:
            yield problem(
                "numba cache",
                f"{misses} kernels were not cached: compiled now into {folder}",
                "run doctor again to confirm (the bootstrap fills it)",
            )
        else:
            yield problem(
                "numba cache",
                f"{folder} is not writable: every start compiles the kernels",
                "set NUMBA_CACHE_DIR to a writable folder (the systemd unit uses /var/cache)",
            )
        return
    yield ok("numba cache", f"{len(used)} kernels loaded from {folder}")


# -- the command --------------------------------------------------------------------------------


def checks(cfg: ServiceConfig) -> Iterator[Check]:
    sections: list[Callable[[], Iterator[Check]]] = [
        lambda: check_arm(cfg),
        lambda: check_cameras(cfg),
        lambda: check_bus(cfg),
        check_numba,
    ]
    for section in sections:
        try:
            yield from section()
        except Exception as e:  # noqa: BLE001 - a check that breaks is a finding, not a crash
            yield problem("doctor", f"a check failed: {type(e).__name__}: {e}")


def main(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        for line in str(e).splitlines():
            print(Check("problem", "configuration", line).line())
        return 2
    source = args.config or "built-in defaults (the simulator)"
    print(ok("configuration", f"{source} valid").line())
    found = False
    for check in checks(cfg):
        print(check.line(), flush=True)
        found |= check.status == "problem"
    print("doctor: problems found" if found else "doctor: ready", file=sys.stderr)
    return 1 if found else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("doctor", help="preflight checks before the first run")
    add_config_arg(p)
    p.set_defaults(func=main)
