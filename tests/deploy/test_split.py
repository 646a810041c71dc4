"""The three-process deployment of ``deploy/examples/split/`` (the simulator served by `cableplug
sim serve`; control + task; perception + modelling), each a `cableplug` subprocess on loopback:
`cableplug trigger` runs one plug task, judged by the simulator's truth (`sim/truth` from this
process, a fourth client); a second task fails with the reason when the perception process is
killed while the arm moves, and the arm stops (by the served arm's own state); SIGTERM stops
the other processes cleanly."""

from __future__ import annotations

import asyncio
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from service.bus import Bus
from service.bus.loopback import free_port, loopback_config
from service.clock import MonotonicClock
from service.config import load_config
from sim.serve import query_truth

pytestmark = [pytest.mark.slow, pytest.mark.timeout(420)]

CLI = [sys.executable, "-m", "service.cli.main"]
REPO = Path(__file__).resolve().parents[2]
SPLIT = REPO / "deploy" / "examples" / "split"
FILES = ("sim.toml", "control.toml", "perception.toml")


def _configs(tmp_path: Path) -> tuple[dict[str, Path], str, dict[int, int]]:
    """The example's files with fresh ports (the same layout: each listens on its own and
    connects to the earlier ones) and a robot name of this test's own."""
    ports = {7451: free_port(), 7452: free_port(), 7453: free_port()}
    robot = f"split{ports[7451]}"
    out = {}
    for name in FILES:
        text = (SPLIT / name).read_text()
        for old, new in ports.items():
            text = text.replace(f"127.0.0.1:{old}", f"127.0.0.1:{new}")
        text = re.sub(r'^robot = "jaco"', f'robot = "{robot}"', text, flags=re.M)
        path = tmp_path / name
        path.write_text(text)
        load_config(path)  # every file is a valid configuration
        out[name] = path
    return out, robot, ports


def test_the_example_files_place_the_nodes_and_drivers() -> None:
    sim, control, perception = (load_config(SPLIT / n) for n in FILES)
    assert set(control.service.nodes) == {"control", "task"} and control.arm.driver == "bus"
    assert set(perception.service.nodes) == {"perception", "modeling"}
    assert perception.cameras.wrist.driver == perception.cameras.head.driver == "bus"
    for cfg in (sim, control, perception):
        assert not cfg.bus.multicast_scouting
        assert all(e.startswith("tcp/127.0.0.1:") for e in cfg.bus.listen + cfg.bus.connect)


async def _truth(port: int, robot: str):
    bus = Bus.open(loopback_config(connect_ports=[port]), robot=robot, clock=MonotonicClock())
    try:
        deadline = time.monotonic() + 120.0  # the simulator's start-up: a bound, not a speed
        while True:
            try:
                return await query_truth(bus, timeout_s=2.0)
            except Exception as e:  # noqa: BLE001 - not served yet, or not connected yet
                if time.monotonic() > deadline:
                    raise AssertionError(f"no sim/truth reply: {e}") from None
                await asyncio.sleep(0.5)
    finally:
        bus.close()


