"""The simulated world: the one owner of the truth (arm, gripper, cable, plug, sockets, time).

    world = make_world(Scenario.from_seed(7), clock)      # sim.scenario
    await world.run()                                     # steps on the clock until cancelled
    world.step(0.005)                                     # or step it by hand (tests)

One step of ``dt`` (``step``), in this order:

1. Gripper: the fingers move; when the closing jaws reach the cable's diameter and a rod node is
   within 1 cm of the jaws' centre (the end-effector origin), that node is clamped, position and
   tangent fixed in the end-effector frame; opening releases it (``sim.gripper``).
2. Stall directions from the previous state (the arm must not advance along them):
   - the force the gripper exerts on the rod, when above ``stall_force_n`` (15 N): its direction;
   - a held, free plug whose tip is at the wall or a socket face (within ``TIP_CONTACT_M``) or
     would pass it in this step: -y (into the wall);
   - a plug seated and held: -y (the plug bottoms out in the socket);
   - the hand (fingers, last link) touching the wall plane: -y.
3. Arm: stale rule, limits, stall, integration (``sim.arm``).
4. Rod: the clamps (anchor; the socket holding a seated plug at its pose, tip tangent +y; the
   gripper) are set and the rod is updated (a warm-started quasi-static solve, ``sim.rod``)
   every ``rod_every`` steps.
5. Sockets: a seated plug whose pull along the socket axis exceeds the magnets' force comes
   out; a free plug within the capture tolerance of a socket is pulled in and seated
   (``sim.sockets``).

Not modelled (documented limits): collisions between the arm and the cable (the cable passes
through the links), and between the arm and the wall beyond the hand's stall; the plug's prongs
(the seated tip sits on the socket face).

Threads: ``run()`` steps the world on the event loop (tests on a manual clock);
``run(thread=True)`` (the service) steps it on a thread of its own, so that a step (about a
millisecond of Python and numpy) never stands between the control loop's due time and its tick:
the loop's thread only waits for the GIL, which CPython hands over within its switch interval.
While it runs there, the drivers' calls never wait for a step: ``joint_state()`` and
``gripper_state()`` return the copies published after the last step, and the commands
(``command_velocity``, ``stop_arm``, ``command_gripper``) are checked at once and queued for the
next step, in order; ``camera_snapshot()`` is taken by the world's thread after its next step
(no thread of a lower priority ever holds what the world's thread waits for). Everything else
that reads or changes the world (``truth()``, ``scene_geometry()``, ``set_tip_mass()``,
``place_arm()``) takes the world's lock, which a step holds: tests and benchmarks.
``scene_geometry()`` and ``truth()`` return snapshots (copies) that worker threads may use
freely.
"""

from __future__ import annotations

import asyncio
import collections
import concurrent.futures
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drivers.protocol import GripperState, JointState
from schemas.geometry import frame_from_x_axis
from service.clock import NS_PER_S, Clock, Rate
from sim.arm import KinematicArm
from sim.cable import CableProfile
from sim.gripper import GRASP_RADIUS_M, Gripper
from sim.render_dressing import Dressing
from sim.rod import Clamp, Rod
from sim.rod_types import RodStatus
from sim.sockets import AXIS, Socket
from sim.truth import PlugState, WorldTruth
from sim.world_scene import build_scene

log = logging.getLogger(__name__)

#: A held plug's tip this close to the wall or a socket face is in contact [m].
TIP_CONTACT_M = 0.001
#: The longest simulated time one ``run`` tick integrates when the loop fell behind [s].
MAX_CATCH_UP_S = 0.05
#: Where the world's ticks fall on the clock's grid: 0.5 ms after the control loop's.
WORLD_PHASE_NS = 500_000
#: The same on its own thread: between two control ticks (which fall on multiples of 10 ms), so
#: that a step holds the GIL least when the loop's thread wakes.
THREAD_PHASE_NS = 2_500_000


