"""The msgpack codec: round trips of generated messages, and every kind of bad payload.

Messages are generated from the models' own field declarations (types and bounds), so a field
added later is covered without touching this file. The truth of a round trip is the message that
was encoded; the truth of a bad payload is that DecodeError (and nothing else) names key+reason.
"""

from __future__ import annotations

import math
import typing

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from message_strategies import models, same

from schemas.base import Header, Message
from schemas.codec import NDARRAY_EXT, DecodeError, decode, decode_any, encode, encode_dict, pack
from schemas.messages import ALL_MESSAGES, CableCloud, TaskRequest, TaskStatus

KEY = "cableplug/test/k"


@pytest.mark.parametrize("cls", ALL_MESSAGES, ids=lambda c: c.__name__)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_round_trip_of_every_message(cls: type[Message], data: st.DataObject) -> None:
    msg = data.draw(models(cls))
    wire = encode(msg)
    assert same(decode(wire, cls, KEY), msg)
    assert same(decode_any(wire, KEY), msg)


def cloud(n: int = 5) -> CableCloud:
    pts = np.arange(3 * n, dtype=np.float32).reshape(n, 3)
    return CableCloud(header=Header(stamp_ns=7), found=True, points_m=pts)


def body_of(msg: Message) -> dict:
    """The wire map of a valid message, for tampering (arrays stay ExtType)."""
    return msgpack.unpackb(encode(msg), raw=False)


def ext(dtype: str, shape: tuple[int, ...], raw: bytes) -> msgpack.ExtType:
    head = bytes([len(dtype)]) + dtype.encode() + bytes([len(shape)])
    head += b"".join(n.to_bytes(8, "little") for n in shape)
    return msgpack.ExtType(NDARRAY_EXT, head + raw)


def rejects(data: bytes, fragment: str, schema: type[Message] = CableCloud) -> None:
    with pytest.raises(DecodeError) as err:
        decode(data, schema, KEY)
    assert err.value.key == KEY
    assert fragment in err.value.reason, err.value.reason
    assert str(err.value).startswith(KEY)


def tampered(**changes: typing.Any) -> bytes:
    body = body_of(cloud())
    for k, v in changes.items():
        if v is ...:
            del body[k]
        else:
            body[k] = v
    return msgpack.packb(body, use_bin_type=True)


def test_every_truncation_is_a_decode_error() -> None:
    wire = encode(cloud(3))
    for n in range(len(wire)):
        with pytest.raises(DecodeError):
            decode(wire[:n], CableCloud, KEY)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=64))
def test_arbitrary_bytes_give_only_decode_errors(data: bytes) -> None:
    try:
        decode_any(data, KEY)
    except DecodeError as e:
        assert e.key == KEY and e.reason


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        (b"\xc1", "not a msgpack message"),
        (msgpack.packb([1, 2]), "expected a msgpack map, got list"),
        (encode(cloud()) + b"\x00", "trailing bytes"),
        (tampered(schema="cableplug.ArmState"), "expected schema 'cableplug.CableCloud'"),
        (
            tampered(version=CableCloud.VERSION + 1),
            f"version {CableCloud.VERSION}, got {CableCloud.VERSION + 1}",
        ),
        (
            tampered(version=str(CableCloud.VERSION)),
            f"version {CableCloud.VERSION}, got '{CableCloud.VERSION}'",
        ),
        (tampered(version=...), f"version {CableCloud.VERSION}, got None"),
        (tampered(extra_field=1), "extra_field: Extra inputs are not permitted"),
        (tampered(found=...), "found: Field required"),
        (tampered(header=...), "header: Field required"),
        (tampered(header={"stamp_ns": -1}), "header.stamp_ns: Input should be greater"),
        (tampered(found={"a": 1}), "found: expected a bool, got dict"),
        (tampered(found="yes"), "found: expected a bool, got str"),
        (tampered(found=1), "found: expected a bool, got int"),
        (tampered(box_score="high"), "box_score: expected a number, got str"),
        (tampered(box_score="1.5"), "box_score: expected a number, got str"),
        (tampered(box_score=True), "box_score: expected a number, got bool"),
        (tampered(header={"stamp_ns": True}), "header.stamp_ns: expected an integer, got bool"),
        (tampered(header={"stamp_ns": 1.0}), "header.stamp_ns: expected an integer, got float"),
        (tampered(header=[1, 2]), "header: expected a map, got list"),
        (tampered(reason=b"bytes"), "reason: expected a string, got bytes"),
        (tampered(center_m=[0.0, "1", 0.0]), "center_m.1: expected a number, got str"),
        (tampered(center_m=7.0), "center_m: expected an array, got float"),
        (
            tampered(center_m=[0.0, ext("<f8", (2,), bytes(16)), 0.0]),
            "center_m.1: expected a number, got ndarray",
        ),
        (tampered(box_uv=[1, 2, 3, 4, 5]), "box_uv: Tuple should have at most 4 items"),
        (tampered(box_score=float("nan")), "box_score: Input should be a finite number"),
        (tampered(center_m=[0.0, math.inf, 0.0]), "center_m.1: Input should be a finite"),
        (tampered(points_m=[[0.0, 0.0, 0.0]]), "expected an array of float32, got list"),
        (tampered(points_m=ext("<f8", (1, 3), bytes(24))), "expected dtype float32, got float64"),
        (tampered(points_m=ext("<f4", (2, 2), bytes(16))), "expected shape (N, 3), got (2, 2)"),
        (tampered(points_m=ext("<f4", (2, 3), bytes(20))), "needs 24 bytes, got 20"),
        (tampered(points_m=ext("<f4", (2**40, 3), bytes(24))), "needs 13194139533312 bytes"),
        (tampered(points_m=ext("|O", (1, 3), bytes(24))), "dtype '|O' is not one of"),
        (tampered(points_m=ext(">f4", (1, 3), bytes(12))), "dtype '>f4' is not one of"),
        (tampered(points_m=ext("<f4", (1,) * 9, bytes(4))), "at most 8 allowed"),
        (tampered(points_m=msgpack.ExtType(NDARRAY_EXT, b"\x03<f")), "truncated array header"),
        (tampered(points_m=msgpack.ExtType(7, b"")), "unknown msgpack extension type 7"),
        (
            tampered(points_m=ext("<f4", (1, 3), np.array([0, np.nan, 0], "<f4").tobytes())),
            "NaN or inf",
        ),
    ],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_bad_payloads_name_key_and_reason(data: bytes, fragment: str) -> None:
    rejects(data, fragment)