def test_three_processes_plug_the_cable_judged_by_the_truth(tmp_path: Path) -> None:
    files, robot, ports = _configs(tmp_path)
    logs = {n: open(tmp_path / f"{n}.log", "w+") for n in FILES}  # noqa: SIM115
    procs: dict[str, subprocess.Popen] = {}

    def start(name: str, *cmd: str) -> None:
        procs[name] = subprocess.Popen(
            [*CLI, "--log-level", "info", *cmd, "--config", str(files[name])],
            cwd=REPO,
            stdout=logs[name],
            stderr=subprocess.STDOUT,
        )

    try:
        start("sim.toml", "sim", "serve")
        # the simulator first, as its file says (the arm client waits connect_timeout_s for
        # it; a cold compile cache on a loaded machine can take longer than that)
        before = asyncio.run(_truth(ports[7451], robot))
        start("control.toml", "serve")
        start("perception.toml", "serve")
        assert before.seated_in == "source"
        asyncio.run(_first_model(ports, robot))  # perception's start-up is not the task's
        trigger = subprocess.run(
            [
                *CLI,
                "trigger",
                "--connect",
                f"tcp/127.0.0.1:{ports[7452]}",
                "--robot",
                robot,
                "--cable",
                "power",
                "--timeout",
                "150",
                "--json",
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert trigger.returncode in (0, 1), trigger.stderr
        result = json.loads(trigger.stdout)
        after = asyncio.run(_truth(ports[7451], robot))
        assert result["success"], (result, _tail(logs))
        # the truth agrees: the plug sits in the target socket, no joint limit was hit
        assert after.seated_in == "target", (result, after.plug_state)
        assert after.counters.velocity_limit_hits == 0
        assert after.counters.position_limit_hits == 0

        # a second task; the perception process is killed (SIGKILL) while the arm moves: the
        # arm stops and the task fails with the reason
        second = subprocess.Popen(
            [*CLI, "trigger", "--connect", f"tcp/127.0.0.1:{ports[7452]}", "--robot", robot]
            + ["--cable", "power", "--timeout", "150", "--json"],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        stop = asyncio.run(_kill_while_moving(procs["perception.toml"], ports, robot))
        out, err = second.communicate(timeout=120)
        failed = json.loads(out)
        assert not failed["success"], failed
        # the process ran perception and modelling: the first token seen gone names the reason
        assert re.search(r"the (perception|modeling) node is gone", failed["failure_reason"])
        assert stop["stopped"], stop
        print(f"arm stopped {stop['stop_ms']:.1f} ms after the perception process was killed")
        del procs["perception.toml"]
        for name in ("control.toml", "sim.toml"):  # the service first, the simulator last
            procs[name].send_signal(signal.SIGTERM)
            assert procs[name].wait(30) == 0, _tail(logs)
        text = _tail(logs, 10_000)
        assert "sim serve: arm stopped" in text
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(10)
        for f in logs.values():
            f.close()


async def _first_model(ports: dict[int, int], robot: str) -> None:
    """Wait until the perception + modelling process publishes a valid cable model (its
    start-up, numba's cache included, can take a minute on a loaded machine)."""
    from schemas.messages import CableModel

    bus = Bus.open(
        loopback_config(connect_ports=[ports[7453]]), robot=robot, clock=MonotonicClock()
    )
    try:
        models = bus.subscribe("model/cable", CableModel, maxsize=100)
        async with asyncio.timeout(300):  # a deadlock guard, not a speed
            while not (await models.recv()).valid:
                pass
    finally:
        bus.close()


async def _kill_while_moving(proc: subprocess.Popen, ports: dict[int, int], robot: str) -> dict:
    """Kill ``proc`` once the served arm moves in the task's grasp phase; then follow the
    served arm's state (stamps on the host's clock, as the kill's time) until it reads at rest:
    how long after the kill the arm was stopped."""
    from schemas.messages import TaskStatus
    from schemas.served import ServedArmState

    bus = Bus.open(
        loopback_config(connect_ports=[ports[7451], ports[7452]]),
        robot=robot,
        clock=MonotonicClock(),
    )
    try:
        status = bus.latest("task/status", TaskStatus)
        states = bus.subscribe("sim/arm/state", ServedArmState, maxsize=10_000)
        async with asyncio.timeout(200):  # a deadlock guard, not a speed
            while True:
                st = await states.recv()
                phase = status.get()
                moving = max(abs(st.velocity_radps)) > 0.05
                if moving and phase is not None and phase.running and phase.phase == "grasp":
                    break
        killed_ns = time.monotonic_ns()
        proc.kill()
        proc.wait(10)
        async with asyncio.timeout(60):
            while True:
                st = await states.recv()
                if st.header.stamp_ns > killed_ns and max(abs(st.velocity_radps)) < 1e-6:
                    return {"stopped": True, "stop_ms": (st.header.stamp_ns - killed_ns) / 1e6}
    finally:
        bus.close()


def _tail(logs: dict, n: int = 3000) -> str:
    out = []
    for name, f in logs.items():
        f.flush()
        f.seek(0)
        out.append(f"--- {name}\n{f.read()[-n:]}")
    time.sleep(0)
    return "\n".join(out)
