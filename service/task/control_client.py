"""The task's handle on the control loop: put a goal on `control/goal`, await its end on
`control/status`.

Goals are identified by ``goal_id``; this client numbers them from a random base so that two
task processes (or a restarted one) never reuse each other's ids.
"""

from __future__ import annotations

import asyncio
import logging
import secrets
from typing import Any

from schemas.base import Header
from schemas.messages import ControlGoal, ControlStatus, GoalKind, GoalState
from service.clock import Clock

log = logging.getLogger(__name__)

TERMINAL = (GoalState.DONE, GoalState.FAILED, GoalState.CANCELLED)
ACK_WAIT_S = 0.5  # service time to wait for control's first status on a goal before re-putting
ACK_TRIES = 4


class ControlClient:
    """Send control goals and wait for their terminal status.

    ``run_goal`` returns the terminal :class:`ControlStatus` (done, failed, cancelled), or a
    synthetic failed status when the control loop did not answer in time. Cancelling the
    awaiting coroutine puts a HOLD goal first, so the arm stops.
    """

    def __init__(self, bus: Any, clock: Clock) -> None:
        self._clock = clock
        self._pub = bus.publisher("control/goal", ControlGoal)
        self._status_sub = bus.subscribe("control/status", ControlStatus, maxsize=256)
        self._next_id = secrets.randbelow(1 << 30) + 1
        self._waiters: dict[int, asyncio.Future[ControlStatus]] = {}
        self._acked: dict[int, asyncio.Event] = {}
        self.last_status: ControlStatus | None = None
        self.resends = 0

    async def pump(self) -> None:
        """Dispatch `control/status` to the goals awaiting it; runs until cancelled."""
        async for st in self._status_sub:
            self.last_status = st
            ack = self._acked.get(st.goal_id)
            if ack is not None:
                ack.set()
            fut = self._waiters.get(st.goal_id)
            if fut is not None and not fut.done() and st.state in TERMINAL:
                fut.set_result(st)

    def put(self, kind: GoalKind, **fields: Any) -> int:
        """Put a goal; returns its id. A new goal replaces the running one."""
        goal_id = self._next_id
        self._next_id += 1
        self._last_goal = ControlGoal.of(
            Header(stamp_ns=self._clock.now_ns()), goal_id, kind, **fields
        )
        self._pub.put(self._last_goal)
        return goal_id

    async def _until_acked(self, goal: ControlGoal) -> None:
        """Re-put ``goal`` until control reports on it (Zenoh may drop a sample, e.g. right
        after a link comes up); control keeps a goal id it already runs, so a re-put is safe."""
        ack = self._acked.setdefault(goal.goal_id, asyncio.Event())
        for _ in range(ACK_TRIES):
            try:
                await asyncio.wait_for(ack.wait(), ACK_WAIT_S / self._clock.speed)
                return
            except TimeoutError:
                self.resends += 1
                log.warning(
                    "control did not acknowledge goal %d (%s): sending it again",
                    goal.goal_id,
                    goal.kind.value,
                )
                self._pub.put(goal)

    def hold(self) -> int:
        """Zero velocity now (the gripper keeps its state)."""
        return self.put(GoalKind.HOLD)

    async def run_goal(
        self, kind: GoalKind, timeout_s: float = 30.0, **fields: Any
    ) -> ControlStatus:
        """Put a goal and wait (service time ``timeout_s`` plus a margin) for its end."""
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[ControlStatus] = loop.create_future()
        goal_id = self._next_id
        self._waiters[goal_id] = fut
        acker: asyncio.Task[None] | None = None
        try:
            self.put(kind, timeout_s=timeout_s, **fields)
            acker = asyncio.create_task(self._until_acked(self._last_goal))
            real_timeout = (timeout_s + 2.0) / self._clock.speed
            try:
                return await asyncio.wait_for(asyncio.shield(fut), real_timeout)
            except TimeoutError:
                self.hold()
                return ControlStatus(
                    header=Header(stamp_ns=self._clock.now_ns()),
                    goal_id=goal_id,
                    kind=kind,
                    state=GoalState.FAILED,
                    reason=f"control did not finish the {kind.value} goal within {timeout_s:.1f} s",
                )
        except asyncio.CancelledError:
            self.hold()
            raise
        finally:
            if acker is not None:  # None when the put raised: that error is the one to see
                acker.cancel()
            self._waiters.pop(goal_id, None)
            self._acked.pop(goal_id, None)

    def close(self) -> None:
        for fut in self._waiters.values():
            fut.cancel()
        self._status_sub.close()
