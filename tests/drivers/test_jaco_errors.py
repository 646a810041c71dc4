"""Kinova SDK return codes: every code named, and the fix for the usual ones."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from kinova_stub_build import build_stub

from drivers.jaco import errors as E

# Written here from Kinova's headers (Kinova.API.USBCommLayerUbuntu.h, the command layer's
# header and KinovaTypes.h), independently of the module's table.
HEADER_CODES = {
    1: "NO_ERROR_KINOVA",
    666: "UNKNOWN_ERROR",
    1001: "ERROR_LOAD_USB_LIBRARY",
    1007: "ERROR_JACO_CONNECTION",
    1008: "ERROR_CLAIM_INTERFACE",
    1011: "ERROR_LIBUSB_NO_DEVICE",
    1015: "ERROR_NO_DEVICE_FOUND",
    1022: "ERROR_COMM_TIMEOUT",
    2001: "ERROR_INIT_API",
    2002: "ERROR_LOAD_COMM_DLL",
    2004: "JACO_COMM_FAILED",
    2012: "ERROR_SEMAPHORE_FAILED",
    2015: "ERROR_OPEN_RS485_ACTIVATE",
    2100: "ERROR_INVALID_PARAM",
    2101: "ERROR_API_NOT_INITIALIZED",
    2102: "ERROR_INIT_DATA_STRUCTURES_METHOD",
    5003: "ERROR_FILEREADING",
    9999: "ERROR_NACK_RECEIVED",
}


@pytest.mark.parametrize(("code", "name"), sorted(HEADER_CODES.items()))
def test_codes_carry_the_headers_names(code: int, name: str) -> None:
    assert E.code_name(code) == name


def test_every_code_of_both_layers_is_named() -> None:
    comm = set(range(1001, 1023)) | {666, 9999}
    command = set(range(2001, 2016)) | {2100, 2101, 2102}
    assert comm | command | {5001, 5002, 5003, 1} == set(E.CODES)
    assert len({name for name, _ in E.CODES.values()}) == len(E.CODES)


def test_an_unknown_code_is_said_to_be_unknown() -> None:
    assert E.describe_code(4242) == "4242 (not a code of Kinova's SDK)"


def test_comm_layer_not_found_and_not_beside_says_put_it_on_ld_library_path(
    tmp_path: Path,
) -> None:
    line = E.explain("InitAPI", 2002, tmp_path / "USBCommandLayerUbuntu.so")
    assert line.startswith("JACO: InitAPI returned 2002 (ERROR_LOAD_COMM_DLL: ")
    assert "USBCommLayerUbuntu.so is not on the library path" in line
    assert "LD_LIBRARY_PATH" in line and "\n" not in line


def test_comm_layer_beside_the_command_layer_names_the_folder_to_export(tmp_path: Path) -> None:
    lib = build_stub(tmp_path)
    shutil.copy(lib, tmp_path / E.COMM_LAYER_NAME)  # any loadable library stands in
    line = E.explain("InitAPI", 2002, lib)
    assert f"export LD_LIBRARY_PATH={tmp_path} " in line


def test_comm_layer_beside_but_unloadable_says_why(tmp_path: Path) -> None:
    (tmp_path / E.COMM_LAYER_NAME).write_bytes(b"not an ELF file")
    line = E.explain("InitAPI", 2002, tmp_path / "USBCommandLayerUbuntu.so")
    assert f"{tmp_path / E.COMM_LAYER_NAME} cannot be loaded" in line


def test_no_device_found_gives_the_usb_checks(tmp_path: Path) -> None:
    line = E.explain("InitAPI", 1015, tmp_path / "x.so")
    assert "ERROR_NO_DEVICE_FOUND" in line and ("USB cable" in line or "udev" in line)


def test_a_claimed_interface_names_the_other_programs(tmp_path: Path) -> None:
    assert "Development Center" in E.explain("InitAPI", 1008, tmp_path / "x.so")