def test_decoded_arrays_are_writable_copies() -> None:
    got = decode(encode(cloud()), CableCloud, KEY)
    got.points_m[0, 0] = 42.0
    assert got.points_m.flags.writeable and got.points_m.dtype == np.float32


def test_decode_any_needs_a_known_schema() -> None:
    with pytest.raises(DecodeError, match="unknown schema 'cableplug.Nope'"):
        decode_any(tampered(schema="cableplug.Nope"), KEY)


def test_decode_error_is_a_value_error_and_defaults_to_no_key() -> None:
    with pytest.raises(ValueError, match="<no key>: expected schema"):
        decode(encode(TaskRequest(header=Header(stamp_ns=0), cable_profile="power")), TaskStatus)


def test_encode_rejects_what_is_not_a_message() -> None:
    with pytest.raises(TypeError, match="expected a schemas Message"):
        encode({"schema": "x"})  # type: ignore[arg-type]


def test_wire_layout_is_the_documented_one() -> None:
    pts = np.array([[1.5, -2.0, 3.25], [0.0, 1e-3, 7.0]], dtype=np.float32)
    msg = CableCloud(header=Header(stamp_ns=9, frame_id="world"), found=True, points_m=pts)
    raw = msgpack.unpackb(encode(msg), raw=False)
    assert raw["schema"] == "cableplug.CableCloud" and raw["version"] == CableCloud.VERSION
    assert raw["header"] == {"stamp_ns": 9, "seq": 0, "frame_id": "world"}
    ext_ = raw["points_m"]
    assert isinstance(ext_, msgpack.ExtType) and ext_.code == NDARRAY_EXT
    data = ext_.data
    assert data[0] == 3 and data[1:4] == b"<f4" and data[4] == 2
    assert int.from_bytes(data[5:13], "little") == 2 and int.from_bytes(data[13:21], "little") == 3
    assert data[21:] == pts.astype("<f4").tobytes()


def test_numpy_scalars_and_big_endian_arrays_encode() -> None:
    pts = np.arange(6, dtype=">f4").reshape(2, 3)
    msg = CableCloud(
        header=Header(stamp_ns=np.int64(5)),
        found=np.bool_(True),
        points_m=pts.astype(np.float32),
        box_score=np.float32(0.5),
    )
    got = decode(encode(msg), CableCloud, KEY)
    assert got.header.stamp_ns == 5 and got.found is True and got.box_score == 0.5
    assert np.array_equal(got.points_m, pts)


@pytest.mark.parametrize("cls", ALL_MESSAGES, ids=lambda c: c.__name__)
def test_no_field_shadows_the_envelope(cls: type[Message]) -> None:
    assert not {"schema", "version"} & set(cls.model_fields)
    assert cls.SCHEMA.startswith("cableplug.") and cls.VERSION >= 1


def test_schema_names_are_unique() -> None:
    names = [cls.SCHEMA for cls in ALL_MESSAGES]
    assert len(set(names)) == len(names)


