"""The task coroutine: answers `task/run` and `task/cancel`, publishes `task/status`.

- `task/run` (TaskRequest -> TaskResult): runs one plug task to its end and replies with the
  verdict. An empty query is refused with an error reply (a command that moves the arm must be
  an explicit request); a payload that does not decode gets an error reply from the bus naming
  the problem; a second request while one runs is refused with an error reply naming the
  running task.
- `task/cancel` (CancelRequest or empty -> TaskStatus): stops the arm (HOLD: zero velocity, the
  gripper holds) and ends the running task CANCELLED.
- `task/status`: at ``status_rate_hz`` (≥ 10 Hz) and at every transition.
- :meth:`fail_running` lets the process end the running task FAILED with a reason when another
  coroutine crashed (the arm is stopped by the process first).
"""

from __future__ import annotations

import asyncio
import logging
import secrets
from typing import Any

from schemas.base import Header
from schemas.messages import (
    CableProfileSelect,
    CancelRequest,
    Phase,
    TaskRequest,
    TaskResult,
    TaskStatus,
)
from service.clock import NS_PER_S, Clock, Rate
from service.task.config import TaskConfig
from service.task.control_client import ControlClient
from service.task.inputs import TaskInputs
from service.task.phases import TaskContext
from service.task.runner import RunRecord, TaskRunner

log = logging.getLogger(__name__)


#: The sockets a request may name: perception estimates one target, the empty socket it sees.
KNOWN_TARGETS = ("target",)


class TaskBusy(RuntimeError):
    """A task/run request arrived while another task runs."""


