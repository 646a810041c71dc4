"""Kinova's USB command layer (``Kinova.API.USBCommandLayerUbuntu.so``) through ctypes.

Structures and enums follow ``KinovaTypes.h`` and ``Kinova.API.USBCommLayerUbuntu.h`` of
kinova-ros field by field (C enums are 4-byte ints, ``int &`` parameters are pointers at the C
ABI). Only the functions the driver uses are declared, each with its argument and return types.

Every function returns an int; anything other than ``NO_ERROR_KINOVA`` (1) raises
:class:`~drivers.protocol.DriverError` naming the function and the code. The exception is
``GetDevices``, whose return value is the device count and whose status comes back through its
``int &result`` argument.

The library path: ``sdk_lib`` from the configuration if set, else the environment variable
``KINOVA_SDK_LIB``, else :data:`DEFAULT_SDK_LIB` (where Kinova's SDK installer puts it).
"""

from __future__ import annotations

import ctypes
import enum
import os
from pathlib import Path

from drivers.protocol import DriverError

DEFAULT_SDK_LIB = "/opt/JACO-SDK/API/Kinova.API.USBCommandLayerUbuntu.so"
SDK_LIB_ENV = "KINOVA_SDK_LIB"

NO_ERROR_KINOVA = 1
MAX_KINOVA_DEVICE = 20
SERIAL_LENGTH = 20

#: Error codes of Kinova.API.USBCommandLayerUbuntu.h, for messages.
ERROR_NAMES = {
    2001: "ERROR_INIT_API",
    2002: "ERROR_LOAD_COMM_DLL",
    2003: "JACO_NACK_FIRST",
    2004: "JACO_COMM_FAILED",
    2005: "JACO_NACK_NORMAL",
    2006: "ERROR_INIT_COMM_METHOD",
    2007: "ERROR_CLOSE_METHOD",
    2008: "ERROR_GET_DEVICE_COUNT_METHOD",
    2009: "ERROR_SEND_PACKET_METHOD",
    2010: "ERROR_SET_ACTIVE_DEVICE_METHOD",
    2011: "ERROR_GET_DEVICES_LIST_METHOD",
    2012: "ERROR_SEMAPHORE_FAILED",
    2013: "ERROR_SCAN_FOR_NEW_DEVICE",
    2014: "ERROR_GET_ACTIVE_DEVICE_METHOD",
    2015: "ERROR_OPEN_RS485_ACTIVATE",
    2100: "ERROR_INVALID_PARAM",
    2101: "ERROR_API_NOT_INITIALIZED",
    2102: "ERROR_INIT_DATA_STRUCTURES_METHOD",
}


class PositionType(enum.IntEnum):
    """``POSITION_TYPE``: how the firmware reads a trajectory point."""

    NOMOVEMENT_POSITION = 0
    CARTESIAN_POSITION = 1
    ANGULAR_POSITION = 2
    RETRACTED = 3
    PREDEFINED1 = 4
    PREDEFINED2 = 5
    PREDEFINED3 = 6
    CARTESIAN_VELOCITY = 7
    ANGULAR_VELOCITY = 8
    PREDEFINED4 = 9
    PREDEFINED5 = 10
    ANY_TRAJECTORY = 11
    TIME_DELAY = 12


class HandMode(enum.IntEnum):
    """``HAND_MODE``: how the fingers of a trajectory point are read."""

    HAND_NOMOVEMENT = 0
    POSITION_MODE = 1
    VELOCITY_MODE = 2
    NO_FINGER = 3
    ONE_FINGER = 4
    TWO_FINGERS = 5
    THREE_FINGERS = 6


_f = ctypes.c_float
_i = ctypes.c_int


class AngularInfo(ctypes.Structure):
    """One value per actuator; degrees or deg/s depending on the context."""

    _fields_ = [(f"Actuator{k}", _f) for k in range(1, 8)]


class CartesianInfo(ctypes.Structure):
    _fields_ = [("X", _f), ("Y", _f), ("Z", _f), ("ThetaX", _f), ("ThetaY", _f), ("ThetaZ", _f)]


class FingersPosition(ctypes.Structure):
    _fields_ = [("Finger1", _f), ("Finger2", _f), ("Finger3", _f)]


class AngularPosition(ctypes.Structure):
    _fields_ = [("Actuators", AngularInfo), ("Fingers", FingersPosition)]


class CartesianPosition(ctypes.Structure):
    _fields_ = [("Coordinates", CartesianInfo), ("Fingers", FingersPosition)]


class UserPosition(ctypes.Structure):
    _fields_ = [
        ("Type", _i),  # POSITION_TYPE
        ("Delay", _f),
        ("CartesianPosition", CartesianInfo),
        ("Actuators", AngularInfo),
        ("HandMode", _i),  # HAND_MODE
        ("Fingers", FingersPosition),
    ]


