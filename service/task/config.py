"""Configuration of service/task (the `[task]` section): phase timeouts, retries, motions.

Distances [m], speeds [m/s], times [s] of simulated or real service time.
"""

from pydantic import Field

from service.config_base import Section


class PhaseTimeouts(Section):
    """`[task.timeouts_s]`: the longest each phase may take, per attempt."""

    initialize: float = Field(default=10.0, gt=0)
    grasp: float = Field(default=25.0, gt=0)
    unplug: float = Field(default=15.0, gt=0)
    pre_insert: float = Field(default=20.0, gt=0)
    insert: float = Field(default=20.0, gt=0)


class Retries(Section):
    """`[task.retries]`: bounded retries per phase (re-detect, re-grasp, re-align, re-insert)."""

    initialize: int = Field(default=2, ge=0, le=10)
    grasp: int = Field(default=2, ge=0, le=10)
    unplug: int = Field(default=1, ge=0, le=10)
    pre_insert: int = Field(default=2, ge=0, le=10)
    insert: int = Field(default=2, ge=0, le=10)


class TaskConfig(Section):
    """The `[task]` section."""

    timeouts_s: PhaseTimeouts = Field(default_factory=PhaseTimeouts)
    retries: Retries = Field(default_factory=Retries)
    status_rate_hz: float = Field(default=10.0, ge=10.0, le=100.0)
    #: Initialize: how many consistent socket estimates to average, how fresh inputs must be.
    socket_estimates: int = Field(default=3, ge=1, le=20)
    socket_min_confidence: float = Field(default=0.3, ge=0, le=1)
    input_max_age_s: float = Field(default=0.5, gt=0)
    #: Initialize: the model's plug tip must be at least this far from the target socket found
    #: (the plug sits in the source; a tip at the "target" means perception took the occupied
    #: socket). Sockets are 15 cm or more apart; the model's tip error is under 1 cm.
    source_target_min_m: float = Field(default=0.05, gt=0)
    #: The observation pose [rad]: where the arm waits out of the cameras' view of the cable
    #: (the JACO's home). The arm returns there before a re-detection.
    observe_joints_rad: tuple[float, float, float, float, float, float] = (
        4.8047,
        2.9248,
        1.0020,
        4.2032,
        1.4458,
        1.3233,
    )
    #: Grasp: pre-grasp stand-off above the grasp pose (along -approach), descent speed, the
    #: largest distance between the model's grasp point and the jaws that counts as "in hand".
    #: 5 cm leaves the open fingertips (1.5 cm past the jaws' centre) 3 cm above the cable's
    #: axis, more than the model's and the planned move's errors; 8 cm/s is a careful descent
    #: the JACO tracks well inside its joint limits (the line ramps at [control.line]
    #: max_acceleration_mps2).
    approach_distance_m: float = Field(default=0.05, gt=0, le=0.3)
    approach_speed_mps: float = Field(default=0.08, gt=0, le=0.2)
    grasp_check_distance_m: float = Field(default=0.03, gt=0)
    #: Unplug: pull along world +y (away from the wall) this far at this speed; the plug counts
    #: as out when the model's tip is this far from the wall plane. 8 cm clears the 3 cm verdict
    #: with margin (the magnets let go within the first centimetres) and keeps the plug near
    #: the wall, where the alignment to the target's stand-off starts.
    pull_distance_m: float = Field(default=0.08, gt=0, le=0.4)
    pull_speed_mps: float = Field(default=0.08, gt=0, le=0.2)
    unplugged_distance_m: float = Field(default=0.03, gt=0)
    #: Pre-insert: stand-off of the `pre_insert` frame in front of the target socket: 3 cm
    #: leaves 2 cm of clearance to the face at the alignment's 1 cm tolerance.
    pre_insert_stand_off_m: float = Field(default=0.03, gt=0, le=0.2)
    #: After the alignment: the tip's offset across the socket axis (model) is removed by a
    #: line when above ``center_min_m``; above ``center_max_m`` the phase re-aligns.
    center_min_m: float = Field(default=0.002, ge=0)
    center_max_m: float = Field(default=0.02, gt=0)
    #: Insert: travel beyond the stand-off along cable_tip x, speed (3 cm/s: a realistic push
    #: into a socket, slow enough for the contact detection to stop within a few mm), and the
    #: verdict tolerances (model tip to socket centre). Before the gripper lets go,
    #: ``seated_tolerance_m``: a seated plug sits at the socket centre (the model's tip error is
    #: 3.8 mm p95 on seated plugs, `cableplug bench model`) while a missed one rests against
    #: the face at least the mouth's capture radius away (12 mm in the simulator); a gap in
    #: between withdraws and re-inserts instead of letting go of an unseated plug. After the
    #: release and the retreat, ``released_tolerance_m``: the plug either stays seated or drops
    #: away by centimetres, so the looser bound only absorbs the farther view.
    insert_overtravel_m: float = Field(default=0.015, ge=0, le=0.05)
    insert_speed_mps: float = Field(default=0.03, gt=0, le=0.1)
    seated_tolerance_m: float = Field(default=0.008, gt=0)
    released_tolerance_m: float = Field(default=0.015, gt=0)
    #: The seated verdict (``service.task.seated``): after the release the tip must also be
    #: within ``released_lateral_m`` across the socket axis (under the 12 mm a hole captures:
    #: a plug beside the hole is farther) while ``released_tolerance_m`` bounds it along the
    #: axis; the plug's measured axis within ``seated_max_angle_deg`` of the socket's; a valid
    #: model's tip within ``model_agreement_m`` of the measured plug tip. Evidence must hold
    #: for ``seated_looks`` looks in a row before the release and ``released_looks`` after
    #: it (distinct wrist frames, 30 Hz), within ``seated_verify_s`` per verdict.
    released_lateral_m: float = Field(default=0.010, gt=0)
    #: After the alignment and the centring line, perception's measured plug (not only the
    #: model) must be in front of the hole: its tip within ``aligned_lateral_m`` of the socket
    #: axis and ``aligned_axial_m`` of the stand-off along it, its axis within
    #: ``aligned_max_angle_deg`` of the socket's (the hole captures 12 mm and 8° in the
    #: simulator; the measured plug errs 1-3 mm and ~2° at rest), else the phase re-aligns.
    aligned_lateral_m: float = Field(default=0.008, gt=0)
    aligned_axial_m: float = Field(default=0.015, gt=0)
    aligned_max_angle_deg: float = Field(default=7.0, gt=0, le=90)
    seated_max_angle_deg: float = Field(default=20.0, gt=0, le=90)
    model_agreement_m: float = Field(default=0.03, gt=0)
    seated_looks: int = Field(default=2, ge=1, le=30)
    released_looks: int = Field(default=3, ge=1, le=30)
    seated_verify_s: float = Field(default=2.0, gt=0)
    #: After release: rise this far along -approach at this speed (also the back-off's speed
    #: after a failed grasp), so the hand no longer supports the plug.
    retreat_distance_m: float = Field(default=0.05, gt=0)
    retreat_speed_mps: float = Field(default=0.10, gt=0, le=0.2)
    #: Wait after a motion stops before the verdict's model is awaited. The verdict itself
    #: waits for a model whose cloud was captured after the wait, so this only needs to cover
    #: the cable coming to rest: 0.1 s, three frames of the 30 Hz wrist camera.
    settle_s: float = Field(default=0.1, ge=0)
