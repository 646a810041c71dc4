"""Configuration of service/control (the `[control]` section and its subsections).

TOML layout::

    [control]             rate_hz, input_deadline_s, status_rate_hz
    [control.align]       the pose-alignment servo (paper III-E): law, gains, limits, thresholds
    [control.diff_ik]     twist -> joint velocities: damping, joint-limit rule
    [control.ik]          pose IK: seeds, iterations, tolerance
    [control.trajectory]  Ruckig joint trajectories: velocity/acceleration/jerk limits, tracking
    [control.line]        straight Cartesian lines: speeds, tracking gains, contact detection
    [control.gripper]     gripper goals

Every gain, limit and threshold of the paper has the paper's value as its default.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from service.config_base import Section


class AlignConfig(Section):
    """`[control.align]`: the pose-alignment servo (paper III-E, Algorithm 1).

    ``law``: ``paper_pd`` (eqs. 5–8 as written: Euler-angle deltas in the end-effector frame, PD
    on the end effector) or ``tip_servo`` (servo the ``cable_tip`` frame itself, mapped to the end
    effector through the lever arm T_ee_ct). The goal's ``law`` field overrides it.
    ``kp`` / ``kd``: the paper's PD gains (2.0, 0.2). ``execution_time_s``: Δt of eqs. 6 and 7;
    the paper leaves it unstated, 1 s makes ẋ = Kp·Δ (the velocity that closes Δ in Δt).
    ``derivative_filter_s``: time constant of the first-order filter on ė.
    ``max_linear_mps`` / ``max_angular_radps``: the Cartesian limits (1.5 m/s, 0.6 rad/s); the
    whole twist is scaled when either is exceeded. ``position_tolerance_m`` /
    ``rotation_tolerance_rad``: ε1, ε2 on the deviations of T_pre_ct (0.01 m, 0.02 rad).
    ``tip_kp_linear`` / ``tip_kp_angular`` / ``tip_kd``: the gains of ``tip_servo``.
    ``settle_periods``: consecutive periods within tolerance before done. 1 is the paper's rule
    (stop at the first sample inside); the default 5 keeps servoing a little while inside, so
    one noisy model frame cannot end the loop. ``tip_filter_s``: the low-pass on T_ee_ct across
    model frames (see ``AlignMotion._smooth``); with 0.5 s the HDMI cable's tip direction, whose
    frame-to-frame noise (~2°) exceeds the paper's 0.02 rad threshold, settles inside it.
    ``model_deadline_s``: the oldest cable model (by its cloud stamp) the servo still acts on.
    The servo pairs each model with the end effector's pose at the cloud's stamp, so a late
    model does not bias the command; what ages is only the tip's pose in the hand, which
    changes only as the held cable bends. The camera-to-model latency alone is ~0.1 s (30 Hz
    frames, perception, fit), so the loop's 0.1 s arm-state deadline would leave the servo
    commanding zero most of the time (a stop-and-go crawl); 0.3 s tolerates a dropped frame
    or two and still stops the arm when the model stream stops.
    """

    law: Literal["paper_pd", "tip_servo"] = "tip_servo"
    kp: float = Field(default=2.0, ge=0.0)
    kd: float = Field(default=0.2, ge=0.0)
    execution_time_s: float = Field(default=1.0, gt=0.0)
    derivative_filter_s: float = Field(default=0.05, ge=0.0)
    max_linear_mps: float = Field(default=1.5, gt=0.0)
    max_angular_radps: float = Field(default=0.6, gt=0.0)
    position_tolerance_m: float = Field(default=0.01, gt=0.0)
    rotation_tolerance_rad: float = Field(default=0.02, gt=0.0)
    tip_kp_linear: float = Field(default=3.0, ge=0.0)
    tip_kp_angular: float = Field(default=3.0, ge=0.0)
    tip_kd: float = Field(default=0.0, ge=0.0)
    settle_periods: int = Field(default=5, ge=1)
    #: Time constant [s] of the low-pass on the tip's pose in the hand (T_ee_ct) across model
    #: frames; 0 uses each frame as it comes (the paper).
    tip_filter_s: float = Field(default=0.5, ge=0.0, le=2.0)
    model_deadline_s: float = Field(default=0.3, gt=0.0, le=1.0)


class DiffIkConfig(Section):
    """`[control.diff_ik]`: q̇ = J⁻¹ẋ with damped least squares and limits.

    Damping λ² = 0 while the smallest singular value σ of J is ≥ ``sigma_threshold``, else
    λ² = ``max_damping``² (1 − (σ/σ₀)²). Joint position limits: a joint within
    ``limit_margin_rad`` of the model's limit gets no velocity towards it, and approaching the
    limit its speed towards it is at most (distance − margin) / max(period, ``limit_horizon_s``),
    so no command crosses a limit within the next period. ``velocity_scale``: fraction of the
    JACO's joint velocity limits the loop may command (the whole vector is scaled).
    """

    sigma_threshold: float = Field(default=0.04, gt=0.0)
    max_damping: float = Field(default=0.05, ge=0.0)
    limit_margin_rad: float = Field(default=0.02, ge=0.0)
    limit_horizon_s: float = Field(default=0.1, ge=0.0)
    velocity_scale: float = Field(default=0.95, gt=0.0, le=1.0)


class IkConfig(Section):
    """`[control.ik]`: pose IK (damped least squares on the SE(3) log error, joint clamping).

    Seeds: the current joints, HOME, then ``random_seeds`` seeded random configurations. A
    planned move descends from every seed and takes the solution reached soonest
    (``service.control.planned.fastest_solution``): 12 random seeds find the JACO's other wrist
    branches (e.g. a pre-grasp 3.8 s away instead of 4.5 s) in ~30 ms of planning.
    Success when the position residual < ``position_tolerance_m`` and the rotation residual <
    ``rotation_tolerance_rad``; otherwise the IK reports failure with the best residual.
    """

    max_iterations: int = Field(default=150, ge=1)
    damping: float = Field(default=1e-3, ge=0.0)
    step_max: float = Field(default=0.5, gt=0.0)
    random_seeds: int = Field(default=12, ge=0)
    #: A planned move prefers solutions with every joint at least this far inside its limits
    #: [rad]: the lines and the alignment after it (descent, pull, ~25 cm of alignment) move
    #: single joints by up to ~0.4 rad.
    headroom_rad: float = Field(default=0.5, ge=0.0)
    seed: int = 0
    position_tolerance_m: float = Field(default=1e-4, gt=0.0)
    rotation_tolerance_rad: float = Field(default=1e-3, gt=0.0)
    limit_margin_rad: float = Field(default=0.03, ge=0.0)


class TrajectoryConfig(Section):
    """`[control.trajectory]`: Ruckig time-optimal, jerk-limited joint trajectories.

    Velocity: ``velocity_scale`` × the JACO's joint limits (36 °/s joints 1–3, 48 °/s joints 4–6).
    Acceleration / jerk [rad/s², rad/s³] per joint: Kinova does not publish them for the JACO v2;
    these are conservative values (a joint reaches full speed in ≈ 0.5 s; the firmware's own
    angular-velocity ramp is faster), so the planned moves are bounded by the velocity limits.
    Tracking: q̇ = q̇_ref + ``kp``·(q_ref − q). Done when the reference has ended and
    |q − q_goal| < ``goal_tolerance_rad`` on every joint; failed when that takes longer than
    ``settle_timeout_s`` after the reference's end.
    """

    velocity_scale: float = Field(default=0.9, gt=0.0, le=1.0)
    max_acceleration_radps2: tuple[float, float, float, float, float, float] = (
        2.0,
        2.0,
        2.0,
        3.0,
        3.0,
        3.0,
    )
    max_jerk_radps3: tuple[float, float, float, float, float, float] = (
        10.0,
        10.0,
        10.0,
        15.0,
        15.0,
        15.0,
    )
    kp: float = Field(default=5.0, ge=0.0)
    goal_tolerance_rad: float = Field(default=0.01, gt=0.0)
    settle_timeout_s: float = Field(default=2.0, gt=0.0)


class LineConfig(Section):
    """`[control.line]`: straight Cartesian lines of the end effector, orientation held.

    ``unplug_speed_mps``: the pull along world y; ``insert_speed_mps``: the push along the
    ``cable_tip`` x (used when a goal gives no speed). ``max_acceleration_mps2``: the speed
    profile's ramps (trapezoidal). Tracking: v = v_ref + ``kp_linear``·(p_ref − p),
    ω = ``kp_angular``·log(R_ref Rᵀ). Done when the reference has ended and the end effector is
    within ``goal_tolerance_m``. Contact (``stop_on_contact``): over the last ``contact_window``
    periods the measured progress along the line is below ``contact_progress_ratio`` × the
    commanded progress, once at least ``contact_min_travel_m`` was commanded.
    """

    unplug_speed_mps: float = Field(default=0.08, gt=0.0)
    insert_speed_mps: float = Field(default=0.03, gt=0.0)
    max_speed_mps: float = Field(default=0.2, gt=0.0)
    max_acceleration_mps2: float = Field(default=0.5, gt=0.0)
    kp_linear: float = Field(default=4.0, ge=0.0)
    kp_angular: float = Field(default=4.0, ge=0.0)
    goal_tolerance_m: float = Field(default=0.003, gt=0.0)
    settle_timeout_s: float = Field(default=2.0, gt=0.0)
    contact_window: int = Field(default=10, ge=2)
    contact_progress_ratio: float = Field(default=0.3, gt=0.0, lt=1.0)
    contact_min_travel_m: float = Field(default=0.005, ge=0.0)


class GripperGoalConfig(Section):
    """`[control.gripper]`: a gripper goal ends when the fingers report not moving, after at
    least ``min_duration_s``; failed after ``timeout_s``."""

    min_duration_s: float = Field(default=0.1, ge=0.0)
    timeout_s: float = Field(default=5.0, gt=0.0)


class ControlConfig(Section):
    """The `[control]` section. Units in every name.

    ``rate_hz``: the loop rate (100 Hz: the JACO consumes a velocity point every 10 ms).
    ``input_deadline_s``: an arm state older than this commands zero velocity (the align's
    CableModel has its own, ``[control.align] model_deadline_s``, by its cloud stamp).
    ``status_rate_hz``: control/status is published on change and at this rate.
    ``log_interval_s``: rate limit of repeated warnings.
    """

    rate_hz: float = Field(default=100.0, gt=0.0, le=1000.0)
    input_deadline_s: float = Field(default=0.1, gt=0.0)
    status_rate_hz: float = Field(default=10.0, gt=0.0)
    log_interval_s: float = Field(default=2.0, gt=0.0)
    align: AlignConfig = Field(default_factory=AlignConfig)
    diff_ik: DiffIkConfig = Field(default_factory=DiffIkConfig)
    ik: IkConfig = Field(default_factory=IkConfig)
    trajectory: TrajectoryConfig = Field(default_factory=TrajectoryConfig)
    line: LineConfig = Field(default_factory=LineConfig)
    gripper: GripperGoalConfig = Field(default_factory=GripperGoalConfig)
