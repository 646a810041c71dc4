"""The return codes of Kinova's USB SDK, named, and what a user can do about the usual ones.

Two layers return codes through the command layer's functions: the command layer itself
(``USBCommandLayerUbuntu.so``, codes 2001–2102) and the USB communication layer it loads
(``USBCommLayerUbuntu.so``, codes 1001–1022, 666 and 9999), plus the file codes 5001–5003 of
the types header. :data:`CODES` names every one with its meaning, in this project's words.

:func:`explain` turns a failed call into one line: the function, the code and its name, what it
means and, for the codes a first run meets (the comm layer not found, no arm on USB, the USB
device not accessible, the arm taken by another program), what to check. The evidence for a
"no device" verdict (is a vendor 0x22cd device attached? are its device nodes accessible?) comes
from :mod:`drivers.jaco.usb`: the SDK answers "no device found" in all these cases.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from drivers.jaco.usb import usb_verdict

NO_ERROR_KINOVA = 1
ERROR_LOAD_COMM_DLL = 2002
ERROR_NO_DEVICE_FOUND = 1015
#: The file name the command layer dlopens for its USB comm layer (no path: the dynamic
#: linker's search, LD_LIBRARY_PATH included, finds it; LD_LIBRARY_PATH is read at process start).
COMM_LAYER_NAME = "USBCommLayerUbuntu.so"

#: code -> (name, meaning).
CODES: dict[int, tuple[str, str]] = {
    1: ("NO_ERROR_KINOVA", "success"),
    666: ("UNKNOWN_ERROR", "an error of unknown origin"),
    # the USB communication layer
    1001: ("ERROR_LOAD_USB_LIBRARY", "the comm layer could not load libusb"),
    1002: ("ERROR_OPEN_METHOD", "libusb's open function is missing"),
    1003: ("ERROR_WRITE_METHOD", "libusb's write function is missing"),
    1004: ("ERROR_READ_METHOD", "libusb's read function is missing"),
    1005: ("ERROR_READ_INT_METHOD", "libusb's interrupt read function is missing"),
    1006: ("ERROR_FREE_LIBRARY", "libusb could not be unloaded"),
    1007: ("ERROR_JACO_CONNECTION", "the USB link to the arm failed"),
    1008: ("ERROR_CLAIM_INTERFACE", "the arm's USB interface could not be claimed"),
    1009: ("ERROR_UNKNOWN_DEVICE", "the device is of an unknown type"),
    1010: ("ERROR_NOT_INITIALIZED", "the comm layer's function was not initialized"),
    1011: ("ERROR_LIBUSB_NO_DEVICE", "libusb lost the device"),
    1012: ("ERROR_LIBUSB_BUSY", "libusb was busy"),
    1013: ("ERROR_LIBUSB_NOT_SUPPORTED", "the operation is not supported by this libusb"),
    1014: ("ERROR_SENDPACKET_UNKNOWN", "a packet could not be sent (unknown cause)"),
    1015: ("ERROR_NO_DEVICE_FOUND", "no arm found on USB"),
    1016: ("ERROR_OPERATION_INCOMPLETED", "the operation was not completed"),
    1017: ("ERROR_RS485_INVALID_HANDLE", "an invalid RS-485 handle"),
    1018: ("ERROR_RS485_IO_PENDING", "an RS-485 transfer is still pending"),
    1019: ("ERROR_RS485_NOT_ENOUGH_MEMORY", "not enough memory for the RS-485 transfer"),
    1020: ("ERROR_RS485_TIMEOUT", "an RS-485 transfer timed out"),
    1021: ("ERROR_FUNCTION_NOT_ACCESSIBLE", "the USB function is not available now"),
    1022: ("ERROR_COMM_TIMEOUT", "the arm did not answer in time"),
    9999: ("ERROR_NACK_RECEIVED", "the arm refused the command (NACK)"),
    # the command layer
    2001: ("ERROR_INIT_API", "the API could not be initialized"),
    2002: ("ERROR_LOAD_COMM_DLL", "the command layer could not load its USB comm layer"),
    2003: ("JACO_NACK_FIRST", "the arm refused the first packet"),
    2004: ("JACO_COMM_FAILED", "the communication with the arm failed"),
    2005: ("JACO_NACK_NORMAL", "the arm refused a packet"),
    2006: ("ERROR_INIT_COMM_METHOD", "the comm layer lacks its initialization function"),
    2007: ("ERROR_CLOSE_METHOD", "the comm layer lacks its close function"),
    2008: ("ERROR_GET_DEVICE_COUNT_METHOD", "the comm layer lacks its device count function"),
    2009: ("ERROR_SEND_PACKET_METHOD", "the comm layer lacks its send function"),
    2010: ("ERROR_SET_ACTIVE_DEVICE_METHOD", "the comm layer lacks its device selection"),
    2011: ("ERROR_GET_DEVICES_LIST_METHOD", "the comm layer lacks its device list function"),
    2012: ("ERROR_SEMAPHORE_FAILED", "the SDK's system semaphore could not be set up"),
    2013: ("ERROR_SCAN_FOR_NEW_DEVICE", "the comm layer lacks its device scan function"),
    2014: ("ERROR_GET_ACTIVE_DEVICE_METHOD", "the comm layer lacks its active device query"),
    2015: ("ERROR_OPEN_RS485_ACTIVATE", "the comm layer lacks its RS-485 activation"),
    2100: ("ERROR_INVALID_PARAM", "a parameter is not valid"),
    2101: ("ERROR_API_NOT_INITIALIZED", "the API is not initialized"),
    2102: ("ERROR_INIT_DATA_STRUCTURES_METHOD", "the comm layer lacks its data initialization"),
    # files (firmware and configuration)
    5001: ("ERROR_UNKNOWFILE", "the file does not exist or is not recognized"),
    5002: ("ERROR_MEMORY", "out of memory"),
    5003: ("ERROR_FILEREADING", "the file could not be read (permissions?)"),
}


def code_name(code: int) -> str | None:
    entry = CODES.get(code)
    return entry[0] if entry else None


def describe_code(code: int) -> str:
    """``1015 (ERROR_NO_DEVICE_FOUND: no arm found on USB)``; unknown codes as the number."""
    entry = CODES.get(code)
    return f"{code} ({entry[0]}: {entry[1]})" if entry else f"{code} (not a code of Kinova's SDK)"


def comm_layer_hint(sdk_lib: Path) -> str:
    """What to do when the command layer cannot load its comm layer (code 2002)."""
    beside = sdk_lib.parent / COMM_LAYER_NAME
    if not beside.is_file():
        return (
            f"{COMM_LAYER_NAME} is not on the library path: put the folder that holds it "
            f"(the SDK's library folder) on LD_LIBRARY_PATH before starting cableplug, "
            f"or install both libraries into /usr/lib"
        )
    try:  # the file is there; a dependency (libusb) may be what is missing
        ctypes.CDLL(str(beside), mode=ctypes.RTLD_LOCAL)
    except OSError as e:
        return f"{beside} cannot be loaded: {e} (install libusb-1.0-0)"
    return (
        f"{COMM_LAYER_NAME} is in {beside.parent} but not on the library path: "
        f"export LD_LIBRARY_PATH={beside.parent} before starting cableplug "
        f"(under systemd in /etc/default/cableplug)"
    )


def hint(code: int, sdk_lib: Path) -> str | None:
    """The fix for the codes a first run meets; None for the others."""
    if code == ERROR_LOAD_COMM_DLL:
        return comm_layer_hint(sdk_lib)
    if code in (ERROR_NO_DEVICE_FOUND, 1011, 1007):
        return usb_verdict()
    if code == 1008:
        return (
            "another program holds the arm (Kinova's Development Center, kinova-ros, another "
            "cableplug): stop it"
        )
    if code == 1001:
        return "install libusb-1.0-0 (apt-get install libusb-1.0-0)"
    if code in (2006, 2007, 2008, 2009, 2010, 2011, 2013, 2014, 2015, 2102):
        return (
            f"the {COMM_LAYER_NAME} found is not the one of this command layer: use the pair "
            "from the same SDK release"
        )
    if code == 2012:
        return "the SDK's named semaphore in /dev/shm could not be opened: check /dev/shm"
    return None


def explain(function: str, code: int, sdk_lib: Path) -> str:
    """One line: ``JACO: InitAPI returned 1015 (...): <the fix>``."""
    line = f"JACO: {function} returned {describe_code(code)}"
    fix = hint(code, sdk_lib)
    return f"{line}: {fix}" if fix else line
