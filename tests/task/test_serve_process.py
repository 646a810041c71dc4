"""`cableplug serve` as a daemon in a subprocess, driven by `cableplug trigger` from another
process over loopback Zenoh, with a fake systemd notify socket; SIGTERM during a task."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from service.bus.loopback import free_port

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

CLI = [sys.executable, "-m", "service.cli.main"]
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def daemon(tmp_path):
    port = free_port()
    cfg = tmp_path / "cableplug.toml"
    cfg.write_text(f'robot = "t{port}"\n[bus]\nlisten = ["tcp/127.0.0.1:{port}"]\n')
    notify_path = str(tmp_path / "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(notify_path)
    sock.settimeout(0.2)
    got: list[str] = []
    done = threading.Event()

    def drain() -> None:  # like systemd: read every notification as it comes
        while not done.is_set():
            try:
                got.extend(sock.recv(4096).decode().splitlines())
            except (TimeoutError, OSError):
                continue

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    env = dict(os.environ, NOTIFY_SOCKET=notify_path, WATCHDOG_USEC="2000000")
    log = open(tmp_path / "serve.log", "w+")  # noqa: SIM115
    proc = subprocess.Popen(
        [*CLI, "--log-format", "json", "serve", "--config", str(cfg)],
        cwd=REPO,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        yield proc, port, f"t{port}", got, log
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        done.set()
        reader.join(2)
        sock.close()
        log.close()


def _notifications(got: list[str], until: str, timeout_s: float) -> list[str]:
    deadline = time.monotonic() + timeout_s
    while until not in got and time.monotonic() < deadline:
        time.sleep(0.05)
    return list(got)


def _trigger(port: int, robot: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [
            *CLI,
            "trigger",
            "--connect",
            f"tcp/127.0.0.1:{port}",
            "--robot",
            robot,
            "--cable",
            "power",
            "--json",
            *extra,
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _log_lines(log) -> list[dict]:
    log.flush()
    log.seek(0)
    out = []
    for line in log.read().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


def _raw(mode: str, port: int, robot: str) -> subprocess.Popen:
    """tests/task/raw_client.py: a client without the project's code, in its own process."""
    return subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("raw_client.py")), mode, str(port), robot],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_serve_takes_a_task_from_another_process_and_stops_on_sigterm(daemon):
    proc, port, robot, sock, log = daemon
    assert "READY=1" in _notifications(sock, "READY=1", 60), "no READY from the service"
    assert "WATCHDOG=1" in _notifications(sock, "WATCHDOG=1", 5), "no watchdog ping while healthy"

    # an EMPTY task/run from a raw client is refused with the reason, and nothing moves: no
    # goal reaches the control loop (arm/state's goal_id stays 0), no task runs
    empty = _raw("empty-run", port, robot)
    out, err = empty.communicate(timeout=60)
    assert empty.returncode == 0, err
    reply, watched = (json.loads(line) for line in out.splitlines())
    assert reply["oks"] == 0 and len(reply["errors"]) == 1, reply
    assert "empty task/run request" in reply["errors"][0], reply
    assert watched["goal_ids"] == [0] and not watched["running"], watched

    quick = _trigger(port, robot, "--stop-after", "initialize", "--timeout", "30")
    out, err = quick.communicate(timeout=60)
    assert quick.returncode == 0, err
    result = json.loads(out)
    assert result["success"] and list(result["phase_durations_s"]) == ["initialize"]

    # a second, whole task: SIGTERM while it runs (the arm moving), watched by a raw client
    watcher = _raw("watch", port, robot)
    full = _trigger(port, robot, "--timeout", "120")
    deadline = time.monotonic() + 30
    assert watcher.stdout is not None
    for line in watcher.stdout:  # wait until the arm moves
        if json.loads(line)["v"] > 0.05 or time.monotonic() > deadline:
            break
    t_signal = time.time()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(15) == 0
    t_exit = time.time()
    time.sleep(0.5)
    watcher.kill()
    seen = [json.loads(line) for line in watcher.stdout.read().splitlines() if line]
    assert seen, "the watcher saw no arm/state after SIGTERM"
    moving = [s for s in seen if s["v"] > 0.05]
    assert moving or time.monotonic() <= deadline, "the arm never moved before SIGTERM"
    # the last arm/state a watcher gets says the arm stopped: read back at rest, zero command
    assert seen[-1]["v"] < 1e-3 and seen[-1]["c"] == 0.0, seen[-3:]
    assert "STOPPING=1" in _notifications(sock, "STOPPING=1", 2)
    lines = [e for e in _log_lines(log) if e.get("msg", "").startswith("shutdown:")]
    msgs = [e["msg"] for e in lines]
    assert msgs[0].startswith("shutdown: arm stopped"), msgs  # zero velocity before anything else
    assert msgs.index("shutdown: drivers closed") < len(msgs) - 1  # then drivers, then the bus
    # a guard against a stop that waits on something (a lock, a time-out), not a speed: the
    # stop's latency is `cableplug bench kill`'s figure
    assert lines[0]["ts"] - t_signal < 1.0, (
        f"zero velocity {lines[0]['ts'] - t_signal:.3f} s after SIGTERM"
    )
    assert lines[-1]["msg"].startswith("shutdown: bus closed")
    print(
        f"SIGTERM -> zero velocity {lines[0]['ts'] - t_signal:.3f} s, -> bus closed "
        f"{lines[-1]['ts'] - t_signal:.3f} s, -> exit {t_exit - t_signal:.3f} s"
    )
    _, err = full.communicate(timeout=30)
    assert full.returncode != 0  # its task did not complete


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_the_systemd_unit_verifies_without_warnings():
    unit = REPO / "deploy" / "cableplug.service"
    r = subprocess.run(
        ["systemd-analyze", "verify", str(unit)], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0 and not r.stderr.strip() and not r.stdout.strip(), r.stdout + r.stderr
