"""Extrinsics files: both formats, and every way a matrix can be wrong."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from drivers.extrinsics import ExtrinsicsError, load_extrinsics


def rot_z(a: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    T[:3, 3] = [0.1, -0.2, 0.3]
    return T


def write_toml(path: Path, T, parent: str = "world") -> Path:
    rows = ",\n  ".join(str(list(map(float, r))) for r in np.asarray(T, dtype=float))
    path.write_text(f'parent = "{parent}"\nT_parent_camera = [\n  {rows}\n]\n')
    return path


def test_toml_and_json_give_the_same_pose(tmp_path: Path) -> None:
    T = rot_z(0.7)
    a = load_extrinsics(write_toml(tmp_path / "a.toml", T, parent="end_effector"))
    (tmp_path / "b.json").write_text(json.dumps({"T_parent_camera": T.tolist()}))
    b = load_extrinsics(tmp_path / "b.json")
    np.testing.assert_allclose(a.T_parent_camera, T, atol=1e-15)
    np.testing.assert_allclose(b.T_parent_camera, T, atol=1e-15)
    assert (a.parent, b.parent) == ("end_effector", "world")


@pytest.mark.parametrize(
    ("T", "message"),
    [
        (np.eye(3), "expected a 4x4 matrix, got shape"),
        (np.diag([1.0, 1.0, 2.0, 1.0]), "expected a rotation"),
        (np.diag([1.0, -1.0, 1.0, 1.0]), "expected a rotation"),  # a reflection, det −1
        (np.vstack([np.eye(4)[:3], [0.0, 0.0, 1.0, 1.0]]), "expected last row"),
    ],
)
def test_bad_matrices_are_refused_naming_the_file(tmp_path: Path, T, message: str) -> None:
    path = write_toml(tmp_path / "bad.toml", T)
    with pytest.raises(ExtrinsicsError, match=message) as e:
        load_extrinsics(path)
    assert str(path) in str(e.value)


def test_non_finite_matrix_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "nan.json"
    path.write_text('{"T_parent_camera": [[NaN,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}')
    with pytest.raises(ExtrinsicsError, match="finite"):
        load_extrinsics(path)


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("x.yaml", "", "expected a .toml or .json"),
        ("x.toml", "T_parent_camera = [[1, 2]", "not valid TOML"),
        ("x.toml", 'parent = "base"\nT_parent_camera = []', "parent must be one of"),
        ("x.toml", 'parent = "world"', "missing T_parent_camera"),
        ("x.toml", "T = 1", "unknown keys"),
    ],
)
def test_bad_files_are_refused(tmp_path: Path, name: str, text: str, message: str) -> None:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ExtrinsicsError, match=message):
        load_extrinsics(path)


def test_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(ExtrinsicsError, match="nope.toml: cannot read"):
        load_extrinsics(tmp_path / "nope.toml")
