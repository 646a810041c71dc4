"""The secured bus of ``deploy/secure/``: a Zenoh router (``cableplug bus router``, a subprocess)
with mutual TLS, user/password and access control, and clients as the project's Bus with the
identities' files. Certificates are made here, in tmp_path. Every denial is shown beside the
same path working for the identity that has the right, so nothing passes because nothing works.
"""

from __future__ import annotations

import asyncio
import json
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from schemas.base import Header, Pose
from schemas.messages import (
    ArmState,
    CancelRequest,
    ControlGoal,
    GoalKind,
    GripperInfo,
    TaskRequest,
    TaskResult,
    TaskStatus,
)
from service.bus import Bus, BusConfigError, QueryError
from service.bus.acl import IDENTITIES, access_control
from service.bus.certs import make_certs
from service.bus.config import BusConfig
from service.bus.loopback import free_port
from service.bus.secure_files import deploy_files, draw_passwords

pytest.importorskip("cryptography", reason="the certificates need the extra 'secure'")
pytestmark = pytest.mark.timeout(120)

REPO = Path(__file__).resolve().parents[2]
SECURE = REPO / "deploy" / "secure"
CLI = [sys.executable, "-m", "service.cli.main"]
ROBOT = "jaco"

NAMES = ["router", "operator", "viewer", "task", "control", "perception", "service"]


class Net:
    """The router's folder (a copy of deploy/secure with fresh certificates) and its endpoint."""

    def __init__(self, folder: Path, port: int) -> None:
        self.folder, self.endpoint = folder, f"tls/127.0.0.1:{port}"
        self.buses: list[Bus] = []

    def config(self, name: str) -> BusConfig:
        return BusConfig(zenoh_config=str(self.folder / f"{name}.json5"), connect=[self.endpoint])

    def bus(self, name: str) -> Bus:
        bus = Bus.open(self.config(name), robot=ROBOT)
        self.buses.append(bus)
        return bus


