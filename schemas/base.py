"""The parts every message is built from: header, pose, numpy array fields, the Message base.

Every message names its schema (``SCHEMA``) and version (``VERSION``); a change of fields changes
the version. Arrays are numpy arrays in Python and travel as dtype + shape + raw bytes (see
``schemas.codec``), never as lists of numbers.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, GetCoreSchemaHandler, field_validator
from pydantic_core import core_schema

WIRE_CONTEXT: dict[str, bool] = {"wire": True}
"""Validation context of :mod:`schemas.codec`: arrays must arrive as arrays of exactly the
field's dtype (no casting, no lists)."""


class ArraySpec:
    """Annotated metadata of a numpy array field: its dtype, its shape (None = any length on that
    axis) and whether NaN/inf are allowed. Validation converts lists and checks everything."""

    def __init__(self, dtype: str, shape: tuple[int | None, ...], finite: bool = True) -> None:
        self.dtype = np.dtype(dtype)
        self.shape = shape
        self.finite = finite

    def validate(self, value: Any, info: core_schema.ValidationInfo | None = None) -> np.ndarray:
        wire = info is not None and info.context is WIRE_CONTEXT
        if isinstance(value, np.ndarray):
            arr = value
            if arr.dtype != self.dtype and wire:
                raise ValueError(f"expected dtype {self.dtype}, got {arr.dtype}")
            if arr.dtype != self.dtype:
                castable = np.can_cast(arr.dtype, self.dtype, "same_kind")
                if arr.dtype.kind not in "fiu" or not castable:
                    raise ValueError(f"expected dtype {self.dtype}, got {arr.dtype}")
                arr = arr.astype(self.dtype)
        elif wire:
            raise ValueError(f"expected an array of {self.dtype}, got {type(value).__name__}")
        else:
            try:
                arr = np.asarray(value, dtype=self.dtype)
            except (TypeError, ValueError) as e:
                raise ValueError(f"expected an array of {self.dtype}: {e}") from None
        if arr.ndim != len(self.shape) or any(
            s is not None and s != n for s, n in zip(self.shape, arr.shape, strict=True)
        ):
            want = "(" + ", ".join("N" if s is None else str(s) for s in self.shape) + ")"
            raise ValueError(f"expected shape {want}, got {tuple(arr.shape)}")
        if self.finite and arr.dtype.kind == "f" and not _all_finite(arr):
            raise ValueError("NaN or inf where only finite values are allowed")
        return arr

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> Any:
        return core_schema.with_info_plain_validator_function(
            self.validate,
            serialization=core_schema.plain_serializer_function_ser_schema(
                _array_to_list, when_used="json"
            ),
        )


def _all_finite(arr: np.ndarray) -> bool:
    """No NaN, no inf. Small arrays in Python (a numpy call costs more than the loop)."""
    if arr.size <= 16:
        return all(map(math.isfinite, arr.ravel().tolist()))
    return bool(np.isfinite(arr).all())


def _array_to_list(arr: np.ndarray) -> Any:
    """JSON mode gives lists; Python mode keeps the array itself (the codec packs its bytes)."""
    return arr.tolist()


def Array(dtype: str, *shape: int | None, finite: bool = True) -> Any:  # noqa: N802
    """A numpy array field type: ``points_m: Array("float32", None, 3)``."""
    return Annotated[np.ndarray, ArraySpec(dtype, tuple(shape), finite)]


class Strict(BaseModel):
    """Base of every schema model: unknown fields are errors, floats must be finite, and a built
    model is immutable (a changed copy: ``model_copy(update=...)``)."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, arbitrary_types_allowed=True, allow_inf_nan=False
    )


class Header(Strict):
    """stamp_ns: service-clock time of the data [ns]; seq: per-publisher counter; frame_id: the
    frame the message's geometry is expressed in (``world`` unless a field says otherwise)."""

    stamp_ns: int = Field(ge=0)
    seq: int = Field(default=0, ge=0)
    frame_id: str = "world"


Vec3 = tuple[float, float, float]


class Pose(Strict):
    """A rigid transform: position [m] and unit quaternion (x, y, z, w)."""

    position_m: Vec3
    quat_xyzw: tuple[float, float, float, float]

    @field_validator("quat_xyzw")
    @classmethod
    def _unit(cls, q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        n = math.hypot(*q)
        if not abs(n - 1.0) < 1e-3:
            raise ValueError(f"quat_xyzw must be a unit quaternion, norm is {n:.6f}")
        if abs(n - 1.0) < 1e-12:
            return q  # already unit: keep it bit for bit (round trips are exact)
        return tuple(c / n for c in q)  # type: ignore[return-value]

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> Pose:
        """From a (4, 4) homogeneous transform."""
        from schemas.geometry import quat_xyzw_from_matrix

        return cls(
            position_m=tuple(float(v) for v in T[:3, 3]),
            quat_xyzw=tuple(float(v) for v in quat_xyzw_from_matrix(T[:3, :3])),
        )

    def matrix(self) -> np.ndarray:
        """The (4, 4) homogeneous transform."""
        from schemas.geometry import matrix_from_quat_xyzw

        T = np.eye(4)
        T[:3, :3] = matrix_from_quat_xyzw(np.asarray(self.quat_xyzw))
        T[:3, 3] = self.position_m
        return T


class Message(Strict):
    """A bus message: schema name and version (class constants, checked on decode) + header."""

    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1

    header: Header
