"""Trials of the plug task through the real service, judged twice: by the service's own verdict
and by the simulator's truth.

A trial builds the seeded world, starts the whole service on it (Zenoh session on loopback,
perception, modelling, control, task, sim drivers: the code path of `cableplug run`), sends one
`task/run` query and records, while it runs: the phase entry times (`task/status`), the
controller's own alignment errors (`control/status`, ALIGN goals), the true alignment errors
(``World.truth()`` at 10 Hz of simulated time during pre_insert) and the cable model and cloud
the service holds when the grasp phase starts. At the end it reads the truth.

Truth verdicts (:func:`truth_verdict`), by how far the task was asked to go:

- whole task / ``insert``: the plug is seated in the target socket;
- ``grasp``: the gripper holds the cable;
- ``unplug``: the plug is held and in no socket;
- ``pre_insert``: held, and the true tip lies where insertion would capture it: within the
  target socket's capture radius of its axis and capture angle of its direction (``[sim]``);
- ``initialize``: no truth (None).

A *false success* is a success the truth contradicts (:func:`is_false_success`). A trial that
cannot run (the service does not start, the query fails) is a failure with the reason, never
an exception: failures are data.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from schemas.base import Header
from schemas.messages import (
    CableCloud,
    CableModel,
    ControlStatus,
    GoalKind,
    TaskRequest,
    TaskResult,
    TaskStatus,
)
from service.config import ServiceConfig
from sim.harness.verdicts import (
    is_false_success,
    true_alignment_error,
    true_capture_offsets,
    truth_verdict,
)

log = logging.getLogger("cableplug.bench")

TRUTH_PERIOD_S = 0.1


@dataclass
class Trial:
    """One trial's figures (times in simulated seconds unless named wall).

    align_trace: (goal_id, t_s, position_error_m, rotation_error_rad) of ALIGN goals, the
    controller's own estimate (control/status); truth_trace: (t_s, position_error_m,
    rotation_error_rad) of the true `cable_tip` against the true `pre_insert` frame, 10 Hz
    while the phase is pre_insert; t_s: seconds since the task was asked for.
    phase_start_s: task time each phase first began.
    """

    seed: int
    cable: str
    initial: str
    stop_after: str | None
    success: bool
    truth_success: bool | None
    false_success: bool
    final_phase: str
    failed_phase: str | None
    failure_reason: str
    total_s: float
    phase_durations_s: dict[str, float]
    phase_start_s: dict[str, float]
    retries: dict[str, int]
    velocity_limit_hits: int
    position_limit_hits: int
    stale_steps: int
    plug_state: str
    gripper_holding: bool
    tip_mass_kg: float
    true_tip_radial_m: float | None
    true_tip_angle_deg: float | None
    wall_s: float
    speed: float
    stall_limit_steps: int = 0  # steps a contact's stall drove a joint onto its stop (sim.arm)
    timing: dict[str, int] = field(default_factory=dict)
    align_trace: list[tuple[int, float, float, float]] = field(default_factory=list)
    truth_trace: list[tuple[float, float, float]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def limit_violations(self) -> int:
        return self.velocity_limit_hits + self.position_limit_hits

    @property
    def keep_up(self) -> float | None:
        """The fraction of its periods the slower of the world (200 Hz) and the control loop
        (100 Hz) ran on the scaled clock (1: kept up; missed periods are overruns)."""
        fr = [
            self.timing[f"{n}_ticks"]
            / max(1, self.timing[f"{n}_ticks"] + self.timing[f"{n}_overruns"])
            for n in ("world", "control")
            if f"{n}_ticks" in self.timing
        ]
        return min(fr) if fr else None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["limit_violations"] = self.limit_violations
        d["keep_up"] = self.keep_up
        return d


def trial_config(
    base: ServiceConfig,
    seed: int,
    cable: str | None,
    initial: str,
    speed: float,
    tip_mass_kg: float | None = None,
) -> ServiceConfig:
    """``base`` with the scene (seed, cable, initial), the clock speed and a fresh loopback bus
    (its own free port, multicast off: nothing leaves the machine, trials never meet).
    ``cable``: a preset name; None or ``base``'s preset keep ``base``'s ``[sim.cable]`` (and the
    modelling profile it implies)."""
    from service.bus.loopback import loopback_config
    from service.config import apply_cable_profile

    sim_update: dict[str, Any] = {"seed": seed, "initial": initial}
    if tip_mass_kg is not None:
        sim_update["tip_mass_kg"] = tip_mass_kg
    sim = base.sim if cable is None or cable == base.sim.cable_name else base.sim.with_cable(cable)
    cfg = base.model_copy(
        update={
            "sim": sim.model_copy(update=sim_update),
            "clock": base.clock.model_copy(update={"speed": speed}),
            "bus": loopback_config(),
            "modeling": base.modeling.model_copy(deep=True),
            "perception": base.perception.model_copy(deep=True),
        }
    )
    return apply_cable_profile(cfg)


class _Recorder:
    """What a trial watches on the bus while the task runs."""

    def __init__(self, service: Any, cfg: ServiceConfig, on_phase: Callable | None) -> None:
        self.service, self.cfg, self.on_phase = service, cfg, on_phase
        bus = service.bus
        self.status = bus.subscribe("task/status", TaskStatus, maxsize=256)
        self.control = bus.subscribe("control/status", ControlStatus, maxsize=1024)
        self.model = bus.latest("model/cable", CableModel)
        self.cloud = bus.latest("perception/cable_cloud", CableCloud)
        self.phase = ""
        self.t0_ns = service.clock.now_ns()  # times in the traces: seconds since this
        self.phase_start_s: dict[str, float] = {}
        self.align_trace: list[tuple[int, float, float, float]] = []
        self.truth_trace: list[tuple[float, float, float]] = []
        self.extra: dict[str, Any] = {}

    async def follow_status(self) -> None:
        async for st in self.status:
            if st.phase.value == self.phase:
                continue
            self.phase = st.phase.value
            self.phase_start_s.setdefault(self.phase, st.elapsed_s)
            if self.phase == "grasp" and "model_at_grasp" not in self.extra:
                self._keep_model()
            if self.on_phase is not None:
                try:
                    self.on_phase(self.phase, self.service.world)
                except Exception as e:  # a hook's error is the bench's, reported, not raised
                    self.extra.setdefault("hook_errors", []).append(f"{self.phase}: {e}")

    def _keep_model(self) -> None:
        m, c = self.model.get(), self.cloud.get()
        if m is not None:
            self.extra["model_at_grasp"] = m.model_dump(mode="json")
        if c is not None and c.found:
            self.extra["cloud_at_grasp_m"] = np.asarray(c.points_m, dtype=float)[::4].round(5)
            self.extra["cloud_box_uv"] = c.box_uv

    async def follow_control(self) -> None:
        async for cs in self.control:
            if cs.kind == GoalKind.ALIGN and cs.position_error_m is not None:
                t_s = (cs.header.stamp_ns - self.t0_ns) * 1e-9
                self.align_trace.append(
                    (cs.goal_id, t_s, cs.position_error_m, cs.rotation_error_rad or 0.0)
                )

    async def follow_truth(self) -> None:
        clock, world = self.service.clock, self.service.world
        stand_off = self.cfg.task.pre_insert_stand_off_m
        while True:
            await clock.sleep(TRUTH_PERIOD_S)
            if self.phase != "pre_insert":
                continue
            pos, rot = true_alignment_error(world.truth(), stand_off)
            self.truth_trace.append(((clock.now_ns() - self.t0_ns) * 1e-9, pos, rot))


async def run_trial(
    cfg: ServiceConfig,
    timeout_s: float = 120.0,
    stop_after: str | None = None,
    on_phase: Callable[[str, Any], None] | None = None,
    record_path: str | None = None,
) -> Trial:
    """Run one task on a fresh world and service; never raises for a failing task or service.
    ``on_phase(phase, world)`` is called at every phase transition (the disturbance experiment
    adds tip mass there). ``record_path``: the trial's bus, camera frames included, into this
    MCAP file (`[record]`; ``Trial.extra["recording"]``)."""
    from service.app import Service

    if record_path is not None:
        rec = cfg.record.model_copy(
            update={"enabled": True, "path": str(record_path), "camera_frames": True}
        )
        cfg = cfg.model_copy(update={"record": rec})

    wall0, cpu0 = time.perf_counter(), time.process_time()
    service = Service(cfg)
    result: TaskResult | None = None
    truth: Any = None
    recorder: _Recorder | None = None
    timing: dict[str, Any] = {}
    try:
        async with service:
            recorder = rec_ = _Recorder(service, cfg, on_phase)
            followers = [
                asyncio.create_task(f())
                for f in (rec_.follow_status, rec_.follow_control, rec_.follow_truth)
            ]
            try:
                result = await run_task(service.bus, cfg.sim.cable_name, timeout_s, stop_after)
            finally:
                for f in followers:
                    f.cancel()
                await asyncio.gather(*followers, return_exceptions=True)
            truth = service.world.truth()
            timing = _timing(service)
    except Exception as e:  # the service could not start or stop: a failed trial, with why
        log.error("trial seed %d: %s: %s", cfg.sim.seed, type(e).__name__, e)
        result = _failed_result(f"bench: service error: {type(e).__name__}: {e}")
        if truth is None and service.world is not None:
            truth = service.world.truth()
    timing["cpu_ms"] = int(1000 * (time.process_time() - cpu0))  # all threads of the process
    trial = make_trial(
        cfg, stop_after, result, truth, recorder, time.perf_counter() - wall0, timing
    )
    if record_path is not None:
        trial.extra["recording"] = str(record_path)
    return trial


# A trial whose loops ran fewer of their periods than this on the scaled clock ran on a host short
# of CPU: its timing is not the code's (see :func:`run_trial_at_pace`).
KEPT_PACE = 0.9


async def run_trial_at_pace(cfg: ServiceConfig, timeout_s: float = 120.0, **kw: Any) -> Trial:
    """:func:`run_trial`, judged on the code rather than on the host's spare CPU: when the task
    fails and its world or control loop missed more than a tenth of their periods (the clock
    ran ahead of them: a shared or slow host), it runs once more, on a fresh world, at a clock
    speed scaled down by what the loops kept up with. ``Trial.extra["first_try"]`` then keeps
    the first run's speed, keep-up and reason. A task that fails while its loops kept pace is a
    failure of the code, reported as it is."""
    first = await run_trial(cfg, timeout_s, **kw)
    keep_up = first.keep_up
    if first.success or keep_up is None or keep_up >= KEPT_PACE:
        return first
    speed = max(0.2, round(cfg.clock.speed * keep_up * 0.6, 2))
    log.warning(
        "trial seed %d: failed with its loops at %.0f %% of their periods at x%g: once more at x%g",
        cfg.sim.seed,
        100 * keep_up,
        cfg.clock.speed,
        speed,
    )
    from service.bus.loopback import loopback_config

    slow = cfg.model_copy(
        update={
            "clock": cfg.clock.model_copy(update={"speed": speed}),
            "bus": loopback_config(),  # a fresh port: the first service's may linger
        }
    )
    trial = await run_trial(slow, timeout_s, **kw)
    trial.extra["first_try"] = {
        "speed": first.speed,
        "keep_up": keep_up,
        "failure_reason": first.failure_reason,
    }
    return trial


async def run_task(bus: Any, cable: str, timeout_s: float, stop_after: str | None) -> TaskResult:
    """One `task/run` query of the trial's cable; its reply, or a failed result that says why
    there was none."""
    from service.bus import QueryError

    request = TaskRequest(
        header=Header(stamp_ns=bus.clock.now_ns()),
        cable_profile=cable,
        timeout_s=timeout_s,
        stop_after=stop_after,
    )
    try:
        return await bus.query("task/run", request, TaskResult, timeout_s=timeout_s + 10.0)
    except QueryError as e:
        return _failed_result(f"bench: task/run failed: {e}")


def _failed_result(reason: str) -> TaskResult:
    return TaskResult(
        header=Header(stamp_ns=0),
        task_id=0,
        success=False,
        final_phase="failed",
        failure_reason=reason,
    )


def _timing(service: Any) -> dict[str, int]:
    """Did the world and the control loop keep up with the scaled clock?"""
    out = {}
    for name, rate in (
        ("world", getattr(service.world, "rate", None)),
        ("control", getattr(service.nodes.get("control"), "rate", None)),
    ):
        if rate is not None:
            out[f"{name}_ticks"] = int(rate.stats.ticks)
            out[f"{name}_overruns"] = int(rate.stats.overruns)
    return out


def make_trial(
    cfg: ServiceConfig,
    stop_after: str | None,
    result: TaskResult,
    truth: Any,
    rec: _Recorder | None,
    wall_s: float,
    timing: dict[str, int],
) -> Trial:
    """The Trial record of a finished run (``truth`` None: the world never existed)."""
    plug_state = (
        "unknown" if truth is None else getattr(truth.plug_state, "value", str(truth.plug_state))
    )
    holding = bool(truth.gripper_holding) if truth is not None else False
    radial = angle = None
    if truth is not None:
        radial, angle = true_capture_offsets(truth)
    sim = cfg.sim
    verdict = (
        None
        if truth is None
        else truth_verdict(
            stop_after,
            plug_state,
            holding,
            radial,
            angle,
            sim.capture_radius_m,
            sim.capture_angle_deg,
        )
    )
    c = truth.counters if truth is not None else None
    return Trial(
        seed=sim.seed,
        cable=sim.cable_name,
        initial=sim.initial,
        stop_after=stop_after,
        success=result.success,
        truth_success=verdict,
        false_success=is_false_success(result.success, verdict),
        final_phase=result.final_phase.value,
        failed_phase=result.failed_phase.value if result.failed_phase else None,
        failure_reason=result.failure_reason,
        total_s=result.total_s,
        phase_durations_s=dict(result.phase_durations_s),
        phase_start_s=dict(rec.phase_start_s) if rec else {},
        retries=dict(result.retries),
        velocity_limit_hits=c.velocity_limit_hits if c else 0,
        position_limit_hits=c.position_limit_hits if c else 0,
        stall_limit_steps=c.stall_limit_steps if c else 0,
        stale_steps=c.stale_steps if c else 0,
        plug_state=plug_state,
        gripper_holding=holding,
        tip_mass_kg=float(truth.tip_mass_kg) if truth is not None else 0.0,
        true_tip_radial_m=radial,
        true_tip_angle_deg=angle,
        wall_s=wall_s,
        speed=cfg.clock.speed,
        timing=timing,
        align_trace=rec.align_trace if rec else [],
        truth_trace=rec.truth_trace if rec else [],
        extra=rec.extra if rec else {},
    )
