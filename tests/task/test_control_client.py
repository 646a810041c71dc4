"""The task's control client on a real loopback bus: a failing put surfaces its own error."""

from __future__ import annotations

import pytest

from schemas.messages import GoalKind
from service.clock import MonotonicClock
from service.task.control_client import ControlClient


async def test_a_put_that_raises_surfaces_its_own_error(bus):
    client = ControlClient(bus, MonotonicClock())

    def broken_put(goal) -> bool:
        raise RuntimeError("test: the publisher is gone")

    client._pub.put = broken_put
    with pytest.raises(RuntimeError, match="the publisher is gone"):
        await client.run_goal(GoalKind.LINE, direction=(0.0, 1.0, 0.0), distance_m=0.01)
    assert client._waiters == {}  # nothing left waiting for that goal
    client.close()
