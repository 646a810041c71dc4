"""Frame validation's rotation test against numpy's definition (R R^T = I, det R = +1)."""

import numpy as np
import pytest

from drivers.protocol import Intrinsics, RGBDFrame
from service.perception.camera_geometry import frame_problem, is_rotation


def _rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_is_rotation_agrees_with_numpy_on_rotations_reflections_and_shears():
    rng = np.random.default_rng(4)
    for _ in range(200):
        R = _rotation(rng)
        cases = (
            R,
            -R,
            R @ np.diag([1.0, 1.0, -1.0]),
            R * 1.001,
            R + 2e-4 * rng.normal(size=(3, 3)),
        )
        for M in cases:
            want = np.abs(M @ M.T - np.eye(3)).max() <= 1e-4 and np.linalg.det(M) >= 0
            assert is_rotation(M.tolist()) == want


@pytest.mark.parametrize(
    "R, ok",
    [(np.eye(3), True), (np.diag([1.0, -1.0, 1.0]), False), (np.diag([1.0, 1.0, 1.01]), False)],
)
def test_frame_problem_rejects_a_pose_that_is_not_a_rotation(R, ok):
    T = np.eye(4)
    T[:3, :3] = R
    frame = RGBDFrame(
        color=np.zeros((8, 8, 3), np.uint8),
        depth_m=np.ones((8, 8), np.float32),
        intrinsics=Intrinsics(8, 8, 10.0, 10.0, 4.0, 4.0),
        T_world_camera=T,
        stamp_ns=0,
        seq=0,
        frame_id="camera",
    )
    problem = frame_problem(frame)
    assert (problem is None) == ok
    if not ok:
        assert "not orthonormal" in problem
