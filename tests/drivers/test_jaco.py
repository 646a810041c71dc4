"""JacoArm against a stub of Kinova's SDK (tests/drivers/kinova_stub.c, built here with gcc).

The stub has the SDK's symbols and KinovaTypes.h's layouts, written independently of the ctypes
in drivers/jaco/sdk.py, and records every call with CLOCK_MONOTONIC time and the calling thread.
"""

from __future__ import annotations

import asyncio
import ctypes
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from kinova_stub_build import build_stub

from drivers.config import JacoConfig
from drivers.jaco import JacoArm
from drivers.jaco import sdk as K
from drivers.protocol import Arm, DriverError
from service.clock import MonotonicClock, ScaledClock

SEND = "SendAdvanceTrajectory"
START_UP = [
    "InitAPI",
    "RefresDevicesList",
    "GetDevices",
    "SetActiveDevice",
    "StartControlAPI",
    SEND,
    "InitFingers",
]
STOP = [SEND, "EraseAllTrajectories", "StopControlAPI", "CloseAPI"]


class Record(ctypes.Structure):
    _fields_ = [
        ("name", ctypes.c_char * 32),
        ("t_ns", ctypes.c_longlong),
        ("tid", ctypes.c_longlong),
        ("pos_type", ctypes.c_int),
        ("delay", ctypes.c_float),
        ("actuators", ctypes.c_float * 7),
        ("hand_mode", ctypes.c_int),
        ("fingers", ctypes.c_float * 3),
        ("limitations_active", ctypes.c_int),
        ("synchro_type", ctypes.c_int),
        ("serial", ctypes.c_char * 20),
    ]


