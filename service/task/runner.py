"""One run of the plug task: the phases in order, with guards, timeouts and bounded retries.

Event-driven: each phase waits on events (a fresh valid model, a goal's terminal status) and
returns an Outcome; the runner turns outcomes into transitions::

    INITIALIZE -> GRASP -> UNPLUG -> PRE_INSERT -> INSERT -> DONE
         any phase: RETRY (same phase, or the phase it names) while retries last, else FAILED
         cancel at any time: HOLD (zero velocity, gripper as it is) -> CANCELLED
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from schemas.messages import Phase
from service.clock import NS_PER_S, Clock
from service.task.phases import ORDER, PHASES, Outcome, Result, TaskContext

log = logging.getLogger(__name__)


@dataclass
class RunRecord:
    """What a run did: the phase now, per-phase durations and retries, the verdict."""

    task_id: int
    phase: Phase = Phase.IDLE
    started_ns: int = 0
    phase_started_ns: int = 0
    durations_s: dict[str, float] = field(default_factory=dict)
    retries: dict[str, int] = field(default_factory=dict)
    last_error: str = ""
    failed_phase: Phase | None = None
    success: bool = False
    total_s: float = 0.0


class TaskRunner:
    """Runs the phases of one task, reporting every transition through ``on_transition``."""

    def __init__(
        self,
        ctx: TaskContext,
        clock: Clock,
        record: RunRecord,
        on_transition: Callable[[RunRecord], None],
        stop_after: Phase | None = None,
    ) -> None:
        self.ctx = ctx
        self.order = ORDER[: ORDER.index(stop_after) + 1] if stop_after is not None else ORDER
        self.clock = clock
        self.record = record
        self._on_transition = on_transition

    def _enter(self, phase: Phase) -> None:
        now = self.clock.now_ns()
        rec = self.record
        if rec.phase in PHASES:
            key = rec.phase.value
            rec.durations_s[key] = (
                rec.durations_s.get(key, 0.0) + (now - rec.phase_started_ns) / NS_PER_S
            )
        rec.phase = phase
        rec.phase_started_ns = now
        rec.total_s = (now - rec.started_ns) / NS_PER_S
        log.info("task %d: %s", rec.task_id, phase.value)
        self._on_transition(rec)

    async def _attempt(self, phase: Phase) -> Result:
        timeout_s = getattr(self.ctx.cfg.timeouts_s, phase.value)
        try:
            async with asyncio.timeout(timeout_s / self.clock.speed):
                return await PHASES[phase](self.ctx)
        except TimeoutError:
            self.ctx.control.hold()
            return Result(Outcome.RETRY, f"{phase.value} timed out after {timeout_s:.1f} s")

    async def run(self) -> RunRecord:
        """Run to DONE or FAILED; cancellation propagates (the caller marks CANCELLED)."""
        rec = self.record
        rec.started_ns = rec.phase_started_ns = self.clock.now_ns()
        i = 0
        while i < len(self.order):
            phase = self.order[i]
            if rec.phase != phase:
                self._enter(phase)
            result = await self._attempt(phase)
            if result.outcome is Outcome.OK:
                i += 1
                continue
            rec.last_error = f"{phase.value}: {result.reason}"
            log.warning("task %d: %s", rec.task_id, rec.last_error)
            used = rec.retries.get(phase.value, 0)
            if result.outcome is Outcome.FAIL or used >= getattr(self.ctx.cfg.retries, phase.value):
                return self._finish(False, phase)
            rec.retries[phase.value] = used + 1
            if result.next_phase is not None:
                i = ORDER.index(result.next_phase)
            self._on_transition(rec)
        return self._finish(True, None)

    def _finish(self, success: bool, failed_phase: Phase | None) -> RunRecord:
        self.ctx.control.hold()
        rec = self.record
        rec.success = success
        rec.failed_phase = failed_phase
        self._enter(Phase.DONE if success else Phase.FAILED)
        return rec
