"""The alignment experiment's set-up and a synchronous trial on the simulator (benchmarks and
tests only: it reads the world's truth).

Set-up (the start of the Pre-insert phase, the plug already unplugged and held): the seeded
world, the arm placed by IK at the grasp pose at arc length (d_min + d_max) / 2 from the tip
(power 0.24 m, hdmi 0.18 m), the gripper closed on the cable, then the plug pulled out along
world +y at 8 cm/s for ``pull_s`` (scripted on the world: set-up, not the service).

Trial: the ControlNode with the sim arm driver, stepped synchronously — node period, two world
steps (200 Hz), clock — with CableModel messages built from the truth at 30 Hz, each describing
the world ``latency_periods`` periods before it is delivered (the pipeline's delay).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from schemas.base import Header, Pose
from schemas.messages import CableModel, ControlGoal, GoalKind, GoalState
from service.clock import ManualClock
from service.control.alignment import deviation, pre_insert_pose
from service.control.config import ControlConfig
from sim.scenario import Scenario, make_world
from sim.scripted import constant, place_at_grasp, run_for

GRASP_ARC_M = {"power": 0.24, "hdmi": 0.18}
PERIOD_NS = 10_000_000


def prepare_world(seed: int, cable: str, pull_s: float = 1.0):
    """(world, scenario) at the start of Pre-insert (module docstring); RuntimeError when the
    set-up fails (no grasp, plug not out)."""
    scenario = Scenario.from_seed(seed, cable=cable)
    world = make_world(scenario)
    if not place_at_grasp(world, GRASP_ARC_M[cable]):
        raise RuntimeError(f"seed {seed}: grasp pose unreachable")
    world.command_gripper(True)
    run_for(world, 1.0, on_step=lambda w: w.gripper.holding and not w.gripper.moving)
    if not world.gripper.holding:
        raise RuntimeError(f"seed {seed}: the gripper did not catch the cable")
    run_for(world, pull_s, twist=constant([0.0, 0.08, 0.0]))
    run_for(world, 0.2)
    if world.truth().plug_state.value != "held":
        raise RuntimeError(f"seed {seed}: plug not unplugged ({world.truth().plug_state.value})")
    return world, scenario


def cable_slack_m(world, scenario, T_world_pre: np.ndarray) -> float:
    """How much cable is left over when the tip is at pre_insert [m]: the cable beyond the grasp
    minus the straight distance from the end effector's goal (the grasp point ≈ the tip moved
    back along its axis by the grasp arc) to the anchor. Below zero the target cannot be
    reached with this grasp whatever the controller does (the world stalls the arm)."""
    arc = world.truth().grasp_arc_m or GRASP_ARC_M[scenario.cable]
    p_grasp_goal = T_world_pre[:3, 3] - arc * T_world_pre[:3, 0]
    return float(world.profile.length_m - arc - np.linalg.norm(p_grasp_goal - scenario.anchor_m))


def truth_model(world, stamp_ns: int, T_world_tip: np.ndarray, cloud_stamp_ns: int) -> CableModel:
    """A CableModel carrying the true tip frame (what control reads; the rest empty)."""
    return CableModel(
        header=Header(stamp_ns=stamp_ns),
        valid=True,
        cloud_stamp_ns=cloud_stamp_ns,
        profile=world.profile.name if hasattr(world.profile, "name") else "power",
        samples_m=np.zeros((0, 3)),
        arc_lengths_m=np.zeros(0),
        T_world_tip=Pose.from_matrix(T_world_tip),
    )


@dataclass
class TruthFeed:
    """The latest truth-built CableModel, as the node's ``cable`` reader (``get()``)."""

    every: int = 3
    latency_periods: int = 3
    latest: CableModel | None = None
    _past: list[tuple[int, np.ndarray]] = field(default_factory=list)
    _n: int = 0

    def observe(self, world, now_ns: int) -> None:
        self._past.append((world.time_ns, world.truth().T_world_plug_tip))
        del self._past[: -(self.latency_periods + 1)]
        self._n += 1
        if self._n % self.every == 0 and len(self._past) > self.latency_periods:
            t, T = self._past[0]
            self.latest = truth_model(world, now_ns, T, t)

    def get(self) -> CableModel | None:
        return self.latest