@pytest.fixture(scope="module")
def router(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Net]:
    """One router for the module (its start costs seconds); each test opens its own clients."""
    folder = tmp_path_factory.mktemp("secure")
    shutil.copytree(SECURE, folder, dirs_exist_ok=True)
    make_certs(folder / "certs", NAMES)
    draw_passwords(folder / "certs", NAMES[1:], configs=folder)
    port = free_port()
    router = subprocess.Popen(
        [*CLI, "bus", "router", "--zenoh-config", str(folder / "router.json5")]
        + ["--listen", f"tls/127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        line = router.stdout.readline() if router.stdout else ""
        assert line.startswith("router "), f"the router did not start: {line!r}"
        yield Net(folder, port)
    finally:
        router.terminate()
        assert router.wait(timeout=20) == 0


@pytest.fixture
def net(router: Net) -> Iterator[Net]:
    yield router
    for bus in router.buses:
        bus.close()
    router.buses.clear()


def request() -> TaskRequest:
    return TaskRequest(header=Header(stamp_ns=0), target_socket="b", cable_profile="power")


def goal(goal_id: int) -> ControlGoal:
    return ControlGoal.of(Header(stamp_ns=0), goal_id, GoalKind.HOLD)


def arm_state(goal_id: int) -> ArmState:
    return ArmState(
        header=Header(stamp_ns=0),
        position_rad=np.zeros(6),
        velocity_radps=np.zeros(6),
        command_radps=np.zeros(6),
        T_world_ee=Pose.from_matrix(np.eye(4)),
        gripper=GripperInfo(closed=False, holding=False, moving=False),
        goal_id=goal_id,
    )


def serve_task_run(bus: Bus) -> list[TaskRequest | None]:
    """The task node's queryable: counts what reaches it, replies success."""
    seen: list[TaskRequest | None] = []

    async def handler(req: TaskRequest | None) -> TaskResult:
        seen.append(req)
        return TaskResult(header=Header(stamp_ns=0), task_id=7, success=True, final_phase="done")

    bus.queryable("task/run", TaskRequest, handler)
    return seen


async def query_until_served(bus: Bus, timeout_s: float = 20.0) -> TaskResult:
    """Ask task/run until the router has the queryable's route."""
    async with asyncio.timeout(timeout_s):
        while True:
            try:
                return await bus.query("task/run", request(), TaskResult, timeout_s=0.5)
            except QueryError:
                await asyncio.sleep(0.1)


async def put_until_received(pub, msg, sub, timeout_s: float = 20.0):
    """Put ``msg`` until ``sub`` gets a message (the route is up); returns what it got."""
    async with asyncio.timeout(timeout_s):
        while True:
            pub.put(msg)
            try:
                async with asyncio.timeout(0.2):
                    return await sub.recv()
            except TimeoutError:
                pass


def drain(sub) -> list:
    out = []
    while (m := sub.get_nowait()) is not None:
        out.append(m)
    return out


def test_the_committed_files_are_the_acl_table() -> None:
    """deploy/secure is what service/bus/acl.py generates (one place for the permissions)."""
    for name, text in deploy_files().items():
        assert (SECURE / name).read_text() == text, f"regenerate: cableplug bus acl --out {SECURE}"
    router = json.loads((SECURE / "router.json5").read_text().split("\n", 1)[1])
    assert router["access_control"] == access_control()
    assert router["access_control"]["default_permission"] == "deny"
    assert {s["id"] for s in router["access_control"]["subjects"]} == set(IDENTITIES)


def test_relative_paths_resolve_from_the_file_and_a_missing_one_is_named(
    net: Net, tmp_path: Path
) -> None:
    from service.bus.zenoh_config import zenoh_config

    shutil.copytree(net.folder, tmp_path / "copy")
    cfg = BusConfig(zenoh_config=str(tmp_path / "copy" / "operator.json5"))
    conf = zenoh_config(cfg)
    key = json.loads(conf.get_json("transport/link/tls/connect_certificate"))
    assert key == str(tmp_path / "copy" / "certs" / "operator.pem")
    assert json.loads(conf.get_json("mode")) == "client"  # the file's mode: [bus] sets none
    (tmp_path / "copy" / "certs" / "operator.key").unlink()
    with pytest.raises(BusConfigError, match="connect_private_key: no such file"):
        zenoh_config(cfg)


async def test_only_a_client_of_the_ca_with_its_password_reaches_task_run(
    net: Net, tmp_path: Path
) -> None:
    task = net.bus("task")
    seen = serve_task_run(task)
    # no client certificate: the router's mTLS refuses the handshake
    no_cert = json.loads((net.folder / "operator.json5").read_text().split("\n", 1)[1])
    tls = no_cert["transport"]["link"]["tls"]
    del tls["connect_private_key"], tls["connect_certificate"]
    tls["enable_mtls"] = False
    (net.folder / "nocert.json5").write_text(json.dumps(no_cert))
    with pytest.raises(BusConfigError, match="cannot open"):
        Bus.open(net.config("nocert"), robot=ROBOT)
    # a certificate named operator, from another CA
    shutil.copy(net.folder / "operator.json5", tmp_path / "forged.json5")
    make_certs(tmp_path / "certs", ["operator"])
    shutil.copy(net.folder / "certs" / "ca.pem", tmp_path / "certs" / "ca.pem")  # trusts the router
    forged = BusConfig(zenoh_config=str(tmp_path / "forged.json5"), connect=[net.endpoint])
    with pytest.raises(BusConfigError, match="cannot open"):
        Bus.open(forged, robot=ROBOT)
    # the right certificate with a wrong password
    bad_pw = (net.folder / "operator.json5").read_text()
    (net.folder / "badpw.json5").write_text(
        bad_pw.replace(draw_passwords(net.folder / "certs", ["operator"])["operator"], "wrong")
    )
    with pytest.raises(BusConfigError, match="cannot open"):
        Bus.open(net.config("badpw"), robot=ROBOT)
    assert seen == []
    # positive control: the operator's own files
    result = await query_until_served(net.bus("operator"))
    assert result.task_id == 7 and result.success
    assert len(seen) >= 1 and seen[-1] == request()


async def test_a_viewer_sees_but_cannot_run_a_task_or_send_a_goal(net: Net) -> None:
    task, control = net.bus("task"), net.bus("control")
    viewer, operator = net.bus("viewer"), net.bus("operator")
    seen = serve_task_run(task)
    goals = control.subscribe("control/goal", ControlGoal, maxsize=256)
    # the viewer receives arm/state (from control, who may put it)
    states = viewer.subscribe("arm/state", ArmState, maxsize=256)
    got = await put_until_received(control.publisher("arm/state", ArmState), arm_state(3), states)
    assert got.goal_id == 3
    # the operator's query reaches the task node: the route exists
    assert (await query_until_served(operator)).success
    served = len(seen)
    # the viewer's goal and query: nothing reaches control or the task node
    for _ in range(5):
        viewer.publisher("control/goal", ControlGoal).put(goal(666))
    with pytest.raises(QueryError):
        await viewer.query("task/run", request(), TaskResult, timeout_s=1.0)
    assert len(seen) == served
    # the task node's goal on the same key reaches control
    first = await put_until_received(task.publisher("control/goal", ControlGoal), goal(1), goals)
    assert all(g.goal_id == 1 for g in [first, *drain(goals)])


async def test_perception_cannot_put_a_goal_an_arm_state_or_a_token_of_control(net: Net) -> None:
    task, control, perception = net.bus("task"), net.bus("control"), net.bus("perception")
    goals = control.subscribe("control/goal", ControlGoal, maxsize=256)
    states = task.subscribe("arm/state", ArmState, maxsize=256)
    health = task.health()
    state_pub = control.publisher("arm/state", ArmState)
    goal_pub = task.publisher("control/goal", ControlGoal)
    # routes up: control's arm/state reaches the task node, the task's goal reaches control
    await put_until_received(state_pub, arm_state(1), states)
    await put_until_received(goal_pub, goal(1), goals)
    perception.liveliness("perception")  # its own token: allowed (the positive control)
    perception.liveliness("control")  # another node's: denied
    assert await health.wait_alive("perception", timeout_s=20)
    for _ in range(5):
        perception.publisher("control/goal", ControlGoal).put(goal(666))
        perception.publisher("arm/state", ArmState).put(arm_state(666))
    # what perception sent before is behind what the right identities send now
    await put_until_received(state_pub, arm_state(2), states)
    await put_until_received(goal_pub, goal(2), goals)
    await asyncio.sleep(0.5)
    assert all(m.goal_id != 666 for m in drain(goals))
    assert all(m.goal_id != 666 for m in drain(states))
    assert "control" not in health.alive


@pytest.mark.slow
@pytest.mark.timeout(300)
async def test_the_service_serves_the_operator_through_the_router(net: Net, tmp_path: Path) -> None:
    """`cableplug serve` (the simulator, all four nodes) as the `service` identity, its Zenoh
    session from `[bus] zenoh_config`: the operator's task/cancel reaches its task node, a
    viewer sees its arm/state but its task/cancel does not reach the node."""
    cfg = tmp_path / "cableplug.toml"
    cfg.write_text(
        f'robot = "{ROBOT}"\n[bus]\nzenoh_config = "{net.folder / "service.json5"}"\n'
        f'connect = ["{net.endpoint}"]\n'
    )
    log = open(tmp_path / "serve.log", "w+")  # noqa: SIM115
    proc = subprocess.Popen(
        [*CLI, "serve", "--config", str(cfg)], cwd=REPO, stdout=log, stderr=subprocess.STDOUT
    )
    try:
        operator, viewer = net.bus("operator"), net.bus("viewer")
        states = viewer.subscribe("arm/state", ArmState, maxsize=16)
        async with asyncio.timeout(240):
            state = await states.recv()  # the served arm's state, through the router
            while True:
                assert proc.poll() is None, (tmp_path / "serve.log").read_text()[-3000:]
                try:
                    status = await operator.query(
                        "task/cancel", CancelRequest(header=Header(stamp_ns=0)), TaskStatus, 1.0
                    )
                    break
                except QueryError:
                    await asyncio.sleep(0.2)
        assert state.position_rad.shape == (6,) and not status.running
        with pytest.raises(QueryError):
            await viewer.query(
                "task/cancel", CancelRequest(header=Header(stamp_ns=0)), TaskStatus, 1.0
            )
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            code = await asyncio.to_thread(proc.wait, 180)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait(10)
        log.close()
    assert code == 0, (tmp_path / "serve.log").read_text()[-3000:]
