"""Reachability for the simulator: a small damped-least-squares IK on the arm model.

Used to check that a scenario's grasp region can be reached from above, and by tests and
benchmarks to place the arm (the service has its own planner in ``service/control``).

Iteration (world-aligned error e = [p* - p; log(R* Rᵀ)], J the world Jacobian ``[v; ω]``):

    Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e,   q ← clip(q + Δq, lower, upper)

with λ = 0.05 and the step's norm capped at 0.3 rad; converged when |e_p| < 0.1 mm and
|e_r| < 1 mrad.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from service.kinematics.jaco import HOME_RAD, ArmModel

DAMPING = 0.05
MAX_STEP_RAD = 0.3


def pose_error(T_target: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(6,) world-aligned error [m, rad] from pose T to T_target."""
    e = np.empty(6)
    e[:3] = T_target[:3, 3] - T[:3, 3]
    e[3:] = pin.log3(T_target[:3, :3] @ T[:3, :3].T)
    return e


def solve_ik(
    model: ArmModel, T_world_ee: np.ndarray, q0_rad: np.ndarray | None = None, iters: int = 200
) -> tuple[np.ndarray, bool]:
    """Joint angles [rad] putting ``end_effector`` at ``T_world_ee``, from ``q0_rad`` (default the
    home pose), and whether it converged within the joint limits."""
    q = np.array(HOME_RAD if q0_rad is None else q0_rad, dtype=float)
    for _ in range(iters):
        e = pose_error(T_world_ee, model.forward_kinematics(q))
        if np.linalg.norm(e[:3]) < 1e-4 and np.linalg.norm(e[3:]) < 1e-3:
            return q, True
        J = model.jacobian_world(q)
        dq = J.T @ np.linalg.solve(J @ J.T + DAMPING**2 * np.eye(6), e)
        n = np.linalg.norm(dq)
        if n > MAX_STEP_RAD:
            dq *= MAX_STEP_RAD / n
        q = np.clip(q + dq, model.lower_rad, model.upper_rad)
    return q, False


def grasp_pose(point_m: np.ndarray, tangent_to_tip: np.ndarray) -> np.ndarray:
    """The grasp pose of ARCHITECTURE.md: origin at the point, x = the cable tangent towards the
    tip (made horizontal-ish by removing its part along the approach), z = approach (world down,
    made perpendicular to x), y = z × x."""
    x = np.asarray(tangent_to_tip, dtype=float)
    x = x / np.linalg.norm(x)
    z = np.array([0.0, 0.0, -1.0])
    z = z - (z @ x) * x
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, point_m
    return T