@dataclass(frozen=True)
class WorldEvent:
    """A plug event: ``kind`` "seated" or "unseated", the socket, and for "unseated" the pull
    [N] along the socket axis that broke the magnets' hold (truth, for tests and benchmarks)."""

    time_ns: int
    kind: str
    socket: str
    pull_n: float


#: Hand speed out of the wall above which a pull on a seated plug counts [m/s].
RECEDING_MPS = 1e-4


class World:
    """Arm, gripper, cable and sockets under one clock (module docstring)."""

    def __init__(
        self,
        *,
        profile: CableProfile,
        rod: Rod,
        arm: KinematicArm,
        gripper: Gripper,
        source: Socket,
        target: Socket,
        wall_y_m: float,
        anchor_m: np.ndarray,
        anchor_tangent: np.ndarray | None,
        clock: Clock | None = None,
        rate_hz: float = 200.0,
        rod_every: int = 1,
        stall_force_n: float = 15.0,
    ) -> None:
        if rate_hz < 200.0:
            raise ValueError(f"the world must step at >= 200 Hz, got {rate_hz!r}")
        self.profile, self.rod, self.arm, self.gripper = profile, rod, arm, gripper
        self.sockets = {"source": source, "target": target}
        self.wall_y_m = float(wall_y_m)
        self.clock, self.rate_hz, self.rod_every = clock, float(rate_hz), int(rod_every)
        self.stall_force_n = float(stall_force_n)
        self.time_ns = clock.now_ns() if clock is not None else 0
        self.steps = 0
        self.seated_in: str | None = None
        self.grasp_node: int | None = None
        self._grasp_ee: tuple[np.ndarray, np.ndarray] | None = None
        self._tip_mass_kg = 0.0
        self.arm_wall_contacts = 0
        self.T_world_ee = arm.model.forward_kinematics(arm.q_rad)
        self.rod.set_clamp("anchor", Clamp(self.rod.n_nodes - 1, anchor_m, anchor_tangent))
        self.rod.set_wall(self.wall_y_m)
        self._rearmed = {"source": True, "target": True}
        self.grip_force_n = np.zeros(3)
        self.socket_force_n = np.zeros(3)
        self.events: list[WorldEvent] = []
        self.rod_status: RodStatus | None = None
        #: The camera models by name (``sim.camera``), set by ``make_world`` from the scenario;
        #: the driver factory builds a ``SimCamera`` for each.
        self.cameras: dict[str, object] = {}
        self.dressing: Dressing | None = None  # a cluttered scene's dressing
        self.camera_mounts: dict[str, np.ndarray] = {}  # name -> T_ee_camera (on the hand)
        # run(thread=True): the lock a step holds, the commands queued for the next step, the
        # drivers' view published after each step
        self._lock = threading.RLock()
        self._ops: collections.deque[Callable[[], None]] = collections.deque()
        self._snapshot_requests: collections.deque[concurrent.futures.Future] = collections.deque()
        self.threaded = False
        self._published: tuple[JointState, GripperState] | None = None
        #: On its own thread: ticks, and how far behind the clock the world was at a tick [ms]
        self.thread_ticks = 0
        self.thread_max_behind_ms = 0.0
        #: Called after every step, outside the lock, on the thread that stepped (a server
        #: publishing the drivers' view: ``sim.serve``); an exception is logged, not raised.
        self.step_listeners: list[Callable[[], None]] = []

    # ----------------------------------------------------------------------------- stepping
    def step(self, dt_s: float) -> None:
        """Advance the world by ``dt_s`` of simulated time (module docstring)."""
        with self._lock:
            self._apply_ops()
            self._step(dt_s)
            if self.threaded:
                self._publish()
                while self._snapshot_requests:
                    self._answer(self._snapshot_requests.popleft())
        for listener in self.step_listeners:
            try:
                listener()
            except Exception:  # noqa: BLE001 - a listener must not stop the world
                log.exception("a step listener of the simulated world failed")

    def _step(self, dt_s: float) -> None:
        self._step_gripper(dt_s)
        stall = self._stall_dirs(dt_s)
        self.arm.step(dt_s, self.time_ns, stall)
        self.T_world_ee = self.arm.model.forward_kinematics(self.arm.q_rad)
        self._hand_wall_contact()
        self._update_grip_clamp()
        self.steps += 1
        if self.steps % self.rod_every == 0:
            self.rod_status = self.rod.update()
            self._read_forces()
        self._update_plug()
        self.time_ns += int(round(dt_s * NS_PER_S))

    async def run(self, thread: bool = False, on_thread: Callable[[], None] | None = None) -> None:
        """Step at ``rate_hz`` on the clock until cancelled; when the loop falls behind, the
        missed time is integrated in whole steps (up to ``MAX_CATCH_UP_S`` per tick).
        ``thread``: on a thread of its own (module docstring; a clock of real, or scaled real,
        time), which this coroutine starts and stops; ``on_thread`` is called first on it (its
        scheduling)."""
        if self.clock is None:
            raise RuntimeError("World.run needs a clock; construct the world with one")
        if thread:
            await self._run_on_thread(on_thread)
            return
        # off the control loop's grid (its ticks at multiples of its period, on the same
        # thread): a step starts just after a control tick and half a step later
        rate = Rate(self.clock, self.rate_hz, phase_ns=WORLD_PHASE_NS)
        self.rate = rate
        dt_ns = rate.period_ns
        max_steps = max(1, int(MAX_CATCH_UP_S * NS_PER_S) // dt_ns)
        self.time_ns = self.clock.now_ns()
        while True:
            await rate.tick()
            behind = (self.clock.now_ns() - self.time_ns) // dt_ns
            for k in range(int(min(max(behind, 1), max_steps))):
                if k:  # catching up: let the control loop and the rest run between steps
                    await asyncio.sleep(0)
                self.step(dt_ns / NS_PER_S)
            if self.clock.now_ns() - self.time_ns > 4 * MAX_CATCH_UP_S * NS_PER_S:
                self.time_ns = self.clock.now_ns()  # hopelessly behind: drop the backlog

    async def _run_on_thread(self, on_thread: Callable[[], None] | None) -> None:
        stop = threading.Event()
        done: concurrent.futures.Future[None] = concurrent.futures.Future()
        worker = threading.Thread(
            target=self._thread_main, args=(stop, done, on_thread), name="sim-world", daemon=True
        )
        with self._lock:
            self._publish()
            self.threaded = True
        worker.start()
        try:
            await asyncio.wrap_future(done)
        finally:
            stop.set()
            worker.join(timeout=1.0)
            with self._lock:
                self.threaded = False
                self._apply_ops()  # a stop queued last still reaches the arm
                while self._snapshot_requests:
                    self._answer(self._snapshot_requests.popleft())

    def _thread_main(
        self,
        stop: threading.Event,
        done: concurrent.futures.Future,
        on_thread: Callable[[], None] | None,
    ) -> None:
        try:
            if on_thread is not None:
                on_thread()
            self._step_on_schedule(stop)
        except BaseException as e:  # noqa: BLE001 - handed to the coroutine that waits
            log.exception("the simulated world's thread failed: %s", e)
            if not done.cancelled():
                done.set_exception(e)
        else:
            if not done.cancelled():  # the coroutine was cancelled: nobody waits
                done.set_result(None)

    def _step_on_schedule(self, stop: threading.Event) -> None:
        """The thread's loop: ``run``'s schedule and catch-up, waiting on ``stop``."""
        clock = self.clock
        if clock is None:
            raise RuntimeError("the world's thread needs a clock (World(clock=...))")
        dt_ns = int(round(NS_PER_S / self.rate_hz))
        max_steps = max(1, int(MAX_CATCH_UP_S * NS_PER_S) // dt_ns)
        self.time_ns = clock.now_ns()
        due = self.time_ns - (self.time_ns - THREAD_PHASE_NS) % dt_ns + dt_ns
        while not stop.is_set():
            now = clock.now_ns()
            if now < due:
                stop.wait((due - now) / NS_PER_S / clock.speed)
                continue
            behind = (now - self.time_ns) // dt_ns
            self.thread_ticks += 1
            self.thread_max_behind_ms = max(self.thread_max_behind_ms, (now - self.time_ns) / 1e6)
            for _ in range(int(min(max(behind, 1), max_steps))):
                self.step(dt_ns / NS_PER_S)
            if clock.now_ns() - self.time_ns > 4 * MAX_CATCH_UP_S * NS_PER_S:
                self.time_ns = clock.now_ns()  # hopelessly behind: drop the backlog
            due += dt_ns
            if due <= now:  # late by a whole period: the next tick on the grid
                due += ((now - due) // dt_ns + 1) * dt_ns

    def _apply_ops(self) -> None:
        while self._ops:
            self._ops.popleft()()

    def _publish(self) -> None:
        """The drivers' view of the world now (read by ``joint_state``, ``gripper_state``)."""
        self._published = (self._joint_state_now(), self._gripper_state_now())

    def _later_or_now(self, op: Callable[[], None]) -> None:
        """``op`` at the next step on the world's thread, or now when stepped by the caller."""
        if self.threaded:
            self._ops.append(op)
        else:
            op()

    # ------------------------------------------------------------------- the drivers' view
    def command_velocity(self, qdot_radps: np.ndarray, stamp_ns: int) -> None:
        """A joint-velocity command from the arm driver (validated by ``KinematicArm``)."""
        qd = self.arm.checked_command(qdot_radps)
        self._later_or_now(lambda: self.arm.command(qd, stamp_ns))

    def stop_arm(self) -> None:
        self._later_or_now(self.arm.stop)

    def joint_state(self) -> JointState:
        published = self._published
        if self.threaded and published is not None:
            return published[0]
        return self._joint_state_now()

    def _joint_state_now(self) -> JointState:
        return JointState(
            stamp_ns=self.time_ns,
            position_rad=self.arm.q_rad.copy(),
            velocity_radps=self.arm.qdot_radps.copy(),
        )

    def command_gripper(self, closed: bool) -> None:
        self._later_or_now(lambda: self._command_gripper_now(bool(closed)))

    def _command_gripper_now(self, closed: bool) -> None:
        if self.gripper.command(closed):
            self._release()

    def gripper_state(self) -> GripperState:
        published = self._published
        if self.threaded and published is not None:
            return published[1]
        return self._gripper_state_now()

    def _gripper_state_now(self) -> GripperState:
        g = self.gripper
        return GripperState(
            stamp_ns=self.time_ns, closed=g.closing, holding=g.holding, moving=g.moving
        )

    def camera_snapshot(self) -> concurrent.futures.Future:
        """A future of (time_ns, ``scene_geometry()``, T_world_ee) of one instant between two
        steps: taken after the next step on the world's thread, or now when stepped by hand."""
        fut: concurrent.futures.Future = concurrent.futures.Future()
        if self.threaded:
            self._snapshot_requests.append(fut)
        else:
            with self._lock:
                self._answer(fut)
        return fut

    def _answer(self, fut: concurrent.futures.Future) -> None:
        if fut.set_running_or_notify_cancel():
            fut.set_result((self.time_ns, build_scene(self), self.T_world_ee.copy()))

    def set_tip_mass(self, mass_kg: float) -> None:
        """Add (or change, or with 0 remove) an extra point mass at the plug tip [kg]."""
        if not (np.isfinite(mass_kg) and 0.0 <= mass_kg <= 1.0):
            raise ValueError(f"expected a tip mass in [0, 1] kg, got {mass_kg!r}")
        with self._lock:
            self._tip_mass_kg = float(mass_kg)
            if self._tip_mass_kg > 0:
                self.rod.add_point_mass("tip", 0, self._tip_mass_kg)
            else:
                self.rod.remove_point_mass("tip")

    def place_arm(self, q_rad: np.ndarray) -> None:
        """Put the arm at ``q_rad`` at rest (scenario set-up, tests, benchmarks; a held cable
        follows at the next step)."""
        q = np.asarray(q_rad, dtype=float).reshape(-1)
        if q.shape != (6,) or not self.arm.model.within_limits(q):
            raise ValueError(f"expected 6 joint angles within the JACO's limits, got {q_rad!r}")
        with self._lock:
            self.arm.q_rad, self.arm.qdot_radps = q.copy(), np.zeros(6)
            self.arm.stop()
            self.T_world_ee = self.arm.model.forward_kinematics(q)
            if self.threaded:
                self._publish()

    def scene_geometry(self):
        """A snapshot of what the cameras see (``sim.render_scene.SceneGeometry``)."""
        with self._lock:
            return build_scene(self)

    # --------------------------------------------------------------------------- internals
    def _step_gripper(self, dt_s: float) -> None:
        if not self.gripper.step(dt_s, self.profile.radius_m):
            return
        origin = self.T_world_ee[:3, 3]
        node = self.rod.nearest_node(origin)
        dist = self.rod.distance_m(origin)
        if dist <= GRASP_RADIUS_M and 2 <= node <= self.rod.n_nodes - 2:
            self.gripper.grasp(self.profile.radius_m)
            R, p = self.T_world_ee[:3, :3], self.T_world_ee[:3, 3]
            X = self.rod.positions_m
            self._grasp_ee = (R.T @ (X[node] - p), R.T @ self.rod.tangent(node))
            self.grasp_node = node
            self._update_grip_clamp()

    def _read_forces(self) -> None:
        """The clamps' reactions on the rod after its update [N]."""
        clamps = self.rod.clamps
        self.grip_force_n = (
            self.rod.reaction_force_n("gripper") if "gripper" in clamps else np.zeros(3)
        )
        self.socket_force_n = (
            self.rod.reaction_force_n("socket") if "socket" in clamps else np.zeros(3)
        )

    def _release(self) -> None:
        self.grasp_node, self._grasp_ee = None, None
        self.rod.remove_clamp("gripper")
        self.grip_force_n = np.zeros(3)

    def _update_grip_clamp(self) -> None:
        if self.grasp_node is None:
            return
        R, p = self.T_world_ee[:3, :3], self.T_world_ee[:3, 3]
        assert self._grasp_ee is not None  # set with grasp_node
        p_ee, t_ee = self._grasp_ee
        self.rod.set_clamp("gripper", Clamp(self.grasp_node, p + R @ p_ee, R @ t_ee))

    def _stall_dirs(self, dt_s: float) -> list[np.ndarray]:
        dirs: list[np.ndarray] = []
        into_wall = -AXIS
        if self.grasp_node is not None:
            f = self.grip_force_n
            mag = float(np.linalg.norm(f))
            if mag > self.stall_force_n:
                dirs.append(f / mag)
            if self.seated_in is not None:
                dirs.append(into_wall)
            elif self._tip_blocked(dt_s):
                dirs.append(into_wall)
        if self._hand_touches_wall():
            dirs.append(into_wall)
        return dirs

    def _tip_blocked(self, dt_s: float) -> bool:
        tip = self.rod.positions_m[0]
        stop = max(s.stop_y(tip) for s in self.sockets.values())
        stop = max(stop, self.wall_y_m)
        v = self.arm.model.jacobian_world(self.arm.q_rad)[:3] @ self.arm.qdot_radps
        return bool(tip[1] + min(v[1], 0.0) * dt_s <= stop + TIP_CONTACT_M)

    def _hand_points(self) -> np.ndarray:
        from sim.gripper import FINGER_Z_M

        T = self.T_world_ee
        return T[:3, 3] + T[:3, 2] * FINGER_Z_M[1]

    def _hand_touches_wall(self) -> bool:
        return bool(self._hand_points()[1] - 0.01 <= self.wall_y_m)

    def _hand_wall_contact(self) -> None:
        if self._hand_points()[1] - 0.01 < self.wall_y_m - 1e-4:
            self.arm_wall_contacts += 1

    def _update_plug(self) -> None:
        if self.seated_in is not None:
            sock = self.sockets[self.seated_in]
            if sock.releases(self.socket_force_n) and self._hand_receding():
                self.events.append(
                    WorldEvent(
                        self.time_ns, "unseated", self.seated_in, sock.pull_n(self.socket_force_n)
                    )
                )
                self._rearmed[self.seated_in] = False
                self.seated_in = None
                self.rod.remove_clamp("socket")
            return
        X = self.rod.positions_m
        insert_dir = self.rod.tip_axis
        for name, sock in self.sockets.items():
            if not self._rearmed[name]:
                # a plug just pulled out is not recaptured until it has left the capture zone
                self._rearmed[name] = sock.away(X[0])
            elif sock.captures(X[0], insert_dir):
                self.seat(name)  # the magnets pull it in: solve at the seat
                self.rod_status = self.rod.update()
                self._read_forces()
                return

    def _hand_receding(self) -> bool:
        """The end effector moves out of the wall (along +y, the sockets' axis): only then can
        a pull on the seated plug be the arm pulling it out. The held stretch between a seated
        plug and the jaws is very stiff, and pressing on it can make the quasi-static rod report
        a large axial force that is no pull (the real plug sits in a guiding bore)."""
        v = self.arm.model.jacobian_world(self.arm.q_rad)[:3] @ self.arm.qdot_radps
        return float(v @ AXIS) > RECEDING_MPS

    def seat(self, name: str) -> None:
        """Seat the plug in socket ``name`` (capture, or the scenario's initial state)."""
        sock = self.sockets[name]
        self.events.append(WorldEvent(self.time_ns, "seated", name, 0.0))
        self.seated_in = name
        self.rod.set_clamp("socket", Clamp(0, sock.face_center_m, AXIS))
        self.socket_force_n = np.zeros(3)

    # ------------------------------------------------------------------------------- truth
    def truth(self) -> WorldTruth:
        """The ground truth (``sim.truth``): tests and benchmarks only, never the service."""
        with self._lock:
            return self._truth()

    def _truth(self) -> WorldTruth:
        X = self.rod.positions_m.copy()
        insert_dir = self.rod.tip_axis
        holding = self.grasp_node is not None
        if self.seated_in is not None:
            state = PlugState(self.seated_in)
        else:
            state = PlugState.HELD if holding else PlugState.FREE
        pull = self.sockets[self.seated_in].pull_n(self.socket_force_n) if self.seated_in else 0.0
        grip_f = self.grip_force_n if holding else np.zeros(3)
        arcs = self.rod.arc_length_m
        return WorldTruth(
            time_ns=self.time_ns,
            centerline_m=X,
            T_world_plug_tip=frame_from_x_axis(insert_dir, X[0]),
            plug_state=state,
            seated_in=self.seated_in,
            T_world_source=self.sockets["source"].T_world_socket(),
            T_world_target=self.sockets["target"].T_world_socket(),
            gripper_holding=holding,
            grasp_node=self.grasp_node,
            grasp_arc_m=float(arcs[self.grasp_node]) if holding else None,
            q_rad=self.arm.q_rad.copy(),
            qdot_radps=self.arm.qdot_radps.copy(),
            T_world_ee=self.T_world_ee.copy(),
            counters=_copy(self.arm.counters),
            socket_pull_n=pull,
            grip_force_n=np.asarray(grip_f, dtype=float).copy(),
            tip_mass_kg=self._tip_mass_kg,
            arm_wall_contacts=self.arm_wall_contacts,
        )


def _copy(counters):
    from dataclasses import replace

    return replace(counters)
