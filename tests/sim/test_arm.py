"""The simulated JACO's firmware rules: stale commands, velocity and position limits, stall."""

import numpy as np
import pytest

from service.kinematics.jaco import HOME_RAD, VELOCITY_LIMITS_RADPS
from sim.arm import KinematicArm

DT = 0.005


def test_stale_command_stops_the_arm_after_two_control_periods():
    arm = KinematicArm()
    arm.command([0.1, 0, 0, 0, 0, 0], stamp_ns=0)
    q0 = arm.q_rad[0]
    t = 0
    for _ in range(10):  # 50 ms of steps, the command never renewed
        arm.step(DT, t)
        t += int(DT * 1e9)
    # applied at t = 0, 5, 10, 15, 20 ms (age <= 20 ms), zero from 25 ms on
    assert arm.q_rad[0] - q0 == pytest.approx(0.1 * 5 * DT, rel=1e-9)
    assert np.all(arm.qdot_radps == 0)
    assert arm.counters.stale_steps == 5


def test_renewed_command_keeps_moving():
    arm = KinematicArm()
    q0 = arm.q_rad.copy()
    for k in range(20):
        arm.command([0, 0, 0, 0.2, 0, 0], stamp_ns=k * 10_000_000) if k % 2 == 0 else None
        arm.step(DT, k * 5_000_000)
    assert arm.q_rad[3] - q0[3] == pytest.approx(0.2 * 20 * DT)


def test_velocity_limit_clamps_and_counts_each_command():
    arm = KinematicArm()
    ask = 2.0 * VELOCITY_LIMITS_RADPS
    arm.command(ask, 0)
    qd = arm.step(DT, 0)
    np.testing.assert_allclose(qd, VELOCITY_LIMITS_RADPS)
    arm.step(DT, 5_000_000)
    arm.command(-ask, 10_000_000)
    arm.command(0.5 * VELOCITY_LIMITS_RADPS, 20_000_000)  # within limits: not counted
    assert arm.counters.velocity_limit_hits == 2
    assert arm.counters.commands == 3


def test_position_limit_stops_the_joint_and_counts_once_per_command():
    arm = KinematicArm()
    upper = arm.model.upper_rad[1]
    q = HOME_RAD.copy()
    q[1] = upper - 0.001
    arm.q_rad = q
    for k in range(3):  # one command, three steps into the limit
        if k == 0:
            arm.command([0, 0.5, 0, 0, 0, 0], 0)
        arm.step(DT, k * 5_000_000)
    assert arm.q_rad[1] == upper
    assert arm.qdot_radps[1] == 0.0
    assert arm.counters.position_limit_hits == 1
    arm.command([0, 0.5, 0, 0, 0, 0], 15_000_000)
    arm.step(DT, 15_000_000)
    assert arm.counters.position_limit_hits == 2
    arm.command([0, -0.5, 0, 0, 0, 0], 20_000_000)  # away from the limit: free
    arm.step(DT, 20_000_000)
    assert arm.q_rad[1] == pytest.approx(upper - 0.5 * DT)
    assert arm.counters.position_limit_hits == 2


def test_stall_direction_removes_motion_into_the_obstacle_only():
    arm = KinematicArm()
    J = arm.model.jacobian_world(arm.q_rad)
    v_cmd = np.array([0.02, -0.03, 0.0])  # sideways and into the wall (-y)
    qd = np.linalg.lstsq(J, np.concatenate([v_cmd, np.zeros(3)]), rcond=None)[0]
    arm.command(qd, 0)
    applied = arm.step(DT, 0, [np.array([0.0, -1.0, 0.0])])
    v = J[:3] @ applied
    assert v[1] == pytest.approx(0.0, abs=1e-9)  # no advance along -y
    assert v[0] > 0.01  # the sideways motion survives
    assert arm.counters.stall_steps == 1
    arm.command(-qd, 5_000_000)  # away from the obstacle: unaffected
    np.testing.assert_allclose(arm.step(DT, 5_000_000, [np.array([0.0, -1.0, 0.0])]), -qd)


def test_bad_commands_are_rejected():
    arm = KinematicArm()
    for bad in ([0.0] * 5, [np.nan, 0, 0, 0, 0, 0], [np.inf] * 6):
        with pytest.raises(ValueError, match="6 finite joint velocities"):
            arm.command(bad, 0)
    assert arm.counters.commands == 0


def test_a_joint_the_stall_drives_into_its_stop_is_not_the_commands_limit_hit():
    # a command that leaves joint 2 still; the stall's projection (least joint-space change)
    # moves joint 2, which sits at its stop: the joint stays at the limit, and the hit is the
    # contact's (stall_limit_steps), not a command passing a limit
    arm = KinematicArm()
    qd = np.array([0.3, 0.0, 0.2, 0.3, 0.0, 0.0])
    for q1, sign in ((arm.model.lower_rad[1], -1.0), (arm.model.upper_rad[1], 1.0)):
        q = arm.q_rad.copy()
        q[1] = q1
        J = arm.model.jacobian_world(q)[:3]
        n = J @ qd / np.linalg.norm(J @ qd)  # the obstacle right ahead of the motion
        a = n @ J
        delta_1 = -a[1] * (a @ qd) / (a @ a)  # what the projection adds to joint 2
        if sign * delta_1 > 1e-3:  # towards the stop it sits at
            break
    else:
        pytest.fail("no limit of joint 2 that the projection drives into")
    arm.q_rad = q
    arm.command(qd, 0)
    arm.step(DT, 0, [n])
    assert arm.q_rad[1] == q[1]
    assert arm.counters.position_limit_hits == 0
    assert arm.counters.stall_limit_steps == 1
    assert arm.counters.stall_steps == 1
    # the same command without the obstacle: joint 2 does not move, nothing is hit
    arm.command(qd, 5_000_000)
    arm.step(DT, 5_000_000)
    assert arm.q_rad[1] == q[1]
    assert arm.counters.position_limit_hits == 0
