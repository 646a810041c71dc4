"""The robot self-filter against the simulator's renderer: every pixel where the rendered arm
(links, hand, fingers) is seen lies inside the mask computed from the joints alone, and the
cable's pixels away from the hand stay outside it."""

import numpy as np
import pytest

from service.kinematics.jaco import HOME_RAD
from service.perception.self_filter import SelfFilter
from sim.render import render_with_labels
from sim.scenario import Scenario, make_world
from sim.world_scene import FINGER_COLOR, LINK_COLOR, build_scene


@pytest.mark.parametrize("seed", [0, 3])
def test_mask_covers_the_rendered_arm_and_spares_the_cable(seed):
    sc = Scenario.from_seed(seed, "power", "middle")
    world = make_world(sc)
    rng = np.random.default_rng(seed)
    world.arm.q_rad = np.clip(
        HOME_RAD + rng.normal(0, 0.15, 6), world.arm.model.lower_rad, world.arm.model.upper_rad
    )
    world.step(0.005)  # no command: the arm stays; the world's cached poses follow the joints
    scene = build_scene(world)
    arm_caps = np.flatnonzero(
        np.all(scene.capsules_color == LINK_COLOR, axis=1)
        | np.all(scene.capsules_color == FINGER_COLOR, axis=1)
    )
    cable_caps = np.arange(len(world.rod.positions_m) - 2)
    sf = SelfFilter()
    for cam in (sc.wrist, sc.head):
        _, _, label = render_with_labels(scene, cam)
        mask = sf.mask(world.arm.q_rad, cam.intrinsics, cam.T_world_camera)
        arm_px = np.isin(label, arm_caps)
        if arm_px.sum() < 50:
            continue
        assert mask[arm_px].mean() > 0.995
        far = [
            c for c in cable_caps if _distance_to_arm(scene, arm_caps, scene.capsules_p0[c]) > 0.2
        ]
        cable_px = np.isin(label, far)
        # cable 20 cm from any link must not be eaten by the mask in the wrist camera (the one
        # the cable is seen with; the mask is 2-D, so in the head camera's view cable passing
        # just behind the arm's silhouette is masked, by design)
        if cam is sc.wrist and cable_px.sum() > 50:
            assert mask[cable_px].mean() < 0.05


def _distance_to_arm(scene, arm_caps, p):
    a, b = scene.capsules_p0[arm_caps], scene.capsules_p1[arm_caps]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def test_a_capsule_behind_the_camera_draws_nothing():
    sc = Scenario.from_seed(0, "power", "middle")
    sf = SelfFilter()
    T = sc.wrist.T_world_camera.copy()
    T[:3, 3] += 10.0 * T[:3, 2]  # camera 10 m further along its axis: the arm is behind it
    assert not sf.mask(HOME_RAD, sc.wrist.intrinsics, T).any()


def test_bad_parameters_are_rejected():
    with pytest.raises(ValueError, match="margin_m"):
        SelfFilter(margin_m=-1)


def test_the_mask_covers_the_closed_fingers_but_not_the_held_cable_beside_them():
    from sim.scripted import place_at_grasp

    sc = Scenario.from_seed(1, "power", "middle")
    world = make_world(sc)
    assert place_at_grasp(world, 0.24)
    world.command_gripper(True)
    for _ in range(200):
        world.step(0.005)
    assert world.gripper_state().holding
    scene = build_scene(world)
    arm_caps = np.flatnonzero(
        np.all(scene.capsules_color == LINK_COLOR, axis=1)
        | np.all(scene.capsules_color == FINGER_COLOR, axis=1)
    )
    _, _, label = render_with_labels(scene, sc.wrist)
    mask = SelfFilter().mask(
        world.arm.q_rad, sc.wrist.intrinsics, sc.wrist.T_world_camera, closed=True
    )
    arm_px = np.isin(label, arm_caps)
    assert mask[arm_px].mean() > 0.995
    T = world.T_world_ee
    X = world.rod.positions_m
    ahead = (X - T[:3, 3]) @ T[:3, 0]
    near = [c for c in range(len(X) - 2) if 0.05 < ahead[c + 1] < 0.15]  # 5-15 cm towards the plug
    cable_px = np.isin(label, near)
    assert cable_px.sum() > 20 and mask[cable_px].mean() < 0.5
