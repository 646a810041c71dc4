"""Goals as a union of models keyed by kind: each kind has exactly its own fields, on the wire."""

from __future__ import annotations

import msgpack
import pytest
from pydantic import ValidationError

from schemas.base import Header, Pose
from schemas.codec import DecodeError, decode, encode
from schemas.messages import GOALS, ControlGoal, GoalKind, LineGoal

POSE = Pose(position_m=(0.4, 0.0, 0.3), quat_xyzw=(0.0, 0.0, 0.0, 1.0))
FIELDS = {
    GoalKind.HOLD: {},
    GoalKind.MOVE_POSE: {"T_world_ee_target": POSE},
    GoalKind.MOVE_JOINTS: {"joints_rad": (0.0, 1.0, 2.0, 0.5, 0.1, 0.2)},
    GoalKind.LINE: {"direction": (0.0, 1.0, 0.0), "distance_m": 0.05, "stop_on_contact": True},
    GoalKind.ALIGN: {"T_world_pre": POSE, "law": "tip_servo"},
    GoalKind.GRIPPER: {"close": True},
}


def test_every_kind_has_its_model_and_survives_the_wire() -> None:
    assert set(GOALS) == set(GoalKind) == set(FIELDS)
    for kind, fields in FIELDS.items():
        goal = ControlGoal.of(Header(stamp_ns=7), 3, kind, 12.0, **fields)
        assert type(goal.goal) is GOALS[kind] and goal.kind is kind
        back = decode(encode(goal), ControlGoal)
        assert back == goal and type(back.goal) is GOALS[kind]
        assert msgpack.unpackb(encode(goal))["goal"]["kind"] == kind.value


def wire(goal: dict) -> bytes:
    body = msgpack.unpackb(encode(ControlGoal.of(Header(stamp_ns=1), 1, GoalKind.HOLD)))
    body["goal"] = goal
    return msgpack.packb(body)


@pytest.mark.parametrize(
    ("goal", "reason"),
    [
        ({"kind": "line", "direction": [0.0, 1.0, 0.0]}, "distance_m"),  # its field missing
        ({"kind": "move_joints", "joints_rad": [0.0] * 6, "close": True}, "close"),  # foreign
        ({"kind": "fly"}, "fly"),  # no such kind
        ({"direction": [0.0, 1.0, 0.0], "distance_m": 0.1}, "kind"),  # no kind
        ({"kind": "line", "direction": [0.0, 1.0, 0.0], "distance_m": -0.1}, "distance_m"),
    ],
)
def test_a_goal_without_its_fields_or_with_others_is_refused_with_the_reason(
    goal: dict, reason: str
) -> None:
    with pytest.raises(DecodeError, match=reason):
        decode(wire(goal), ControlGoal, "control/goal")


def test_building_a_goal_checks_its_kinds_fields() -> None:
    with pytest.raises(ValidationError, match="distance_m"):
        ControlGoal.of(Header(stamp_ns=1), 1, GoalKind.LINE, direction=(0.0, 1.0, 0.0))
    with pytest.raises(ValidationError, match="T_world_pre"):
        ControlGoal.of(Header(stamp_ns=1), 1, GoalKind.GRIPPER, close=True, T_world_pre=POSE)
    with pytest.raises(ValueError, match="fly"):
        ControlGoal.of(Header(stamp_ns=1), 1, "fly")
    assert LineGoal(direction=(1.0, 0.0, 0.0), distance_m=0.0).speed_mps is None
