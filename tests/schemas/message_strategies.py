"""Hypothesis strategies of valid messages, built from the models' own field declarations (types
and bounds), and a deep equality that compares arrays by dtype, shape and value."""

from __future__ import annotations

import enum
import math
import types
import typing

import annotated_types as at
import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from pydantic import BaseModel

from schemas.base import ArraySpec, Pose


def unit_quaternions() -> st.SearchStrategy[tuple[float, ...]]:
    comp = st.floats(-1, 1, allow_nan=False)
    q = st.tuples(comp, comp, comp, comp).filter(lambda q: sum(c * c for c in q) > 0.01)
    return q.map(lambda q: tuple(c / math.sqrt(sum(v * v for v in q)) for c in q))


def floats(meta: list) -> st.SearchStrategy[float]:
    lo = hi = None
    excl_lo = excl_hi = False
    for m in meta:
        if isinstance(m, at.Ge):
            lo = m.ge
        elif isinstance(m, at.Gt):
            lo, excl_lo = m.gt, True
        elif isinstance(m, at.Le):
            hi = m.le
        elif isinstance(m, at.Lt):
            hi, excl_hi = m.lt, True
    return st.floats(
        lo, hi, exclude_min=excl_lo, exclude_max=excl_hi, allow_nan=False, allow_infinity=False
    )


def ints(meta: list) -> st.SearchStrategy[int]:
    lo = next((m.ge for m in meta if isinstance(m, at.Ge)), -(2**63))
    return st.integers(lo, 2**63 - 1)


def arrays(spec: ArraySpec, shape: tuple[int, ...] | None = None) -> st.SearchStrategy[np.ndarray]:
    dims = [st.integers(0, 8) if s is None else st.just(s) for s in spec.shape]
    if spec.dtype.kind == "f":
        elems = st.floats(-1e6, 1e6, width=spec.dtype.itemsize * 8, allow_nan=False)
    else:
        info = np.iinfo(spec.dtype)
        elems = st.integers(int(info.min), int(info.max))
    return hnp.arrays(spec.dtype, shape or st.tuples(*dims), elements=elems)


def camera_frames() -> st.SearchStrategy[BaseModel]:
    """CameraFrame: its image arrays must have the intrinsics' size."""
    from schemas.base import Header
    from schemas.messages import CameraFrame, CameraIntrinsics

    def spec_of(name: str) -> ArraySpec:
        f = CameraFrame.model_fields[name]
        found = [m for m in f.metadata if isinstance(m, ArraySpec)]
        for a in typing.get_args(f.annotation):  # Array(...) | None
            found += [m for m in typing.get_args(a)[1:] if isinstance(m, ArraySpec)]
        return found[0]

    def build(w: int, h: int, units: bool) -> st.SearchStrategy[BaseModel]:
        spec = {n: spec_of(n) for n in ("T_world_camera", "color", "depth_m", "depth_units")}
        k = st.builds(
            CameraIntrinsics,
            width=st.just(w),
            height=st.just(h),
            fx=st.floats(1, 1e3),
            fy=st.floats(1, 1e3),
            cx=floats([]),
            cy=floats([]),
        )
        depth = (
            {
                "depth_units": arrays(spec["depth_units"], (h, w)),
                "depth_unit_m": st.floats(1e-5, 1.0),
            }
            if units
            else {"depth_m": arrays(spec["depth_m"], (h, w))}
        )
        return st.builds(
            CameraFrame,
            header=models(Header),
            camera=st.text(min_size=1, max_size=8),
            camera_seq=st.integers(0, 2**63 - 1),
            intrinsics=k,
            T_world_camera=arrays(spec["T_world_camera"]),
            color=arrays(spec["color"], (h, w, 3)),
            **depth,
        )

    sizes = st.tuples(st.integers(1, 6), st.integers(1, 6), st.booleans())
    return sizes.flatmap(lambda whu: build(*whu))


def for_type(tp: typing.Any, meta: list) -> st.SearchStrategy[typing.Any]:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    specs = [m for m in meta if isinstance(m, ArraySpec)]
    if specs:
        return arrays(specs[0])
    if origin is typing.Annotated:
        return for_type(args[0], [*meta, *args[1:]])
    if origin in (typing.Union, types.UnionType):
        return st.one_of(*[for_type(a, meta) for a in args])
    if tp is type(None):
        return st.none()
    if origin is typing.Literal:
        return st.sampled_from(args)
    if origin is tuple:
        return st.tuples(*[for_type(a, meta) for a in args])
    if origin is list:
        return st.lists(for_type(args[0], []), max_size=3)
    if origin is dict:
        return st.dictionaries(st.text(max_size=8), for_type(args[1], []), max_size=3)
    if tp is Pose:
        return st.builds(
            Pose,
            position_m=st.tuples(*[floats([])] * 3),
            quat_xyzw=unit_quaternions(),
        )
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return models(tp)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return st.sampled_from(list(tp))
    if tp is bool:
        return st.booleans()
    if tp is int:
        return ints(meta)
    if tp is float:
        return floats(meta)
    if tp is str:
        return st.text(max_size=20)
    raise NotImplementedError(f"no strategy for {tp!r}")


def models(cls: type[BaseModel]) -> st.SearchStrategy[BaseModel]:
    if cls.__name__ == "CameraFrame":
        return camera_frames()
    fields = {
        name: for_type(f.annotation, list(f.metadata)) for name, f in cls.model_fields.items()
    }
    return st.fixed_dictionaries(fields).map(lambda kw: cls(**kw))


def same(a: typing.Any, b: typing.Any) -> bool:
    """Deep equality with arrays compared by dtype, shape and value."""
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and np.array_equal(a, b)
        )
    if isinstance(a, BaseModel):
        return type(a) is type(b) and all(
            same(getattr(a, k), getattr(b, k)) for k in type(a).model_fields
        )
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list):
        return type(a) is type(b) and len(a) == len(b) and all(map(same, a, b))
    return type(a) is type(b) and a == b