def test_wrong_kinds_inside_nested_models_lists_and_enums() -> None:
    from schemas.messages import SocketPose, TaskResult

    body = body_of(TaskStatus(header=Header(stamp_ns=0), task_id=1, phase="grasp", running=True))
    body["phase"] = 3
    rejects(msgpack.packb(body), "phase: expected a string, got int", TaskStatus)
    body["phase"] = "flying"
    rejects(msgpack.packb(body), "phase: Input should be 'idle'", TaskStatus)

    pose = {"position_m": [0.0, 0.0, 0.0], "quat_xyzw": [0.0, 0.0, "0", 1.0]}
    body = body_of(SocketPose(header=Header(stamp_ns=0), found=False))
    body["pose"] = pose
    rejects(msgpack.packb(body), "pose.quat_xyzw.2: expected a number, got str", SocketPose)
    body["pose"] = None
    body["candidates"] = [{"pixel_uv": [1.0, 2.0], "radius_px": "3", "score": 1.0}]
    rejects(msgpack.packb(body), "candidates.0.radius_px: expected a number", SocketPose)

    body = body_of(
        TaskResult(header=Header(stamp_ns=0), task_id=1, success=True, final_phase="done")
    )
    body["retries"] = {"grasp": "2"}
    rejects(msgpack.packb(body), "retries.grasp: expected an integer, got str", TaskResult)


def test_a_failed_encode_leaves_nothing_behind_for_the_next() -> None:
    good = encode(cloud())
    # model_copy does not validate: a message no constructor would build
    bad = cloud().model_copy(update={"points_m": np.array([[object(), 1, 2]], dtype=object)})
    with pytest.raises(TypeError, match="cannot encode an array of dtype object"):
        encode(bad)
    assert encode(cloud()) == good


@pytest.mark.parametrize("n", [1, 5461, 5462, 20_000])  # 5462 points: the first spliced size
def test_large_arrays_are_packed_exactly_as_msgpack_packs_them(n: int) -> None:
    msg = cloud(n)
    body = msgpack.unpackb(encode(msg), raw=False)  # the ext as msgpack reads it back
    assert body["points_m"] == ext("<f4", (n, 3), msg.points_m.tobytes())
    assert encode(msg) == msgpack.packb(body, use_bin_type=True)


def test_a_large_array_below_the_top_level_is_packed_by_msgpack() -> None:
    msg = cloud(20_000)
    body = encode_dict(msg)
    body["nested"] = {"points": body["points_m"]}  # not at the top: no splice
    want = msgpack.unpackb(encode(msg), raw=False)
    want["nested"] = {"points": want["points_m"]}
    assert pack(body) == msgpack.packb(want, use_bin_type=True)


def test_decode_any_without_copies_gives_read_only_views_of_the_same_values() -> None:
    msg = cloud(20_000)
    wire = encode(msg)
    view = decode_any(wire, KEY, copy=False)
    assert np.array_equal(view.points_m, msg.points_m) and not view.points_m.flags.writeable
    assert same(view, decode_any(wire, KEY))
    with pytest.raises(DecodeError, match="needs 240000 bytes"):
        decode_any(tampered(points_m=ext("<f4", (20_000, 3), b"\0" * 12)), KEY, copy=False)


def test_a_large_payload_decoded_without_copies_shares_its_bytes() -> None:
    msg = cloud(40_000)
    wire = encode(msg)
    view = decode_any(wire, KEY, copy=False)
    assert np.shares_memory(view.points_m, np.frombuffer(wire, np.uint8))
    assert not view.points_m.flags.writeable
    assert same(view, decode_any(wire, KEY))


def _bodies_equal(a: typing.Any, b: typing.Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and np.array_equal(a, b, equal_nan=True)
        )
    if isinstance(a, dict):
        return (
            isinstance(b, dict) and list(a) == list(b) and all(_bodies_equal(a[k], b[k]) for k in a)
        )
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_bodies_equal, a, b))
    return type(a) is type(b) and (a == b or (a != a and b != b))


_BIG_WIRE = encode(cloud(12_000))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(st.integers(0, 300), st.integers(0, 255)), min_size=1, max_size=3),
    st.sampled_from(["replace", "truncate", "append"]),
)
def test_the_walk_of_a_large_payload_agrees_with_msgpack(edits: list, how: str) -> None:
    """Whatever the walk of a large payload (decode without copies) accepts, msgpack reads the
    same; what it refuses goes to msgpack's own verdict (tested above)."""
    from schemas import codec

    wire = bytearray(_BIG_WIRE)
    for pos, value in edits:
        if how == "replace":
            wire[pos] = value
        elif how == "truncate":
            del wire[len(wire) - 1 - pos :]
        else:
            wire += bytes([value])
    data = bytes(wire)
    walked = codec._unpack_views(data)
    try:
        want = msgpack.unpackb(
            data, ext_hook=codec._unpack_array_view, raw=False, strict_map_key=True
        )
    except Exception:
        want = None
    if walked is not None:
        assert want is not None and _bodies_equal(walked, want)
    assert codec._unpack_views(_BIG_WIRE) is not None  # the valid payload is walked
