"""The five phases of the plug task (paper Section II, Fig. 4), one coroutine each.

Each phase returns an :class:`Outcome`: ``OK`` moves on, ``RETRY`` repeats the phase (after its
recovery action, within the bounded retries), ``FAIL`` ends the task. Success is decided from
the service's own sensing (cable model, socket pose, what the arm felt), never from simulator
truth.

- Initialize: from the observation pose, the target socket pose (median of a few confident
  estimates: the empty hole), a valid cable model whose plug is elsewhere (the source).
- Grasp: from the observation pose with a fresh model; open, planned move to the pre-grasp
  pose above the model's grasp pose, descend along the approach axis, close; in hand when the
  fingers stopped on something and the model's cable passes within ``grasp_check_distance_m``
  of the jaws.
- Unplug: pull along world +y; out when the model's tip is ``unplugged_distance_m`` in front
  of the wall plane (the cable moved with the gripper).
- Pre-insert: the pose-alignment servo of the `cable_tip` frame onto `pre_insert`, then a
  short line across the socket axis that removes the servo's residual offset.
- Insert: a line along the `cable_tip` x axis that stops on contact; seated when looks in a row
  show the plug in the hole (``service.task.seated``: the measured plug's tip on the socket
  axis at the face, its axis along the socket's, the model consistent with it), before the
  gripper lets go and again after it let go and the arm retreated.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from schemas.base import Pose
from schemas.messages import CableModel, GoalKind, GoalState, Phase
from service.control.alignment import pre_insert_pose
from service.task.config import TaskConfig
from service.task.control_client import ControlClient
from service.task.frames import average_socket_frames, distance_from_wall_m
from service.task.inputs import TaskInputs
from service.task.seated import SeatedTolerance, judge


class Outcome(enum.Enum):
    OK = "ok"
    RETRY = "retry"
    FAIL = "fail"


@dataclass
class Result:
    outcome: Outcome
    reason: str = ""
    next_phase: Phase | None = None  # where a RETRY resumes (default: the same phase)


@dataclass
class TaskContext:
    """What the phases share during one task."""

    cfg: TaskConfig
    inputs: TaskInputs
    control: ControlClient
    profile: str
    T_world_socket: np.ndarray | None = None
    T_world_pre: np.ndarray | None = None
    insert_direction: np.ndarray | None = None
    observed_ns: int = 0  # when the arm last reached the observation pose (service time)
    notes: list[str] = field(default_factory=list)


def ok() -> Result:
    return Result(Outcome.OK)


def retry(reason: str, next_phase: Phase | None = None) -> Result:
    return Result(Outcome.RETRY, reason, next_phase)


def fail(reason: str) -> Result:
    return Result(Outcome.FAIL, reason)


def _tip(model: CableModel) -> np.ndarray:
    assert model.T_world_tip is not None
    return model.T_world_tip.matrix()


async def initialize(ctx: TaskContext) -> Result:
    """From the observation pose (wherever the last task, cancel or failure left the arm: near
    a socket the arm hides the head camera's view of the wall and the wrist camera sees only
    part of the cable): the target socket from fresh estimates, then a fresh valid model."""
    cfg = ctx.cfg
    timeout = cfg.timeouts_s.initialize
    why = await observe(ctx)
    if why:
        return retry(f"cannot reach the observation pose: {why}")
    sockets = await ctx.inputs.wait_sockets(
        cfg.socket_estimates, cfg.socket_min_confidence, timeout, after_ns=ctx.observed_ns
    )
    if len(sockets) < cfg.socket_estimates:
        last = ctx.inputs.socket.get()
        why = last.reason if last is not None and not last.found else "no estimate arrived"
        return retry(
            f"target socket not found ({len(sockets)}/{cfg.socket_estimates} estimates: {why})"
        )
    ctx.T_world_socket = average_socket_frames([s.pose.matrix() for s in sockets if s.pose])
    ctx.T_world_pre = pre_insert_pose(ctx.T_world_socket, cfg.pre_insert_stand_off_m)
    model = await ctx.inputs.wait_model(timeout, after_ns=ctx.observed_ns)
    if model is None:
        return retry(f"no valid cable model ({_model_reason(ctx)})")
    # source and target from perception: the target is the empty hole the head camera found,
    # the source is where the cable's plug is; the two must be different sockets
    gap = float(np.linalg.norm(_tip(model)[:3, 3] - ctx.T_world_socket[:3, 3]))
    if gap < cfg.source_target_min_m:
        return retry(
            f"the plug's tip is {gap * 100:.1f} cm from the target socket found: "
            "that socket holds the plug, not an empty hole"
        )
    return ok()


def _model_reason(ctx: TaskContext) -> str:
    m = ctx.inputs.model.get()
    if m is None:
        return "no model received"
    return m.reason or ("model is stale" if m.valid else "model invalid")


async def grasp(ctx: TaskContext) -> Result:
    """Every attempt (the first and each retry) grasps from a fresh look at the cable from the
    observation pose: a model of a cloud captured after the fingers opened there."""
    cfg, control = ctx.cfg, ctx.control
    why = await observe(ctx)
    if why:
        return retry(f"cannot reach the observation pose: {why}")
    st = await control.run_goal(GoalKind.GRIPPER, close=False, timeout_s=5.0)
    if st.state != GoalState.DONE:
        return retry(f"gripper did not open: {st.reason}")
    look_ns = max(ctx.observed_ns, st.header.stamp_ns)
    model = await ctx.inputs.wait_model(cfg.input_max_age_s * 4, after_ns=look_ns)
    if model is None or model.T_world_ee_grasp is None:
        return retry(f"no valid cable model to grasp ({_model_reason(ctx)})")
    T_grasp = model.T_world_ee_grasp.matrix()
    approach = T_grasp[:3, 2]
    T_pregrasp = T_grasp.copy()
    T_pregrasp[:3, 3] -= cfg.approach_distance_m * approach
    st = await control.run_goal(
        GoalKind.MOVE_POSE, T_world_ee_target=Pose.from_matrix(T_pregrasp), timeout_s=15.0
    )
    if st.state != GoalState.DONE:
        return retry(f"cannot reach the pre-grasp pose: {st.reason}")
    st = await control.run_goal(
        GoalKind.LINE,
        direction=tuple(approach),
        distance_m=cfg.approach_distance_m,
        speed_mps=cfg.approach_speed_mps,
        timeout_s=10.0,
    )
    if st.state != GoalState.DONE:
        return await _back_off(ctx, approach, f"descent to the cable failed: {st.reason}")
    st = await control.run_goal(GoalKind.GRIPPER, close=True, timeout_s=5.0)
    arm = await ctx.inputs.wait_arm(cfg.input_max_age_s, after_ns=st.header.stamp_ns)
    if st.state != GoalState.DONE or arm is None or not arm.gripper.holding:
        return await _back_off(ctx, approach, "the fingers closed on nothing")
    return await _check_in_hand(ctx, approach, T_grasp)


async def _check_in_hand(ctx: TaskContext, approach: np.ndarray, T_grasp: np.ndarray) -> Result:
    """In hand: the fingers stopped on something (``holding``) with the jaws where vision put
    the cable. That the cable moves with the gripper is confirmed by the Unplug phase (the tip
    leaves the wall). The model cannot confirm it here: the hand hides the grasped stretch."""
    now = ctx.inputs.clock.now_ns()
    arm = await ctx.inputs.wait_arm(ctx.cfg.input_max_age_s, after_ns=now)
    if arm is None:
        return await _back_off(ctx, approach, "no fresh arm state to confirm the grasp")
    gap = float(np.linalg.norm(np.asarray(arm.T_world_ee.position_m) - T_grasp[:3, 3]))
    if gap > ctx.cfg.grasp_check_distance_m:
        return await _back_off(
            ctx, approach, f"the jaws closed {gap * 100:.1f} cm from the grasp point"
        )
    return ok()


async def _back_off(ctx: TaskContext, approach: np.ndarray, reason: str) -> Result:
    """Open the fingers, rise back along the approach axis and return to the observation pose
    (out of the wrist camera's view of the cable), then retry the grasp."""
    await ctx.control.run_goal(GoalKind.GRIPPER, close=False, timeout_s=5.0)
    await ctx.control.run_goal(
        GoalKind.LINE,
        direction=tuple(-approach),
        distance_m=ctx.cfg.approach_distance_m,
        speed_mps=ctx.cfg.retreat_speed_mps,
        timeout_s=10.0,
    )
    await observe(ctx)
    return retry(reason)


async def observe(ctx: TaskContext) -> str:
    """Move to the observation joint pose (``observe_joints_rad``), out of the cameras' way,
    unless the arm is there already, with the fingers opened first when they are closed;
    ``ctx.observed_ns`` is then the time it was there (frames captured after it show the scene
    from there). Returns "" or why the pose was not reached."""
    target = np.asarray(ctx.cfg.observe_joints_rad, dtype=float)
    arm = await ctx.inputs.wait_arm(ctx.cfg.input_max_age_s)
    if arm is None or _joint_gap_rad(arm.position_rad, target) > OBSERVE_TOLERANCE_RAD:
        if arm is not None and (arm.gripper.closed or arm.gripper.holding):
            # the arm must not drag what the jaws hold (a plug still in its socket, a cable
            # anchored at its far end) across the room: the pull stalls the arm short of the
            # pose. Let go first (a grasp starts from open fingers anyway).
            st = await ctx.control.run_goal(GoalKind.GRIPPER, close=False, timeout_s=5.0)
            if st.state != GoalState.DONE:
                return f"the fingers did not open: {st.reason or st.state.value}"
        st = await ctx.control.run_goal(
            GoalKind.MOVE_JOINTS, joints_rad=tuple(target), timeout_s=15.0
        )
        if st.state != GoalState.DONE:
            # a move that ended short but near the pose still gives the cameras its view
            arm = await ctx.inputs.wait_arm(ctx.cfg.input_max_age_s, after_ns=st.header.stamp_ns)
            if arm is None or _joint_gap_rad(arm.position_rad, target) > OBSERVE_NEAR_RAD:
                return st.reason or st.state.value
    ctx.observed_ns = ctx.inputs.clock.now_ns()
    return ""


#: The arm is "at the observation pose" when every joint is this close to it [rad] (no move);
#: a move to it that fails to settle still counts within ``OBSERVE_NEAR_RAD``.
OBSERVE_TOLERANCE_RAD = 0.01
OBSERVE_NEAR_RAD = 0.05


def _joint_gap_rad(q: np.ndarray, target: np.ndarray) -> float:
    """The largest joint difference, continuous joints (reported in [0, 2π)) wrapped."""
    d = np.asarray(q, dtype=float) - target
    return float(np.max(np.abs((d + np.pi) % (2 * np.pi) - np.pi)))


async def unplug(ctx: TaskContext) -> Result:
    cfg = ctx.cfg
    assert ctx.T_world_socket is not None
    st = await ctx.control.run_goal(
        GoalKind.LINE,
        direction=(0.0, 1.0, 0.0),
        distance_m=cfg.pull_distance_m,
        speed_mps=cfg.pull_speed_mps,
        timeout_s=cfg.timeouts_s.unplug,
    )
    if st.state != GoalState.DONE:
        return retry(f"pull failed: {st.reason}")
    tip = await _plug_tip(ctx, cfg.input_max_age_s * 4, after_ns=ctx.inputs.clock.now_ns())
    if tip is None:
        return retry(f"no look at the plug after the pull ({_model_reason(ctx)})")
    d = distance_from_wall_m(tip, ctx.T_world_socket)
    if d < cfg.unplugged_distance_m:
        return retry(
            f"the plug did not come out: its tip is {d * 100:.1f} cm from the wall", Phase.GRASP
        )
    return ok()


async def _plug_tip(ctx: TaskContext, timeout_s: float, after_ns: int) -> np.ndarray | None:
    """The plug's tip in the first look of a cloud captured after ``after_ns`` that shows it,
    within ``timeout_s``; None when none did. The plug is rigid and measured on its own:
    perception's measured tip is the evidence whether or not the cable's fit of that cloud is
    valid (a held cable can be too short or too steep to model while its plug is plain to see;
    the model's tip extrapolates a bend, and a wrong "still in" lets go of a plug that is out).
    A valid model's own tip counts when the plug was not identified."""
    clock = ctx.inputs.clock
    deadline = clock.now_ns() + int(timeout_s * 1e9)
    while (left_ns := deadline - clock.now_ns()) > 0:
        look = await ctx.inputs.wait_look(left_ns / 1e9, after_ns=after_ns)
        if look is None:
            return None
        if look.plug_tip_m is not None:
            return look.plug_tip_m
        if look.model_tip_m is not None:
            return look.model_tip_m
        after_ns = look.cloud_stamp_ns
    return None


async def pre_insert(ctx: TaskContext) -> Result:
    assert ctx.T_world_pre is not None
    st = await ctx.control.run_goal(
        GoalKind.ALIGN,
        T_world_pre=Pose.from_matrix(ctx.T_world_pre),
        timeout_s=ctx.cfg.timeouts_s.pre_insert,
    )
    if st.state != GoalState.DONE:
        return retry(f"alignment did not converge: {st.reason}")
    # the arm holds where the alignment stopped: wait for a look as long as the other phases do
    # (perception and modelling on a loaded machine, or a close view, can take a few frames)
    model = await ctx.inputs.wait_model(ctx.cfg.input_max_age_s * 4, after_ns=st.header.stamp_ns)
    model = model or ctx.inputs.fresh_model()
    if model is None:  # no look at the tip where it stopped: re-align, never insert blind
        return retry(f"no valid cable model after the alignment ({_model_reason(ctx)})")
    tip_x = _tip(model)[:3, 0]
    ctx.insert_direction = tip_x / np.linalg.norm(tip_x)
    centred = await _center_on_axis(ctx, _tip(model)[:3, 3])
    if centred.outcome is not Outcome.OK:
        return centred
    why = await _seated(ctx, _in_front_tolerance(ctx.cfg), ctx.cfg.seated_looks, _pre_frame(ctx))
    if why:
        return retry(f"the measured plug is not in front of the hole after the alignment: {why}")
    return ok()


def _pre_frame(ctx: TaskContext) -> np.ndarray:
    """The socket's frame moved out to the pre-insert point: where the plug's tip must be."""
    assert ctx.T_world_socket is not None and ctx.T_world_pre is not None
    T = ctx.T_world_socket.copy()
    T[:3, 3] = ctx.T_world_pre[:3, 3]
    return T


def _in_front_tolerance(cfg: TaskConfig) -> SeatedTolerance:
    """After the alignment: the measured plug, not only the model, must be where insertion
    captures it (a model bent away from the plug aligns a frame, not the plug)."""
    return SeatedTolerance(
        cfg.aligned_lateral_m,
        cfg.aligned_axial_m,
        cfg.aligned_max_angle_deg,
        cfg.model_agreement_m,
        require_plug=True,
    )


async def _center_on_axis(ctx: TaskContext, p_tip: np.ndarray) -> Result:
    """Close the alignment's residual across the socket axis with a short line of the hand.

    The servo stops at the first frames inside the paper's 1 cm (per axis), so the tip ends
    ~0.9 cm off the axis; with the model's own error that can put the true tip outside the
    socket's capture (the insertion then presses on the face beside the hole and retries).
    The lateral residual e⊥ = (p_pre − p_tip) − ((p_pre − p_tip)·n) n, with n the socket's
    normal, is removed when it is above ``center_min_m``; one beyond ``center_max_m`` means the
    estimate disagrees with the servo's, and the phase re-aligns instead."""
    cfg = ctx.cfg
    assert ctx.T_world_pre is not None and ctx.T_world_socket is not None
    n = ctx.T_world_socket[:3, 0]
    e = ctx.T_world_pre[:3, 3] - p_tip
    e_lat = e - float(e @ n) * n
    d = float(np.linalg.norm(e_lat))
    if d > cfg.center_max_m:
        return retry(f"the tip is {d * 100:.1f} cm off the socket axis after the alignment")
    if d < cfg.center_min_m:
        return ok()
    st = await ctx.control.run_goal(
        GoalKind.LINE,
        direction=tuple(e_lat / d),
        distance_m=d,
        speed_mps=cfg.insert_speed_mps,
        timeout_s=5.0,
    )
    if st.state != GoalState.DONE:
        return retry(f"centring on the socket axis failed: {st.reason}")
    return ok()


async def insert(ctx: TaskContext) -> Result:
    cfg = ctx.cfg
    assert ctx.T_world_socket is not None and ctx.insert_direction is not None
    x = ctx.insert_direction
    st = await ctx.control.run_goal(
        GoalKind.LINE,
        direction=tuple(x),
        distance_m=cfg.pre_insert_stand_off_m + cfg.insert_overtravel_m,
        speed_mps=cfg.insert_speed_mps,
        stop_on_contact=True,
        timeout_s=cfg.timeouts_s.insert,
    )
    if st.state != GoalState.DONE:
        return await _withdraw(ctx, f"insertion move failed: {st.reason}")
    await ctx.inputs.clock.sleep(cfg.settle_s)
    why = await _seated(ctx, _held_tolerance(cfg), cfg.seated_looks)
    if why:
        return await _withdraw(ctx, f"not seated before release: {why}")
    return await _release_and_verify(ctx)


def _held_tolerance(cfg: TaskConfig) -> SeatedTolerance:
    """Before the release: the plug held at the socket face, seen from the hand."""
    return SeatedTolerance(
        cfg.seated_tolerance_m,
        cfg.seated_tolerance_m,
        cfg.seated_max_angle_deg,
        cfg.model_agreement_m,
    )


def _released_tolerance(cfg: TaskConfig) -> SeatedTolerance:
    """After the release: the farther view (retreated hand, observation pose)."""
    return SeatedTolerance(
        cfg.released_lateral_m,
        cfg.released_tolerance_m,
        cfg.seated_max_angle_deg,
        cfg.model_agreement_m,
    )


async def _seated(
    ctx: TaskContext, tol: SeatedTolerance, looks: int, T_world_hole: np.ndarray | None = None
) -> str:
    """Empty once ``looks`` looks in a row (models of distinct clouds captured from now on)
    show the plug at ``T_world_hole`` (default: seated in the target socket;
    ``service.task.seated``); else why not: a look that contradicts restarts the count, and
    no run of ``looks`` within ``seated_verify_s`` is a no."""
    assert ctx.T_world_socket is not None
    T_hole = ctx.T_world_socket if T_world_hole is None else T_world_hole
    clock, cfg = ctx.inputs.clock, ctx.cfg
    deadline = clock.now_ns() + int(cfg.seated_verify_s * 1e9)
    after, streak, why = clock.now_ns(), 0, "no fresh look at the plug"
    while streak < looks:
        left_s = (deadline - clock.now_ns()) / 1e9
        look = await ctx.inputs.wait_look(max(left_s, 0.0), after_ns=after) if left_s > 0 else None
        if look is None:
            return why
        after = look.cloud_stamp_ns
        verdict, reason = judge(look, T_hole, tol)
        if verdict is True:
            streak += 1
        elif verdict is False:
            streak, why = 0, reason
        elif streak == 0:
            why = reason
    return ""


async def _release_and_verify(ctx: TaskContext) -> Result:
    """Let go, rise along -approach and look: the plug must still be at the socket centre. The
    evidence is perception's measured plug tip (the plug is rigid and measured on its own; the
    freed cable hangs from it and may bend too sharply for the model), the model's tip when
    the plug was not identified. The open hand just above the plug can hide most of the cable
    behind it, so a look that does not confirm is repeated once from the observation pose (the
    view the task started from, where a seated plug was modelled) before the verdict is a
    failure."""
    cfg = ctx.cfg
    st = await ctx.control.run_goal(GoalKind.GRIPPER, close=False, timeout_s=5.0)
    arm = await ctx.inputs.wait_arm(cfg.input_max_age_s, after_ns=st.header.stamp_ns)
    up = -arm.T_world_ee.matrix()[:3, 2] if arm is not None else np.array([0.0, 0.0, 1.0])
    await ctx.control.run_goal(
        GoalKind.LINE,
        direction=tuple(up),
        distance_m=cfg.retreat_distance_m,
        speed_mps=cfg.retreat_speed_mps,
        timeout_s=10.0,
    )
    why = ""
    for second_look in (False, True):
        if second_look:
            await observe(ctx)
        await ctx.inputs.clock.sleep(cfg.settle_s)
        why = await _seated(ctx, _released_tolerance(cfg), cfg.released_looks)
        if not why:
            return ok()
    return fail(f"the plug did not stay in the socket after release: {why}")


async def _withdraw(ctx: TaskContext, reason: str) -> Result:
    """Back off along -insert direction to the pre-insert stand-off and re-align."""
    assert ctx.insert_direction is not None
    await ctx.control.run_goal(
        GoalKind.LINE,
        direction=tuple(-ctx.insert_direction),
        distance_m=ctx.cfg.pre_insert_stand_off_m,
        speed_mps=ctx.cfg.insert_speed_mps * 2,
        timeout_s=10.0,
    )
    return retry(reason, next_phase=Phase.PRE_INSERT)


PHASES = {
    Phase.INITIALIZE: initialize,
    Phase.GRASP: grasp,
    Phase.UNPLUG: unplug,
    Phase.PRE_INSERT: pre_insert,
    Phase.INSERT: insert,
}
ORDER = [Phase.INITIALIZE, Phase.GRASP, Phase.UNPLUG, Phase.PRE_INSERT, Phase.INSERT]