class TaskNode:
    """The phase state machine behind the Zenoh task interface."""

    def __init__(self, cfg: TaskConfig, bus: Any, clock: Clock) -> None:
        self.cfg = cfg
        self.bus = bus
        self.clock = clock
        self.inputs = TaskInputs(bus, clock, cfg.input_max_age_s)
        self.control = ControlClient(bus, clock)
        self._status_pub = bus.publisher("task/status", TaskStatus)
        self._profile_pub = bus.publisher("model/profile", CableProfileSelect)
        self._record = RunRecord(task_id=0)
        self._running: asyncio.Task[RunRecord] | None = None
        self._next_task_id = secrets.randbelow(1 << 20) + 1
        self._cancel_reason = ""
        self._fail_reason = ""
        self.results: list[TaskResult] = []
        self.last_cancel_ns: int | None = None  # when the last cancel request was received

    @property
    def busy(self) -> bool:
        return self._running is not None and not self._running.done()

    async def run(self) -> None:
        """Serve queries and publish status until cancelled."""
        # declared per run: a restarted node (after a crash) must not leave a second
        # queryable answering on the same key
        served = [
            self.bus.queryable("task/run", TaskRequest, self._on_run),
            self.bus.queryable("task/cancel", CancelRequest, self._on_cancel),
        ]
        pump = asyncio.create_task(self.control.pump(), name="task-control-pump")
        rate = Rate(self.clock, self.cfg.status_rate_hz)
        try:
            while True:
                await rate.tick()
                self._publish_status()
        finally:
            for q in served:
                q.close()
            pump.cancel()
            if self._running is not None:
                self._running.cancel()

    def status(self) -> TaskStatus:
        rec, now = self._record, self.clock.now_ns()
        running = self.busy
        return TaskStatus(
            header=Header(stamp_ns=now),
            task_id=rec.task_id,
            phase=rec.phase,
            running=running,
            elapsed_s=(now - rec.started_ns) / NS_PER_S if running else rec.total_s,
            phase_elapsed_s=(now - rec.phase_started_ns) / NS_PER_S if running else 0.0,
            retries=dict(rec.retries),
            last_error=rec.last_error,
        )

    def _publish_status(self, rec: RunRecord | None = None) -> None:
        self._status_pub.put(self.status())

    async def _on_run(self, request: TaskRequest | None) -> TaskResult:
        if request is None:
            raise ValueError(
                "empty task/run request: a task moves the arm, so it runs only on an explicit "
                "TaskRequest (cable_profile 'power' or 'hdmi', optionally target_socket, "
                "timeout_s, stop_after); `cableplug trigger --cable ...` sends one"
            )
        if request.target_socket not in KNOWN_TARGETS:
            raise ValueError(
                f"unknown target socket {request.target_socket!r}; this service knows "
                f"{', '.join(KNOWN_TARGETS)} (the empty socket perception finds)"
            )
        if self.busy:
            rec = self._record
            raise TaskBusy(
                f"task {rec.task_id} is running (phase {rec.phase.value}); "
                "wait for its result or cancel it with task/cancel"
            )
        return await self.execute(request)

    async def execute(self, request: TaskRequest) -> TaskResult:
        """Run one task to its end (also used in-process by `cableplug run`)."""
        task_id = self._next_task_id
        self._next_task_id += 1
        self._record = RunRecord(task_id=task_id)
        self._cancel_reason = ""
        self._fail_reason = ""
        self._profile_pub.put(
            CableProfileSelect(
                header=Header(stamp_ns=self.clock.now_ns()), profile=request.cable_profile
            )
        )
        ctx = TaskContext(
            cfg=self.cfg, inputs=self.inputs, control=self.control, profile=request.cable_profile
        )
        stop_after = Phase(request.stop_after) if request.stop_after else None
        runner = TaskRunner(ctx, self.clock, self._record, self._publish_status, stop_after)
        self._running = asyncio.create_task(
            self._guarded(runner, request.timeout_s), name=f"task-{task_id}"
        )
        try:
            rec = await asyncio.shield(self._running)
        except asyncio.CancelledError:
            # The asker went away (or the service stops): the task must not go on moving the arm.
            self._running.cancel()
            raise
        result = self._result(rec)
        self.results.append(result)
        return result

    async def _guarded(self, runner: TaskRunner, timeout_s: float) -> RunRecord:
        rec = runner.record
        try:
            async with asyncio.timeout(timeout_s / self.clock.speed):
                return await runner.run()
        except TimeoutError:
            return self._end(
                rec, Phase.FAILED, f"task timed out after {timeout_s:.1f} s in {rec.phase.value}"
            )
        except asyncio.CancelledError:
            if self._fail_reason:
                return self._end(rec, Phase.FAILED, self._fail_reason)
            return self._end(rec, Phase.CANCELLED, self._cancel_reason or "cancelled")
        except Exception as e:  # a bug in a phase: stop, fail with the reason, keep serving
            log.exception("task %d crashed", rec.task_id)
            return self._end(rec, Phase.FAILED, f"internal error in {rec.phase.value}: {e!r}")

    def _end(self, rec: RunRecord, phase: Phase, reason: str) -> RunRecord:
        self.control.hold()
        rec.failed_phase = rec.phase if rec.phase not in (Phase.IDLE, Phase.DONE) else None
        rec.last_error = reason
        rec.success = False
        now = self.clock.now_ns()
        if rec.phase.value not in rec.durations_s and rec.phase not in (Phase.IDLE,):
            rec.durations_s[rec.phase.value] = (now - rec.phase_started_ns) / NS_PER_S
        rec.phase = phase
        rec.total_s = (now - rec.started_ns) / NS_PER_S
        self._publish_status()
        return rec

    def _result(self, rec: RunRecord) -> TaskResult:
        return TaskResult(
            header=Header(stamp_ns=self.clock.now_ns()),
            task_id=rec.task_id,
            success=rec.success,
            final_phase=rec.phase,
            failed_phase=None if rec.success else rec.failed_phase,
            failure_reason="" if rec.success else rec.last_error,
            phase_durations_s=dict(rec.durations_s),
            total_s=rec.total_s,
            retries=dict(rec.retries),
        )

    async def _on_cancel(self, request: CancelRequest | None) -> TaskStatus:
        self.last_cancel_ns = self.clock.now_ns()
        reason = request.reason if request is not None else "cancelled by operator"
        self.control.hold()
        if self.busy:
            self._cancel_reason = reason
            assert self._running is not None
            self._running.cancel()
            try:
                await asyncio.wait_for(asyncio.shield(self._running), 2.0)
            except (TimeoutError, asyncio.CancelledError):
                pass
        return self.status()

    def fail_running(self, reason: str) -> None:
        """End the running task FAILED (another coroutine crashed); the arm is already stopped."""
        if self.busy:
            self._fail_reason = reason
            assert self._running is not None
            self._running.cancel()
