"""The codec's compiled fast path against the pydantic path, its truth.

For generated valid messages and for those messages' wire maps mutated at a random place (a field
removed, added, or replaced by a value of another kind, out of bounds, NaN, a wrong array), the
compiled validator may accept only what the pydantic path accepts, and then build the same
message (same values, same types, same fields set). What it refuses goes to the pydantic path,
so ``decode`` always gives the pydantic path's verdict and reason. The dumper's map packs to the
same bytes as ``model_dump``'s.
"""

from __future__ import annotations

import copy
import math
import typing

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from message_strategies import models, same

from schemas import codec
from schemas.base import Header, Message, Pose
from schemas.codec import DecodeError, decode, encode
from schemas.compiled import Reject, validator
from schemas.messages import ALL_MESSAGES, ArmState, CableCloud, ControlGoal, SocketPose

KEY = "cableplug/test/k"

ARRAYS = [
    np.zeros(6),
    np.zeros((0, 3), np.float32),
    np.ones((2, 3), np.float32),
    np.ones((2, 3)),
    np.zeros(5),
    np.zeros(6, np.int64),
    np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0]),
    np.array([[0.0, np.inf, 0.0]], np.float32),
]
ODD = [
    None,
    True,
    False,
    0,
    1,
    -1,
    2**53 + 1,
    2**63,
    -(2**63),
    0.0,
    -0.0,
    1.5,
    -1e300,
    math.nan,
    math.inf,
    -math.inf,
    "",
    "x",
    "grasp",
    "done",
    "power",
    "paper_pd",
    b"x",
    [],
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
    [0.0, 0.0, 0.6, 0.8],
    [0.0, 0.0, 0.0, 2.0],
    [1, 2, 3],
    [1, 2],
    [True, 0.0, 0.0],
    {},
    {"a": 1},
    {"grasp": 2},
    {"grasp": 2.5},
    {b"k": 1.0},
    {"stamp_ns": 5},
    {"stamp_ns": 5, "seq": 1, "frame_id": "cam"},
    {"position_m": [0.0, 0.0, 0.0], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]},
    {"closed": True, "holding": False, "moving": False},
    [{"pixel_uv": [1.0, 2.0], "radius_px": 3.0, "score": 1.0}],
    *ARRAYS,
]
values = st.one_of(
    st.sampled_from(range(len(ODD))).map(lambda i: copy.deepcopy(ODD[i])),
    st.floats(),
    st.integers(-(2**63), 2**64 - 1),  # what msgpack carries
    st.text(max_size=4),
)

# A goal is a union of models keyed by its kind: pydantic's discriminated union validates it
# (the compiler knows no unions of models); a task sends a few dozen goals.
PYDANTIC_ONLY = {ControlGoal}
COMPILED = [c for c in ALL_MESSAGES if c not in PYDANTIC_ONLY]


def wire_body(msg: Message) -> dict[str, typing.Any]:
    """The map a receiver unpacks (arrays decoded, envelope included)."""
    return codec._unpack(encode(msg), KEY)