class Limitation(ctypes.Structure):
    _fields_ = [
        ("speedParameter1", _f),
        ("speedParameter2", _f),
        ("speedParameter3", _f),
        ("forceParameter1", _f),
        ("forceParameter2", _f),
        ("forceParameter3", _f),
        ("accelerationParameter1", _f),
        ("accelerationParameter2", _f),
        ("accelerationParameter3", _f),
    ]


class TrajectoryPoint(ctypes.Structure):
    _fields_ = [
        ("Position", UserPosition),
        ("LimitationsActive", _i),
        ("SynchroType", _i),
        ("Limitations", Limitation),
    ]


class KinovaDevice(ctypes.Structure):
    """A device the library can talk to (Kinova.API.USBCommLayerUbuntu.h)."""

    _fields_ = [
        ("SerialNumber", ctypes.c_char * SERIAL_LENGTH),
        ("Model", ctypes.c_char * SERIAL_LENGTH),
        ("VersionMajor", _i),
        ("VersionMinor", _i),
        ("VersionRelease", _i),
        ("DeviceType", _i),
        ("DeviceID", _i),
    ]


DeviceList = KinovaDevice * MAX_KINOVA_DEVICE

#: name -> (argtypes, restype) of every function the driver calls.
PROTOTYPES: dict[str, tuple[list[type], type]] = {
    "InitAPI": ([], _i),
    "CloseAPI": ([], _i),
    "RefresDevicesList": ([], _i),
    "GetDevices": ([DeviceList, ctypes.POINTER(_i)], _i),
    "SetActiveDevice": ([KinovaDevice], _i),
    "StartControlAPI": ([], _i),
    "StopControlAPI": ([], _i),
    "InitFingers": ([], _i),
    "SendAdvanceTrajectory": ([TrajectoryPoint], _i),
    "EraseAllTrajectories": ([], _i),
    "GetAngularPosition": ([ctypes.POINTER(AngularPosition)], _i),
    "GetAngularVelocity": ([ctypes.POINTER(AngularPosition)], _i),
}


def resolve_library_path(configured: str | None) -> Path:
    """The SDK library to load: ``configured``, else ``$KINOVA_SDK_LIB``, else the default."""
    return Path(configured or os.environ.get(SDK_LIB_ENV) or DEFAULT_SDK_LIB)


def describe_code(code: int) -> str:
    """``2101 (ERROR_API_NOT_INITIALIZED)``."""
    name = ERROR_NAMES.get(code)
    return f"{code} ({name})" if name else str(code)


class KinovaSDK:
    """The loaded library with declared prototypes and checked calls. Not thread-safe: the
    caller serialises calls (the SDK is not documented as reentrant)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise DriverError(
                f"JACO: Kinova SDK library {self.path} not found; expected the file "
                f"Kinova.API.USBCommandLayerUbuntu.so (set [arm.jaco] sdk_lib or ${SDK_LIB_ENV})"
            )
        try:
            # RTLD_GLOBAL: the command layer dlopens its USB comm layer, as kinova-ros does.
            self.lib = ctypes.CDLL(str(self.path), mode=ctypes.RTLD_GLOBAL)
        except OSError as e:
            raise DriverError(f"JACO: cannot load Kinova SDK library {self.path}: {e}") from None
        for name, (argtypes, restype) in PROTOTYPES.items():
            try:
                fn = getattr(self.lib, name)
            except AttributeError:
                raise DriverError(
                    f"JACO: {self.path} does not export {name}; expected Kinova's USB command layer"
                ) from None
            fn.argtypes = argtypes
            fn.restype = restype

    def call(self, name: str, *args: object) -> None:
        """Call ``name``; raise DriverError unless it returns NO_ERROR_KINOVA."""
        code = getattr(self.lib, name)(*args)
        if code != NO_ERROR_KINOVA:
            raise DriverError(
                f"JACO: {name} returned {describe_code(code)}, expected NO_ERROR_KINOVA (1)"
            )

    def get_devices(self) -> list[KinovaDevice]:
        """``GetDevices``: the devices on the bus (its return value is the count)."""
        devices = DeviceList()
        result = _i(0)
        count = self.lib.GetDevices(devices, ctypes.byref(result))
        if result.value != NO_ERROR_KINOVA:
            raise DriverError(
                f"JACO: GetDevices reported {describe_code(result.value)}, expected "
                "NO_ERROR_KINOVA (1)"
            )
        if not 0 <= count <= MAX_KINOVA_DEVICE:
            raise DriverError(f"JACO: GetDevices returned count {count}, expected 0..20")
        return [devices[k] for k in range(count)]

    def angular(self, name: str) -> AngularPosition:
        """``GetAngularPosition`` or ``GetAngularVelocity`` into a fresh structure."""
        out = AngularPosition()
        self.call(name, ctypes.byref(out))
        return out

    def send_advance_trajectory(self, point: TrajectoryPoint) -> None:
        self.call("SendAdvanceTrajectory", point)
