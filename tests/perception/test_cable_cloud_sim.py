"""The cable stage frame after frame through the perception node, against the simulator's truth:
the cable whose cloud is taken (the one ending in its plug) is the next frame's prior.

Set-up: eye-in-hand (the wrist camera on the hand), the arm at its observation pose, the
cluttered scene of seed 1, where the second cable (not the task's) curves through the view
longer and clearer than the task's: the detector ranks it first, its cloud ends in no plug, and
the stage takes the task's cable, the runner-up. The detector's own first had been kept as the
prior: the next frame's region of interest around it held the second cable alone, and every
later cloud was the second cable's (lying on the wall: "the points span 20 mm of y"), so the
task never got a model (initialize timed out).
"""

from __future__ import annotations

import numpy as np
from test_held_plug_sim import _Latest, _NoBus

from schemas.base import Header, Pose
from schemas.messages import ArmState, GripperInfo
from service.clock import MonotonicClock
from service.perception.config import PerceptionConfig
from service.perception.node import PerceptionNode
from sim.camera import HAND_OBSERVE_RAD
from sim.config import SimCameraConfig, SimConfig
from sim.drivers import still_frame
from sim.scenario import Scenario, make_world
from sim.scripted import run_for

TIP_TOLERANCE_M = 0.010


def test_the_cable_taken_not_the_detectors_first_is_the_next_frames_prior():
    cfg = SimConfig(scene="cluttered", wrist=SimCameraConfig(mount="end_effector"))
    sc = Scenario.from_seed(1, cable="power", initial="random", config=cfg)
    world = make_world(sc)
    world.place_arm(np.asarray(HAND_OBSERVE_RAD))
    run_for(world, 0.2)
    truth = world.truth()
    node = PerceptionNode(PerceptionConfig(), _NoBus(), MonotonicClock(), None, None)
    for seq in (1, 2, 3):
        frame = still_frame(world.cameras["wrist"], world, world.time_ns, seq)
        node._arm = _Latest(
            ArmState(
                header=Header(stamp_ns=frame.stamp_ns),
                position_rad=truth.q_rad,
                velocity_radps=np.zeros(6),
                command_radps=np.zeros(6),
                T_world_ee=Pose.from_matrix(truth.T_world_ee),
                gripper=GripperInfo(closed=False, holding=False, moving=False),
            )
        )
        msg = node.cable_step(frame)
        assert msg.found, f"frame {seq}: {msg.reason}"
        assert msg.plug_tip_m is not None, f"frame {seq}: a cloud without the plug"
        err_m = float(np.linalg.norm(np.asarray(msg.plug_tip_m) - truth.plug_tip_m))
        assert err_m < TIP_TOLERANCE_M, f"frame {seq}: plug {err_m * 1e3:.0f} mm off the true tip"