@dataclass
class AlignResult:
    """One trial: the controller's verdict and the truth at the end (simulated seconds)."""

    seed: int
    cable: str
    law: str
    state: str
    reason: str
    time_s: float
    est_position_error_m: float | None
    est_rotation_error_rad: float | None
    true_position_error_m: float
    true_rotation_error_rad: float
    velocity_limit_hits: int
    position_limit_hits: int
    max_qdot_ratio: float
    stall_steps: int
    slack_m: float

    @property
    def success(self) -> bool:
        return self.state == "done"


async def run_sync_trial(
    seed: int,
    cable: str,
    law: str = "",
    cfg: ControlConfig | None = None,
    bus=None,
    tip_mass_kg: float = 0.0,
    mass_at_s: float = 0.5,
    timeout_s: float = 15.0,
    min_slack_m: float | None = None,
    stand_off_m: float | None = None,
) -> AlignResult:
    """One alignment on the simulator, stepped synchronously (module docstring). ``bus``: an
    open Bus for the node's publishers (one per trial or shared). With ``min_slack_m``, a
    trial whose cable slack (``cable_slack_m``) is below it is not run: state "infeasible".
    ``stand_off_m``: of ``pre_insert`` in front of the target socket; default the task's
    (``[task] pre_insert_stand_off_m``), so that this measures the alignment the task runs."""
    from service.control.node import ControlNode
    from service.kinematics.jaco import ArmModel
    from service.task.config import TaskConfig
    from sim.drivers import SimArm

    if cfg is None:
        # The truth feed is exact: no low-pass on the tip (it is there for vision's noise, and
        # its lag would only blur what this harness measures, the control law).
        cfg = ControlConfig()
        cfg = cfg.model_copy(update={"align": cfg.align.model_copy(update={"tip_filter_s": 0.0})})
    world, scenario = prepare_world(seed, cable)
    clock = ManualClock(start_ns=world.time_ns)
    arm = SimArm(world)
    feed = TruthFeed()
    if stand_off_m is None:
        stand_off_m = TaskConfig().pre_insert_stand_off_m
    T_world_pre = pre_insert_pose(world.truth().T_world_target, stand_off_m)
    counters0 = world.truth().counters
    slack = cable_slack_m(world, scenario, T_world_pre)
    if min_slack_m is not None and slack < min_slack_m:
        return AlignResult(
            seed,
            cable,
            law or cfg.align.law,
            "infeasible",
            f"cable slack {slack:.3f} m < {min_slack_m} m",
            0.0,
            None,
            None,
            float("nan"),
            float("nan"),
            0,
            0,
            0.0,
            0,
            slack,
        )
    async with arm:
        node = ControlNode(cfg, bus, clock, arm, ArmModel())
        node.cable = feed  # the model from truth, delivered without the bus
        node.submit(
            ControlGoal.of(
                Header(stamp_ns=clock.now_ns()),
                1,
                GoalKind.ALIGN,
                timeout_s,
                T_world_pre=Pose.from_matrix(T_world_pre),
                law=law,
            )
        )
        vmax, ratio = node.model.velocity_limits_radps, 0.0
        t0 = clock.now_ns()
        while node.active.state is GoalState.RUNNING or node.active.goal is None:
            feed.observe(world, clock.now_ns())
            await node.step_once()
            ratio = max(ratio, float(np.max(np.abs(node.last_qdot) / vmax)))
            if (
                tip_mass_kg > 0
                and clock.now_ns() - t0 >= mass_at_s * 1e9
                and world._tip_mass_kg == 0
            ):
                world.set_tip_mass(tip_mass_kg)
            for _ in range(2):
                world.step(PERIOD_NS / 2e9)
            clock.t_ns = world.time_ns
    truth = world.truth()
    dev = deviation(np.linalg.inv(T_world_pre) @ truth.T_world_plug_tip)
    st = node.last_status
    return AlignResult(
        seed=seed,
        cable=cable,
        law=law or cfg.align.law,
        state=st.state.value,
        reason=st.reason,
        time_s=st.elapsed_s,
        est_position_error_m=st.position_error_m,
        est_rotation_error_rad=st.rotation_error_rad,
        true_position_error_m=dev.position_error_m,
        true_rotation_error_rad=dev.rotation_error_rad,
        velocity_limit_hits=truth.counters.velocity_limit_hits - counters0.velocity_limit_hits,
        position_limit_hits=truth.counters.position_limit_hits - counters0.position_limit_hits,
        max_qdot_ratio=ratio,
        stall_steps=truth.counters.stall_steps - counters0.stall_steps,
        slack_m=slack,
    )