class Stub:
    """The stub library as the test sees it (the same dlopen handle the driver uses)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.lib = ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
        self.lib.stub_set_result.argtypes = [ctypes.c_char_p, ctypes.c_int]
        self.lib.stub_add_device.argtypes = [ctypes.c_char_p, ctypes.c_int]
        self.lib.stub_sizeof.argtypes = [ctypes.c_char_p]
        self.lib.stub_offsetof.argtypes = [ctypes.c_char_p]
        self.lib.stub_get.argtypes = [ctypes.c_int, ctypes.POINTER(Record)]
        f7, f3 = ctypes.c_float * 7, ctypes.c_float * 3
        self.lib.stub_set_readings.argtypes = [f7, f7, f3]
        self.lib.stub_unsafe_calls.restype = ctypes.c_int

    def reset(self) -> None:
        self.lib.stub_reset()
        self.lib.stub_add_device(b"PJ00000001", 7)

    def records(self) -> list[Record]:
        out = []
        for i in range(self.lib.stub_count()):
            r = Record()
            self.lib.stub_get(i, ctypes.byref(r))
            out.append(r)
        return out

    def names(self) -> list[str]:
        return [r.name.decode() for r in self.records()]

    def sends(self) -> list[Record]:
        return [r for r in self.records() if r.name == SEND.encode()]

    def set_result(self, name: str, code: int) -> None:
        self.lib.stub_set_result(name.encode(), code)

    def set_readings(self, angles_deg, speeds_degps, fingers=(0.0, 0.0, 0.0)) -> None:
        f7, f3 = ctypes.c_float * 7, ctypes.c_float * 3
        self.lib.stub_set_readings(f7(*angles_deg, 0.0), f7(*speeds_degps, 0.0), f3(*fingers))


@pytest.fixture(scope="module")
def stub_lib(tmp_path_factory: pytest.TempPathFactory) -> Stub:
    return Stub(build_stub(tmp_path_factory.mktemp("kinova")))


@pytest.fixture
def stub(stub_lib: Stub) -> Stub:
    stub_lib.reset()
    return stub_lib


def make_arm(stub: Stub, **cfg) -> JacoArm:
    return JacoArm(JacoConfig(sdk_lib=str(stub.path), **cfg), MonotonicClock())


def degps(r: Record) -> np.ndarray:
    return np.array(r.actuators[:6], dtype=float)


# -- layouts --------------------------------------------------------------------------------

SIZES = {
    "AngularInfo": 28,
    "CartesianInfo": 24,
    "FingersPosition": 12,
    "AngularPosition": 40,
    "CartesianPosition": 36,
    "UserPosition": 76,
    "Limitation": 36,
    "TrajectoryPoint": 120,
    "KinovaDevice": 60,
}


@pytest.mark.parametrize("name", sorted(SIZES))
def test_struct_sizes_match_the_header_and_the_c_compiler(stub: Stub, name: str) -> None:
    assert ctypes.sizeof(getattr(K, name)) == SIZES[name]
    assert stub.lib.stub_sizeof(name.encode()) == SIZES[name]


@pytest.mark.parametrize(
    "path",
    [
        "UserPosition.Actuators",
        "UserPosition.HandMode",
        "UserPosition.Fingers",
        "TrajectoryPoint.LimitationsActive",
        "TrajectoryPoint.Limitations",
        "KinovaDevice.DeviceID",
    ],
)
def test_field_offsets_match_the_c_compiler(stub: Stub, path: str) -> None:
    struct, field = path.split(".")
    assert getattr(getattr(K, struct), field).offset == stub.lib.stub_offsetof(path.encode())


def test_enum_values_are_the_headers() -> None:
    assert K.PositionType.ANGULAR_VELOCITY == 8 and K.PositionType.CARTESIAN_VELOCITY == 7
    assert (K.HandMode.HAND_NOMOVEMENT, K.HandMode.POSITION_MODE, K.HandMode.VELOCITY_MODE) == (
        0,
        1,
        2,
    )


def test_library_path_config_then_env_then_default(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(K.SDK_LIB_ENV, raising=False)
    assert str(K.resolve_library_path(None)) == K.DEFAULT_SDK_LIB
    monkeypatch.setenv(K.SDK_LIB_ENV, "/env/lib.so")
    assert str(K.resolve_library_path(None)) == "/env/lib.so"
    assert str(K.resolve_library_path("/cfg/lib.so")) == "/cfg/lib.so"


async def test_missing_library_is_a_driver_error_naming_the_file(tmp_path: Path) -> None:
    arm = JacoArm(JacoConfig(sdk_lib=str(tmp_path / "nope.so")), MonotonicClock())
    with pytest.raises(DriverError, match="nope.so"):
        async with arm:
            pass


def test_scaled_clock_is_refused() -> None:
    with pytest.raises(DriverError, match="clock speed 1"):
        JacoArm(JacoConfig(), ScaledClock(5.0))


# -- start-up and stop ----------------------------------------------------------------------


async def test_start_up_order_device_by_serial_and_stop_sequence(stub: Stub) -> None:
    stub.lib.stub_add_device(b"PJ00000002", 9)
    arm = make_arm(stub, serial="PJ00000002")
    assert isinstance(arm, Arm)
    async with arm:
        await asyncio.sleep(0.05)
    names = stub.names()
    assert names[: len(START_UP)] == START_UP
    active = [r for r in stub.records() if r.name == b"SetActiveDevice"][0]
    assert (active.serial, active.synchro_type) == (b"PJ00000002", 9)  # passed by value, intact
    first_zero = stub.records()[START_UP.index(SEND)]
    assert first_zero.pos_type == 8 and not any(first_zero.actuators)
    assert names[-len(STOP) :] == STOP
    assert not any(stub.sends()[-1].actuators)
    assert names.count("CloseAPI") == 1


async def test_exception_inside_the_block_runs_the_stop_sequence(stub: Stub) -> None:
    with pytest.raises(RuntimeError, match="boom"):
        async with make_arm(stub) as arm:
            await arm.send_velocity(np.full(6, 0.1))
            await asyncio.sleep(0.03)
            raise RuntimeError("boom")
    names = stub.names()
    assert names[-len(STOP) :] == STOP
    assert not any(stub.sends()[-1].actuators)


async def test_cancellation_runs_the_stop_sequence(stub: Stub) -> None:
    async def control() -> None:
        async with make_arm(stub) as arm:
            while True:
                await arm.send_velocity(np.full(6, 0.1))
                await asyncio.sleep(0.01)

    task = asyncio.create_task(control())
    await asyncio.sleep(0.1)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    assert stub.names()[-len(STOP) :] == STOP


@pytest.mark.parametrize(
    ("failing", "then"),
    [
        ("SetActiveDevice", ["CloseAPI"]),  # API up, control not started: close only
        ("StartControlAPI", ["CloseAPI"]),
        ("InitFingers", STOP),  # control started: the whole stop sequence
    ],
)
async def test_a_failed_start_up_undoes_only_what_it_reached(
    stub: Stub, failing: str, then: list[str]
) -> None:
    stub.set_result(failing, 2004)
    with pytest.raises(DriverError, match=rf"{failing} returned 2004 \(JACO_COMM_FAILED"):
        async with make_arm(stub):
            pass
    names = stub.names()
    assert names[names.index(failing) + 1 :] == then
    assert names.count(failing) == 1 and stub.lib.stub_unsafe_calls() == 0


@pytest.mark.parametrize(
    ("code", "name"),
    [
        (2002, "ERROR_LOAD_COMM_DLL"),
        (2001, "ERROR_INIT_API"),
        (2006, "ERROR_INIT_COMM_METHOD"),
        (1015, "ERROR_NO_DEVICE_FOUND"),
        (2101, "ERROR_API_NOT_INITIALIZED"),
    ],
)
async def test_after_a_failed_init_api_close_api_is_the_only_call(
    stub: Stub, code: int, name: str
) -> None:
    stub.set_result("InitAPI", code)
    with pytest.raises(K.SdkError, match=rf"InitAPI returned {code} \({name}: ") as info:
        async with make_arm(stub):
            pass
    assert (info.value.function, info.value.code) == ("InitAPI", code)
    # the real library segfaults on any other call when InitAPI did not load its comm layer
    assert stub.names() == ["InitAPI", "CloseAPI"]
    assert stub.lib.stub_unsafe_calls() == 0


async def test_no_device_found_by_get_devices_says_what_to_check(stub: Stub) -> None:
    stub.lib.stub_reset()  # no device on the bus
    with pytest.raises(DriverError, match=r"GetDevices found no arm: .*(USB cable|udev)"):
        async with make_arm(stub):
            pass
    assert stub.names()[-1] == "CloseAPI" and "StopControlAPI" not in stub.names()


async def test_unknown_serial_lists_the_arms_found(stub: Stub) -> None:
    with pytest.raises(DriverError, match=r"no arm with serial 'XYZ'; found \['PJ00000001'\]"):
        async with make_arm(stub, serial="XYZ"):
            pass
    assert stub.names()[-1] == "CloseAPI"


async def test_no_sdk_call_runs_on_the_event_loop_thread(stub: Stub) -> None:
    stub.set_readings([10] * 6, [0] * 6)
    async with make_arm(stub) as arm:
        await arm.read_state()
        await arm.send_velocity(np.zeros(6))
        await arm.stop()
        await arm.set_gripper(True)
        await arm.gripper_state()
    loop_tid = threading.get_native_id()
    assert stub.records() and all(r.tid != loop_tid for r in stub.records())


# -- commands -------------------------------------------------------------------------------


async def test_velocity_points_carry_deg_per_s_as_angular_velocity(stub: Stub) -> None:
    qdot = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])  # rad/s, inside the limits
    async with make_arm(stub) as arm:
        t_cmd = time.monotonic_ns()
        for _ in range(10):
            await arm.send_velocity(qdot)
            await asyncio.sleep(0.01)
    moving = [r for r in stub.sends() if r.t_ns > t_cmd and any(r.actuators)]
    assert moving
    for r in moving:
        assert r.pos_type == 8  # ANGULAR_VELOCITY
        np.testing.assert_allclose(degps(r), qdot * 180.0 / math.pi, rtol=1e-6)
        assert r.actuators[6] == 0.0 and r.delay == 0.0
        assert (r.limitations_active, r.synchro_type, r.hand_mode) == (0, 0, 0)
    assert arm.clipped == 0


async def test_sender_runs_at_100_hz(stub: Stub) -> None:
    async with make_arm(stub) as arm:
        await asyncio.sleep(0.05)
        stats = arm.sender.stats
        t0, sent0, missed0 = time.monotonic_ns(), stats.sent, stats.overruns + stats.too_close
        while time.monotonic_ns() - t0 < 1_000_000_000:
            await arm.send_velocity(np.full(6, 0.05))
            await asyncio.sleep(0.005)
        t1, sent1, missed1 = time.monotonic_ns(), stats.sent, stats.overruns + stats.too_close
    stamps = np.array([r.t_ns for r in stub.sends() if t0 <= r.t_ns < t1])
    # Never more than one point per 10 ms (the FIFO must not fill) ...
    assert len(stamps) <= 102
    # ... and the schedule is 100 per second: points a loaded machine made the thread miss (or
    # that would follow a late one within half a period) are skipped and counted, not sent in
    # a burst (2 cores shared by several test runs).
    assert 97 <= (sent1 - sent0) + (missed1 - missed0) <= 103
    assert len(stamps) >= 70
    intervals_ms = np.diff(stamps) / 1e6
    assert abs(np.median(intervals_ms) - 10.0) < 1.0
    assert np.percentile(intervals_ms, 5) > 5.0  # no bursts


async def test_stale_command_becomes_zero_within_two_periods(stub: Stub) -> None:
    async with make_arm(stub) as arm:
        await asyncio.sleep(0.03)
        await arm.send_velocity(np.full(6, 0.2))
        t_cmd = time.monotonic_ns()
        await asyncio.sleep(0.2)
        stale_zeros = arm.sender.stats.stale_zeros
    after = [r for r in stub.sends() if r.t_ns >= t_cmd]
    moving = [r for r in after if any(r.actuators)]
    # the command is fresh for 2 periods: at most 3 ticks (the one it met, +10 ms, +20 ms)
    assert 1 <= len(moving) <= 3
    # a point is judged at its tick and reaches the SDK a little later on a loaded machine
    assert all(r.t_ns - t_cmd <= 60_000_000 for r in moving)
    assert all(not any(r.actuators) for r in after if r.t_ns - t_cmd > 80_000_000)
    assert stale_zeros >= 5


async def test_commands_are_clipped_to_the_joint_limits_keeping_direction(stub: Stub) -> None:
    qdot = np.array([2.0, 0.0, -1.0, 0.0, 0.0, 0.5])  # joint 1 at 2 rad/s ≫ 36 °/s
    async with make_arm(stub, joint_speed_scale=0.5) as arm:
        t_cmd = time.monotonic_ns()
        for _ in range(5):
            await arm.send_velocity(qdot)
            await asyncio.sleep(0.01)
    sent = [degps(r) for r in stub.sends() if r.t_ns > t_cmd and any(r.actuators)]
    assert sent and arm.clipped == 5
    limit_degps = np.array([36, 36, 36, 48, 48, 48]) * 0.5
    for v in sent:
        assert np.all(np.abs(v) <= limit_degps + 1e-3)
        assert v[0] == pytest.approx(18.0, rel=1e-5)  # the binding joint sits at its limit
        np.testing.assert_allclose(v / np.linalg.norm(v), qdot / np.linalg.norm(qdot), atol=1e-6)


@pytest.mark.parametrize(
    "bad", [np.full(6, np.nan), np.zeros(5), np.array([0, 0, 0, 0, 0, np.inf])]
)
async def test_invalid_command_is_refused_and_zero_is_sent(stub: Stub, bad: np.ndarray) -> None:
    async with make_arm(stub) as arm:
        await arm.send_velocity(np.full(6, 0.1))
        with pytest.raises(DriverError, match="expected 6 finite joint velocities"):
            await arm.send_velocity(bad)
        t_bad = time.monotonic_ns()
        await asyncio.sleep(0.05)
    after = [r for r in stub.sends() if r.t_ns > t_bad + 12_000_000]
    assert after and all(
        not any(r.actuators) and all(map(math.isfinite, r.actuators)) for r in after
    )


async def test_stop_zeroes_and_erases_the_fifo_at_once(stub: Stub) -> None:
    async with make_arm(stub) as arm:
        await arm.send_velocity(np.full(6, 0.1))
        await asyncio.sleep(0.005)
        n_before = stub.lib.stub_count()
        await arm.stop()
        t_stop = time.monotonic_ns()
        await asyncio.sleep(0.03)
    names = stub.names()[n_before:]
    assert "EraseAllTrajectories" in names[: -len(STOP)]  # by stop(), before the close sequence
    assert all(not any(r.actuators) for r in stub.sends() if t_stop < r.t_ns)


async def test_sender_fault_surfaces_as_driver_error(stub: Stub) -> None:
    async with make_arm(stub) as arm:
        stub.set_result(SEND, 2004)
        await asyncio.sleep(0.15)
        with pytest.raises(DriverError, match=r"SendAdvanceTrajectory returned 2004"):
            await arm.send_velocity(np.zeros(6))
        stub.set_result(SEND, 1)


# -- readings -------------------------------------------------------------------------------


async def test_read_state_converts_degrees_and_wraps_continuous_joints(stub: Stub) -> None:
    stub.set_readings([370.0, 180.0, 90.0, -30.0, 720.5, 45.0], [10, -20, 0, 0, 5, 1])
    async with make_arm(stub) as arm:
        t0 = time.monotonic_ns()
        state = await arm.read_state()
        t1 = time.monotonic_ns()
    # by hand: 370° -> 10°, -30° -> 330°, 720.5° -> 0.5°; joints 2, 3 unchanged
    expected_deg = np.array([10.0, 180.0, 90.0, 330.0, 0.5, 45.0])
    np.testing.assert_allclose(np.degrees(state.position_rad), expected_deg, atol=1e-4)
    assert np.all(
        (state.position_rad[[0, 3, 4, 5]] >= 0) & (state.position_rad[[0, 3, 4, 5]] < 2 * np.pi)
    )
    # kinova-ros doubles the firmware's reading (velocity_feedback_scale = 2)
    np.testing.assert_allclose(np.degrees(state.velocity_radps), [20, -40, 0, 0, 10, 2], atol=1e-4)
    assert t0 <= state.stamp_ns <= t1


async def test_read_error_names_the_function(stub: Stub) -> None:
    async with make_arm(stub) as arm:
        stub.set_result("GetAngularVelocity", 2004)
        with pytest.raises(
            DriverError, match=r"GetAngularVelocity returned 2004 \(JACO_COMM_FAILED: "
        ):
            await arm.read_state()
        stub.set_result("GetAngularVelocity", 1)


async def test_gripper_closes_through_finger_velocity_and_detects_holding(stub: Stub) -> None:
    async with make_arm(stub, finger_speed_ups=2500.0) as arm:
        await arm.set_gripper(True)
        t_cmd = time.monotonic_ns()
        stub.set_readings([0] * 6, [0] * 6, fingers=(3000.0, 3100.0, 2900.0))  # stopped on a plug
        await asyncio.sleep(0.2)
        await arm.gripper_state()
        await asyncio.sleep(0.05)
        holding = await arm.gripper_state()
        stub.set_readings([0] * 6, [0] * 6, fingers=(6450.0, 6450.0, 6450.0))  # closed on nothing
        await arm.gripper_state()
        await asyncio.sleep(0.05)
        empty = await arm.gripper_state()
        t_open = time.monotonic_ns()  # before the call: a point sent during it is no "closing"
        await arm.set_gripper(False)
        opening = await arm.gripper_state()
        await asyncio.sleep(0.03)
    assert holding.closed and holding.holding and not holding.moving
    assert empty.closed and not empty.holding
    assert not opening.closed and opening.moving
    # a point the sender composed just before the command reached it is sent up to a period
    # later: the closing points are those from a period after the command on
    closing = [r for r in stub.sends() if t_cmd + 12_000_000 < r.t_ns < t_open]
    assert closing and all(r.hand_mode == 2 and list(r.fingers) == [2500.0] * 3 for r in closing)
    opened = [r for r in stub.sends() if r.t_ns > t_open + 12_000_000 and r.name == SEND.encode()]
    assert opened and all(list(r.fingers) == [-2500.0] * 3 for r in opened[:-1])
