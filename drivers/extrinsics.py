"""Camera extrinsics files: where a hardware camera's optical frame sits.

A small TOML (``.toml``) or JSON (``.json``) file with two keys::

    # Pose of the camera's optical frame (x right, y down, z forward; the OpenCV convention)
    # in `parent`. Row-major 4x4 homogeneous matrix, metres.
    parent = "world"          # "world" (a fixed camera, e.g. the head camera)
                              # or "end_effector" (a camera on the wrist; moves with the arm)
    T_parent_camera = [
      [1.0, 0.0, 0.0, 0.40],
      [0.0, 0.0, 1.0, -0.60],
      [0.0, -1.0, 0.0, 0.80],
      [0.0, 0.0, 0.0, 1.0],
    ]

The matrix is validated: shape 4x4, finite, a proper rotation (orthonormal within 1e-4,
determinant +1) and a last row of [0, 0, 0, 1]. Any fault raises :class:`ExtrinsicsError` naming
the file and what was expected.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

PARENTS = ("world", "end_effector")
ORTHONORMAL_TOL = 1e-4


class ExtrinsicsError(ValueError):
    """An extrinsics file that cannot be used: which file and what is wrong."""


@dataclass(frozen=True)
class Extrinsics:
    """``T_parent_camera`` (4, 4) and the frame it is relative to."""

    parent: Literal["world", "end_effector"]
    T_parent_camera: np.ndarray
    path: Path


def _read(path: Path) -> dict:
    try:
        text = path.read_text()
    except OSError as e:
        raise ExtrinsicsError(f"{path}: cannot read extrinsics file: {e.strerror}") from None
    try:
        if path.suffix == ".json":
            return json.loads(text)
        if path.suffix == ".toml":
            return tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise ExtrinsicsError(f"{path}: not valid {path.suffix[1:].upper()}: {e}") from None
    raise ExtrinsicsError(f"{path}: expected a .toml or .json extrinsics file, got {path.suffix!r}")


def validate_transform(T: object, where: str) -> np.ndarray:
    """``T`` as a float (4, 4) rigid transform, or ExtrinsicsError saying what is wrong."""
    try:
        M = np.asarray(T, dtype=float)
    except (TypeError, ValueError):
        raise ExtrinsicsError(f"{where}: expected a 4x4 matrix of numbers, got {T!r}") from None
    if M.shape != (4, 4):
        raise ExtrinsicsError(f"{where}: expected a 4x4 matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ExtrinsicsError(f"{where}: expected finite numbers, got {M.tolist()}")
    if not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0]):
        raise ExtrinsicsError(f"{where}: expected last row [0, 0, 0, 1], got {M[3].tolist()}")
    R = M[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > ORTHONORMAL_TOL or np.linalg.det(R) < 0:
        raise ExtrinsicsError(
            f"{where}: expected a rotation (orthonormal within {ORTHONORMAL_TOL}, det +1), got "
            f"|RᵀR − I|max = {err:.3g}, det = {np.linalg.det(R):.4f}"
        )
    return M


def load_extrinsics(path: str | Path) -> Extrinsics:
    """Read and validate an extrinsics file (format in the module docstring)."""
    path = Path(path)
    data = _read(path)
    if not isinstance(data, dict):
        raise ExtrinsicsError(f"{path}: expected a table with parent and T_parent_camera")
    unknown = set(data) - {"parent", "T_parent_camera"}
    if unknown:
        raise ExtrinsicsError(
            f"{path}: unknown keys {sorted(unknown)}; expected parent and T_parent_camera"
        )
    parent = data.get("parent", "world")
    if parent not in PARENTS:
        raise ExtrinsicsError(f"{path}: parent must be one of {PARENTS}, got {parent!r}")
    if "T_parent_camera" not in data:
        raise ExtrinsicsError(f"{path}: missing T_parent_camera (a 4x4 row-major matrix)")
    T = validate_transform(data["T_parent_camera"], f"{path}: T_parent_camera")
    return Extrinsics(parent=parent, T_parent_camera=T, path=path)