def places(node: typing.Any, path: tuple = ()) -> list[tuple]:
    """Every path into a wire map (maps' keys, lists' indices) but the envelope's."""
    found = [path]
    if isinstance(node, dict):
        for k, v in node.items():
            if path or k not in ("schema", "version"):
                found += places(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            found += places(v, (*path, i))
    return found


def mutate(body: dict, path: tuple, how: str, value: typing.Any) -> dict:
    """``body`` with one change at ``path``: replaced, removed, or a key added beside it."""
    if not path:
        if how == "add" and isinstance(body, dict):
            body["extra_field"] = value
        return body
    parent = body
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    if how == "del":
        del parent[last]
    elif how == "add" and isinstance(parent, dict):
        parent["extra_field"] = value
    elif how == "add":
        parent.append(value)
    else:
        parent[last] = value
    return body


def verdicts(data: bytes, cls: type[Message]) -> tuple[typing.Any, typing.Any]:
    """(fast result or Reject, pydantic result or DecodeError) on two fresh unpackings."""
    results = []
    for use_fast in (True, False):
        body = codec._unpack(data, KEY)
        body.pop("schema", None)
        body.pop("version", None)
        try:
            if use_fast:
                results.append(validator(cls)(body))
            else:
                results.append(codec._validate_slow(body, cls, KEY))
        except (Reject, DecodeError) as e:
            results.append(e)
    return results[0], results[1]


def agree(fast: typing.Any, slow: typing.Any) -> None:
    """The fast path accepts only what pydantic accepts, as pydantic builds it."""
    if isinstance(fast, Reject):
        return
    assert not isinstance(slow, DecodeError), f"fast path accepted what pydantic refuses: {slow}"
    assert same(fast, slow)
    assert_same_build(fast, slow)
    assert encode(fast) == encode(slow)


def assert_same_build(a: typing.Any, b: typing.Any) -> None:
    """The same fields set and the same value types, all the way down."""
    assert type(a) is type(b)
    assert a.model_fields_set == b.model_fields_set
    for name in type(a).model_fields:
        x, y = getattr(a, name), getattr(b, name)
        assert type(x) is type(y), name
        if hasattr(x, "model_fields_set"):
            assert_same_build(x, y)
        elif isinstance(x, list | tuple):
            for u, v in zip(x, y, strict=True):
                assert type(u) is type(v), name
                if hasattr(u, "model_fields_set"):
                    assert_same_build(u, v)
        elif isinstance(x, dict):
            assert [type(v) for v in x.values()] == [type(v) for v in y.values()], name


@pytest.mark.parametrize("cls", ALL_MESSAGES, ids=lambda c: c.__name__)
def test_every_message_but_the_goal_is_compiled(cls: type[Message]) -> None:
    assert (validator(cls) is None) == (cls in PYDANTIC_ONLY)


@pytest.mark.parametrize("cls", COMPILED, ids=lambda c: c.__name__)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_valid_messages_take_the_fast_path_to_the_same_message(
    cls: type[Message], data: st.DataObject
) -> None:
    msg = data.draw(models(cls))
    fast, slow = verdicts(encode(msg), cls)
    assert not isinstance(fast, Reject), "the fast path refused a valid message"
    agree(fast, slow)
    assert same(fast, msg)


@pytest.mark.parametrize("cls", COMPILED, ids=lambda c: c.__name__)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_payloads_get_the_pydantic_verdict(cls: type[Message], data: st.DataObject) -> None:
    body = wire_body(data.draw(models(cls)))
    for _ in range(data.draw(st.integers(1, 2))):
        path = data.draw(st.sampled_from(places(body)))
        how = data.draw(st.sampled_from(["set", "set", "set", "del", "add"]))
        body = mutate(body, path, how, data.draw(values))
    wire = msgpack.packb(body, default=codec._default, use_bin_type=True)
    fast, slow = verdicts(wire, cls)
    agree(fast, slow)
    # and decode() as a whole gives pydantic's verdict, with its reason
    try:
        got = decode(wire, cls, KEY)
    except DecodeError as e:
        assert isinstance(slow, DecodeError), e
        assert e.reason == slow.reason
    else:
        assert not isinstance(slow, DecodeError)
        assert same(got, slow)


def test_a_nan_anywhere_in_a_large_array_is_refused() -> None:
    """The large-array check sums x * 0: a NaN or inf at any position must spoil it."""
    for bad in (np.nan, np.inf, -np.inf):
        for n in (17, 1000, 20_000):
            for i in sorted({0, 1, n // 2, n - 2, n - 1}):
                pts = np.zeros((n, 3), np.float32)
                pts[i, i % 3] = bad
                msg = CableCloud.model_construct(
                    header=Header(stamp_ns=1), found=True, points_m=pts
                )
                with pytest.raises(DecodeError, match="NaN or inf"):
                    decode(encode(msg), CableCloud, KEY)


def test_huge_finite_values_are_accepted() -> None:
    """Finite values whose sum overflows are still finite: checked element by element."""
    pts = np.full((100, 3), np.finfo(np.float32).max, np.float32)
    msg = CableCloud(header=Header(stamp_ns=1), found=True, points_m=pts)
    assert np.array_equal(decode(encode(msg), CableCloud, KEY).points_m, pts)
    q = np.full(6, np.finfo(np.float64).max)
    state = ArmState(
        header=Header(stamp_ns=1),
        position_rad=q,
        velocity_radps=q,
        command_radps=q,
        T_world_ee=Pose(position_m=(0.0, 0.0, 0.0), quat_xyzw=(0.0, 0.0, 0.0, 1.0)),
        gripper={"closed": False, "holding": False, "moving": False},
    )
    assert np.array_equal(decode(encode(state), ArmState, KEY).position_rad, q)


def test_a_quaternion_off_unit_is_normalised_as_pydantic_does() -> None:
    body = wire_body(SocketPose(header=Header(stamp_ns=0), found=True))
    body["pose"] = {"position_m": [0.0, 0.0, 0.0], "quat_xyzw": [0.0, 0.0, 0.0, 1.0005]}
    fast, slow = verdicts(msgpack.packb(body), SocketPose)
    assert not isinstance(fast, Reject)
    agree(fast, slow)
    assert fast.pose.quat_xyzw == pytest.approx((0.0, 0.0, 0.0, 1.0))


def test_defaults_from_factories_are_fresh_per_message() -> None:
    wire = encode(SocketPose(header=Header(stamp_ns=0), found=False))
    a, b = decode(wire, SocketPose, KEY), decode(wire, SocketPose, KEY)
    a.candidates.append("x")  # type: ignore[arg-type]
    assert b.candidates == []


@pytest.mark.parametrize("cls", COMPILED, ids=lambda c: c.__name__)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_dumper_packs_to_the_bytes_of_model_dump(
    cls: type[Message], data: st.DataObject
) -> None:
    msg = data.draw(models(cls))
    want = {"schema": cls.SCHEMA, "version": cls.VERSION, **msg.model_dump(mode="python")}
    packed = msgpack.packb(want, default=codec._default, use_bin_type=True, datetime=False)
    assert encode(msg) == packed


SMALL_ARRAYS = [
    np.linspace(0.1, 0.6, 6),  # valid
    np.full(6, np.finfo(np.float64).max),  # valid: its sum overflows, its values are finite
    np.zeros(6, np.float32),
    np.zeros(6, np.int64),
    np.zeros(6, ">f8"),  # valid: encoded little-endian
    np.zeros(5),
    np.zeros(7),
    np.zeros((6, 1)),
    np.zeros((2, 3)),
    np.zeros(0),
    *[np.where(np.arange(6) == i, bad, 0.0) for i in (0, 5) for bad in (np.nan, np.inf, -np.inf)],
    [0.0] * 6,
    0.0,
]


@pytest.mark.parametrize("field", ["position_rad", "velocity_radps", "command_radps"])
def test_a_joint_vector_checked_inline_gets_the_pydantic_verdict(field: str) -> None:
    state = ArmState(
        header=Header(stamp_ns=1),
        position_rad=np.zeros(6),
        velocity_radps=np.zeros(6),
        command_radps=np.zeros(6),
        T_world_ee=Pose(position_m=(0.0, 0.0, 0.0), quat_xyzw=(0.0, 0.0, 0.0, 1.0)),
        gripper={"closed": False, "holding": False, "moving": False},
    )
    accepted = 0
    for value in SMALL_ARRAYS:
        body = wire_body(state)
        body[field] = value
        wire = msgpack.packb(body, default=codec._default, use_bin_type=True)
        fast, slow = verdicts(wire, ArmState)
        agree(fast, slow)
        if isinstance(slow, DecodeError):
            with pytest.raises(DecodeError) as err:
                decode(wire, ArmState, KEY)
            assert err.value.reason == slow.reason
        elif not isinstance(fast, Reject):
            accepted += 1
            assert np.array_equal(getattr(fast, field), value)
    assert accepted == 3  # the three valid vectors took the fast path
