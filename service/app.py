"""The cableplug process: clock, bus, drivers, the nodes it runs, supervision, shutdown.

::

    Service(cfg).run(stop)      # until ``stop`` is set (SIGTERM/SIGINT in `cableplug serve`)

Start-up: the clock (a ScaledClock for the simulator in this one process, else the host's
monotonic clock, see :func:`make_clock`), the Zenoh session, the simulated world when a device
of this process's nodes is simulated, the drivers of its nodes (by configuration: ``[arm]
driver`` with control, ``[cameras.*] driver`` with perception), then the nodes of ``[service]
nodes`` (default all four: perception, modelling, control (100 Hz, the only writer of arm
commands) and task), each with a liveliness token ``health/{node}``; the others run in other
processes on the same bus.

Supervision: a coroutine that raises is logged, the arm is stopped, the running task ends Failed
with the reason, and the coroutine is restarted after a back-off; the service keeps answering.
A node of another process whose ``health/{node}`` token goes (that process died, or the node
crashed there) is treated the same way by a process that runs control or task: the arm is
stopped and the running task fails with the reason.

Shutdown (:meth:`Service.stop`): zero velocity first, then the coroutines are cancelled, then the
drivers closed, then the simulated world, then the Zenoh session.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
from collections.abc import Awaitable, Callable
from typing import Any

from schemas.messages import ArmState
from service import realtime
from service.bus import Bus, Subscription
from service.clock import NS_PER_S, Clock, MonotonicClock, ScaledClock
from service.config import NODES, ServiceConfig
from service.control.pose_history import PoseHistory
from service.systemd import Notifier

log = logging.getLogger("cableplug.service")

RESTART_BACKOFF_S = 1.0


def make_clock(cfg: ServiceConfig) -> Clock:
    """A ScaledClock for the simulator in this one process (the simulated arm and all four
    nodes here; speed from ``[clock]``); otherwise real time, the host's monotonic clock, which
    processes on one host share (they compare each other's stamps)."""
    one_sim_process = cfg.arm.driver == "sim" and set(cfg.service.nodes) == set(NODES)
    if cfg.clock.speed != 1.0 and not one_sim_process:
        raise ValueError(
            f"clock.speed = {cfg.clock.speed}: only the simulator in one process (arm.driver = "
            "'sim', all four nodes) can run faster than real time; use speed = 1 with "
            f"arm.driver = {cfg.arm.driver!r}, nodes {cfg.service.nodes}"
        )
    return ScaledClock(cfg.clock.speed) if one_sim_process else MonotonicClock()


def runs(cfg: ServiceConfig, node: str) -> bool:
    """Whether this process runs ``node`` (``[service] nodes``)."""
    return node in cfg.service.nodes


def uses_sim(cfg: ServiceConfig) -> bool:
    """Whether a driver of this process's nodes is the simulated world's (the arm goes with
    control, the cameras with perception)."""
    arm = runs(cfg, "control") and cfg.arm.driver == "sim"
    cams = runs(cfg, "perception") and "sim" in (cfg.cameras.wrist.driver, cfg.cameras.head.driver)
    return arm or cams


def _undeclare(token: Any) -> None:
    """Undeclare a liveliness token; an already undeclared one (or a closed bus) is fine."""
    try:
        token.undeclare()
    except Exception as e:  # noqa: BLE001 - the token may be gone with the session
        log.debug("undeclare token: %s", e)


class Service:
    """One process of cableplug. ``world`` may be passed in (tests, benchmarks) to keep the
    ground truth at hand; otherwise it is built from ``[sim]`` when a device is simulated."""

    def __init__(
        self,
        cfg: ServiceConfig,
        clock: Clock | None = None,
        world: Any = None,
        notifier: Notifier | None = None,
    ) -> None:
        self.cfg = cfg
        self.clock = clock or make_clock(cfg)
        self.world = world
        self.notifier = notifier or Notifier({})
        self._bus: Bus | None = None
        self.recorder: Any = None  # [record] / [viewer] (service.record)
        self.arm: Any = None
        self.nodes: dict[str, Any] = {}
        self.crashes: dict[str, int] = {}
        self._stack = contextlib.AsyncExitStack()
        self._tasks: dict[str, asyncio.Task[None]] = {}
        self._world_task: asyncio.Task[None] | None = None
        # T_world_ee by stamp, from `arm/state` on the bus: a camera on the hand is posed by it
        self._ee_poses = PoseHistory(size=int(cfg.control.rate_hz))
        self._pose_task: asyncio.Task[None] | None = None
        self._peer_tasks: list[asyncio.Task[None]] = []  # watching the nodes of other processes
        self._stopped = False
        self._realtime: realtime.Applied | None = None
        self.ready = asyncio.Event()

    @property
    def bus(self) -> Bus:
        """The process's bus (opened by :meth:`start`)."""
        if self._bus is None:
            raise RuntimeError("the service's bus is not open: start() the service first")
        return self._bus

    # -- start ---------------------------------------------------------------------------------

    async def start(self) -> None:
        """Open everything and start the coroutines; returns when the service can take a task."""
        from service.devices import make_arm
        from service.record.live import start_in_service

        cfg = self.cfg
        self._realtime = realtime.prepare(cfg.realtime)
        self._bus = Bus.open(cfg.bus, robot=cfg.robot, clock=self.clock)
        self.recorder = start_in_service(cfg, self.bus, self.clock)
        arm_states = self.bus.subscribe("arm/state", ArmState, maxsize=int(cfg.control.rate_hz))
        self._pose_task = asyncio.create_task(self._follow_ee(arm_states), name="ee-poses")
        if self.world is None and uses_sim(cfg):
            from sim.scenario import Scenario, make_world

            scenario = Scenario.from_config(cfg.sim)
            self.world = make_world(scenario, self.clock)
        if self.world is not None:
            # on a thread of its own where time is real (scaled), so that a step never stands
            # between the control loop's due time and its tick; a manual clock steps it here
            thread = isinstance(self.clock, MonotonicClock)
            on_thread = functools.partial(realtime.world_scheduling, cfg.realtime)
            self._world_task = asyncio.create_task(
                self.world.run(thread, on_thread), name="sim-world"
            )
        wrist = head = None
        if runs(cfg, "control"):
            self.arm = await self._stack.enter_async_context(
                make_arm(cfg.arm, self.clock, self.world, self.bus)
            )
        if runs(cfg, "perception"):
            wrist = await self._open_camera("wrist")
            head = await self._open_camera("head")
        self._build_nodes(wrist, head)
        # the loop's thread at its priority now (the bus's and drivers' threads, created after
        # prepare, have the workers' scheduling)
        self._realtime = realtime.apply(cfg.realtime, asyncio.get_running_loop(), self._realtime)
        for name, node in self.nodes.items():
            self._tasks[name] = asyncio.create_task(self._supervise(name, node.run), name=name)
        self._watch_peers()
        if runs(cfg, "control"):
            await self._wait_first_arm_state()
        # everything start-up loaded (modules, models, kernels) out of the collector's reach
        realtime.freeze_heap(cfg.realtime, self._realtime)
        self.ready.set()
        self.notifier.ready(f"ready: robot {cfg.robot}, nodes {'+'.join(self.nodes)}")
        log.info(
            "service ready (robot %s, nodes %s, arm %s, cameras %s/%s, clock x%g)",
            cfg.robot,
            "+".join(self.nodes),
            cfg.arm.driver if runs(cfg, "control") else "-",
            cfg.cameras.wrist.driver if runs(cfg, "perception") else "-",
            cfg.cameras.head.driver if runs(cfg, "perception") else "-",
            self.clock.speed,
        )

    async def _open_camera(self, name: str) -> Any:
        from service.devices import make_camera

        camera = make_camera(
            name, getattr(self.cfg.cameras, name), self.clock, self.world, self.ee_pose_at, self.bus
        )
        return await self._stack.enter_async_context(camera)

    def ee_pose_at(self, stamp_ns: int) -> Any:
        """T_world_ee at a time (for a camera mounted on the wrist: its extrinsics are relative
        to ``end_effector``), from the `arm/state` messages; None until known."""
        return self._ee_poses.at(stamp_ns)

    async def _follow_ee(self, arm_states: Subscription[ArmState]) -> None:
        """Keep the end effector's poses of `arm/state` by stamp, until the bus closes."""
        async for state in arm_states:
            self._ee_poses.append(state.header.stamp_ns, state.T_world_ee.matrix())

    def _build_nodes(self, wrist: Any, head: Any) -> None:
        from service.control.node import ControlNode
        from service.kinematics.jaco import ArmModel
        from service.modeling.node import ModelingNode
        from service.perception.node import PerceptionNode
        from service.task.node import TaskNode

        cfg, bus, clock = self.cfg, self.bus, self.clock
        build = {
            "control": lambda: ControlNode(cfg.control, bus, clock, self.arm, ArmModel()),
            "perception": lambda: PerceptionNode(cfg.perception, bus, clock, wrist, head),
            "modeling": lambda: ModelingNode(cfg.modeling, bus, clock),
            "task": lambda: TaskNode(cfg.task, bus, clock),
        }
        self.nodes = {name: build[name]() for name in NODES if runs(cfg, name)}
        if "perception" in self.nodes:
            from service.record.live import frame_cameras

            self.nodes["perception"].publish_frames(frame_cameras(cfg))

    def _watch_peers(self) -> None:
        """With control or task here and other nodes in other processes: watch those nodes'
        ``health/{node}`` tokens (``[service] nodes`` says which are elsewhere)."""
        peers = [n for n in NODES if n not in self.nodes]
        if not peers or not ({"control", "task"} & set(self.nodes)):
            return
        health = self.bus.health()
        control = self.nodes.get("control")
        if control is not None:  # zero at once in Zenoh's thread; the loop's handling follows
            watched = set(peers)

            def stop_now(node: str) -> None:
                if node in watched:
                    control.stop_now()

            health.on_lost_now.append(stop_now)
        for node in peers:
            self._peer_tasks.append(
                asyncio.create_task(self._on_peer_loss(health, node), name=f"watch-{node}")
            )

    async def _on_peer_loss(self, health: Any, node: str) -> None:
        """Each time ``node``'s token goes (its process died, its node crashed): stop the arm
        (the running goal ends cancelled, the loop holds) and fail the running task with the
        reason, as for a crash of a node of this process."""
        forever_s = 1e9
        while True:
            await health.wait_alive(node, forever_s)
            await health.wait_lost(node, forever_s)
            reason = f"the {node} node is gone (health/{node} lost: its process died or crashed)"
            log.error("%s: stopping the arm", reason)
            task = self.nodes.get("task")
            if task is not None:  # first: a phase that sees its goal cancelled must not retry
                task.fail_running(reason)
            await self._stop_arm()

    async def _wait_first_arm_state(self, timeout_s: float = 5.0) -> None:
        reader = self.bus.latest("arm/state", ArmState)
        msg = await reader.wait_new(timeout_s)
        if msg is None:
            raise RuntimeError(f"the control loop published no arm/state within {timeout_s} s")

    async def _supervise(self, name: str, run: Callable[[], Awaitable[None]]) -> None:
        """Run a node; on an exception stop the arm, fail the task, restart after a back-off.
        The node's ``health/{name}`` token lives exactly while it runs: undeclared when it
        crashes (a watcher sees it gone during the back-off), declared again on restart."""
        while True:
            token = self.bus.liveliness(name)
            try:
                await run()
                log.warning("%s returned; restarting", name)
            except asyncio.CancelledError:
                raise
            except Exception as e:
                self.crashes[name] = self.crashes.get(name, 0) + 1
                log.exception("%s crashed (%d): %s", name, self.crashes[name], e)
                _undeclare(token)
                await self._stop_arm()
                task = self.nodes.get("task")
                if task is not None and name != "task":
                    task.fail_running(f"{name} crashed: {type(e).__name__}: {e}")
            finally:
                _undeclare(token)
            await self.clock.sleep(RESTART_BACKOFF_S)

    # -- health --------------------------------------------------------------------------------

    def healthy(self) -> bool:
        """The control loop (when this process runs it) ticked within the last 0.5 s of service
        time and nothing is dead."""
        alive = all(not t.done() for t in self._tasks.values())
        if "control" not in self.nodes:
            return alive and bool(self._tasks)
        last = getattr(self.nodes["control"], "last_tick_ns", None)
        if last is None:
            return False
        return alive and (self.clock.now_ns() - last) < 0.5 * NS_PER_S

    async def watchdog(self) -> None:
        """Ping systemd's watchdog at half its interval while :meth:`healthy`."""
        if self.notifier.watchdog_s is None:
            return
        while True:
            if self.healthy():
                self.notifier.watchdog()
            await asyncio.sleep(self.notifier.watchdog_s / 2)

    # -- stop ----------------------------------------------------------------------------------

    async def _stop_arm(self, final: bool = False) -> None:
        control = self.nodes.get("control")
        try:
            if control is not None and hasattr(control, "stop"):
                await control.stop(final=final)
            elif self.arm is not None:
                await self.arm.stop()
        except Exception as e:  # stopping must go on
            log.error("stopping the arm failed: %s", e)

    async def stop(self) -> None:
        """Zero velocity, then coroutines, drivers, world, Zenoh session. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        self.notifier.stopping()
        for watch in self._peer_tasks:
            watch.cancel()
        await self._stop_arm(final=True)
        log.info("shutdown: arm stopped (zero velocity)")
        for task in self._tasks.values():
            task.cancel()
        await asyncio.gather(*self._tasks.values(), *self._peer_tasks, return_exceptions=True)
        await self._stack.aclose()
        log.info("shutdown: drivers closed")
        if self._world_task is not None:
            self._world_task.cancel()
            await asyncio.gather(self._world_task, return_exceptions=True)
        if self._pose_task is not None:
            self._pose_task.cancel()
            await asyncio.gather(self._pose_task, return_exceptions=True)
        if self.recorder is not None:
            self.recorder.close()  # after the nodes: every message they published is in it
        if self._bus is not None:
            self._bus.close()
        if self._realtime is not None:
            realtime.restore(self._realtime)
        log.info("shutdown: bus closed; service stopped")

    async def run(self, stop: asyncio.Event) -> None:
        """Start, serve until ``stop`` is set, then stop (also on errors)."""
        try:
            await self.start()
            wd = asyncio.create_task(self.watchdog(), name="watchdog")
            try:
                await stop.wait()
            finally:
                wd.cancel()
        finally:
            await self.stop()

    async def __aenter__(self) -> Service:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()
