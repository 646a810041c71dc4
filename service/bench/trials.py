"""Trials of the plug task through the real service, judged twice: by the service's own verdict
and by the simulator's truth.

A trial builds the seeded world, starts the whole service on it (Zenoh session, perception,
modelling, control, task, sim drivers; the same code path as `cableplug serve`), sends one
`task/run` query, records the status stream and the control status (alignment errors over
time), and reads the truth at the end. A *false success* is a success the truth contradicts
(the plug is not seated in the target socket).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from schemas.base import Header
from schemas.messages import ControlStatus, GoalKind, TaskRequest, TaskResult, TaskStatus
from service.config import ServiceConfig


@dataclass
class Trial:
    """One trial's figures (times in simulated seconds unless named wall)."""

    seed: int
    cable: str
    initial: str
    success: bool
    truth_success: bool
    false_success: bool
    final_phase: str
    failure_reason: str
    total_s: float
    phase_durations_s: dict[str, float]
    retries: dict[str, int]
    velocity_limit_hits: int
    position_limit_hits: int
    wall_s: float
    plug_state: str
    align_trace: list[tuple[float, float, float]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def trial_config(base: ServiceConfig, seed: int, cable: str, initial: str, speed: float) -> ServiceConfig:
    sim = base.sim.model_copy(update={"seed": seed, "cable": cable, "initial": initial})
    clock = base.clock.model_copy(update={"speed": speed})
    return base.model_copy(update={"sim": sim, "clock": clock})


async def run_trial(
    cfg: ServiceConfig,
    timeout_s: float = 120.0,
    stop_after: str | None = None,
    on_phase: Callable[[str, Any], None] | None = None,
) -> Trial:
    """Run one task on a fresh world and service. ``on_phase(phase, world)`` is called at every
    phase transition (the disturbance experiment adds tip mass there)."""
    from service.app import Service

    wall0 = time.perf_counter()
    service = Service(cfg)
    trace: list[tuple[float, float, float]] = []
    async with service:
        bus, world = service.bus, service.world
        status = bus.subscribe("task/status", TaskStatus, maxsize=256)
        control = bus.subscribe("control/status", ControlStatus, maxsize=512)

        async def follow_status() -> None:
            last = None
            async for st in status:
                if st.phase != last:
                    last = st.phase
                    if on_phase is not None:
                        on_phase(st.phase.value, world)

        async def follow_control() -> None:
            async for cs in control:
                if cs.kind == GoalKind.ALIGN and cs.position_error_m is not None:
                    trace.append((cs.elapsed_s, cs.position_error_m, cs.rotation_error_rad or 0.0))

        followers = [asyncio.create_task(follow_status()), asyncio.create_task(follow_control())]
        request = TaskRequest(header=Header(stamp_ns=service.clock.now_ns()),
                              cable_profile=cfg.sim.cable, timeout_s=timeout_s, stop_after=stop_after)
        try:
            result = await bus.query("task/run", request, TaskResult, timeout_s=timeout_s + 10.0)
        finally:
            for f in followers:
                f.cancel()
        truth = world.truth()
    return _trial(cfg, result, truth, time.perf_counter() - wall0, trace, stop_after)


def _trial(cfg: ServiceConfig, result: TaskResult, truth: Any, wall_s: float,
           trace: list[tuple[float, float, float]], stop_after: str | None) -> Trial:
    plug_state = getattr(truth.plug_state, "value", str(truth.plug_state))
    if stop_after in (None, "insert"):
        truth_success = plug_state == "target"
    elif stop_after == "grasp":
        truth_success = bool(truth.gripper_holding)
    else:
        truth_success = plug_state in ("held",)
    c = truth.counters
    return Trial(
        seed=cfg.sim.seed, cable=cfg.sim.cable, initial=cfg.sim.initial,
        success=result.success, truth_success=truth_success,
        false_success=result.success and not truth_success,
        final_phase=result.final_phase.value, failure_reason=result.failure_reason,
        total_s=result.total_s, phase_durations_s=dict(result.phase_durations_s),
        retries=dict(result.retries), velocity_limit_hits=c.velocity_limit_hits,
        position_limit_hits=c.position_limit_hits, wall_s=wall_s, plug_state=plug_state,
        align_trace=trace,
    )
