"""Kinova's USB command layer (``USBCommandLayerUbuntu.so``) through ctypes.

Structures and enums follow ``KinovaTypes.h`` and ``Kinova.API.USBCommLayerUbuntu.h`` of
kinova-ros field by field (C enums are 4-byte ints, ``int &`` parameters are pointers at the C
ABI). Only the functions the driver uses are declared, each with its argument and return types.

Every function returns an int; anything other than ``NO_ERROR_KINOVA`` (1) raises
:class:`SdkError` naming the function, the code, its meaning and, for the usual ones, the fix
(drivers/jaco/errors.py). The exception is ``GetDevices``, whose return value is the device
count and whose status comes back through its ``int &result`` argument.

The library path: ``sdk_lib`` from the configuration if set, else the environment variable
``KINOVA_SDK_LIB``, else :data:`DEFAULT_SDK_LIB` (where kinova-ros's install puts it). The
command layer loads its comm layer ``USBCommLayerUbuntu.so`` by name, through the dynamic
linker's search path (``LD_LIBRARY_PATH``, then the system folders such as /usr/lib).
"""

from __future__ import annotations

import ctypes
import enum
import os
from pathlib import Path

from drivers.jaco.errors import NO_ERROR_KINOVA, explain
from drivers.protocol import DriverError

DEFAULT_SDK_LIB = "/usr/lib/USBCommandLayerUbuntu.so"
SDK_LIB_ENV = "KINOVA_SDK_LIB"

MAX_KINOVA_DEVICE = 20
SERIAL_LENGTH = 20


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


class SdkError(DriverError):
    """An SDK function returned an error code: ``function``, ``code``."""

    def __init__(self, message: str, function: str, code: int) -> None:
        super().__init__(message)
        self.function, self.code = function, code


class KinovaSDK:
    """The loaded library with declared prototypes and checked calls. Not thread-safe: the
    caller serialises calls (the SDK is not documented as reentrant)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise DriverError(
                f"JACO: Kinova SDK library {self.path} not found: install Kinova's SDK (the "
                f"command layer USBCommandLayerUbuntu.so) and set [arm.jaco] sdk_lib or "
                f"${SDK_LIB_ENV} to its path"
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
        """Call ``name``; raise SdkError unless it returns NO_ERROR_KINOVA."""
        code = getattr(self.lib, name)(*args)
        if code != NO_ERROR_KINOVA:
            raise SdkError(explain(name, code, self.path), name, code)

    def get_devices(self) -> list[KinovaDevice]:
        """``GetDevices``: the devices on the bus (its return value is the count)."""
        devices = DeviceList()
        result = _i(0)
        count = self.lib.GetDevices(devices, ctypes.byref(result))
        if result.value != NO_ERROR_KINOVA:
            raise SdkError(
                explain("GetDevices", result.value, self.path), "GetDevices", result.value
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
