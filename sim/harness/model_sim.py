"""Accuracy of the cable model against the simulator's truth (helpers of `cableplug bench model`).

One case: a seeded scenario (cable, initial state), its world at static equilibrium, one wrist
frame rendered with the camera's noise, the cable cloud from perception's
``extract_cable_cloud``, the model from ``fit_cable``, and the errors against ``World.truth()``.

The detector stage is replaced by the box of the true cable projected into the image (plus a
margin): the paper's YOLO is trained on the cable, and the simulator renders the arm's links as
dark as the cable, which the classical detector's boxes can pick instead. Everything after the
box (dark mask, center pixel, pass-through, plug removal, the model) is the service's code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.modeling.config import ModelingConfig
from service.modeling.model import CableFit, fit_cable

BOX_MARGIN_PX = 12


@dataclass
class SimCase:
    cable: str
    initial: str
    seed: int
    held: bool
    valid: bool
    reason: str
    point_count: int
    a: list[float]
    b: list[float]
    tip_position_error_m: float
    tip_direction_error_deg: float
    centerline_distance_m: float
    grasp_arc_length_m: float


class TruthBoxDetector:
    """A ``CableDetector`` answering the box of known image points (the projected true cable)."""

    def __init__(self, uv: np.ndarray, width: int, height: int) -> None:
        from service.perception.detectors.protocol import Detection

        inside = (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)
        self._dets = []
        if inside.any():
            lo = np.maximum(uv[inside].min(axis=0) - BOX_MARGIN_PX, 0)
            hi = np.minimum(uv[inside].max(axis=0) + BOX_MARGIN_PX, [width, height])
            self._dets = [Detection((float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])), 1.0)]

    def detect(self, color: np.ndarray) -> list:
        return list(self._dets)


def point_to_polyline_m(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """(M,) distance of each point to the polyline (its segments) [m]."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.einsum("mkj,kj->mk", points[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("kj,kj->k", ab, ab), 1e-18
    )
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=2).min(axis=1)


def densify(polyline: np.ndarray, step_m: float = 0.002) -> np.ndarray:
    """The polyline resampled every ``step_m`` of arc length (ends kept)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / step_m)) + 1))
    return np.stack([np.interp(t, s, polyline[:, k]) for k in range(3)], axis=1)


def symmetric_polyline_distance_m(model: np.ndarray, truth: np.ndarray) -> float:
    """TrackDLO's metric: the mean of (mean distance of the model's points to the true
    centerline) and (mean distance of the truth's points to the model), both densified."""
    m, t = densify(model), densify(truth)
    return 0.5 * float(point_to_polyline_m(m, t).mean() + point_to_polyline_m(t, m).mean())


def observed_truth(centerline_m: np.ndarray, plug_length_m: float, y_hi_m: float) -> np.ndarray:
    """The part of the true centerline the model describes: behind the plug, up to the
    observed largest y, on the first branch from the plug (before y first stops increasing)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centerline_m, axis=0), axis=1))])
    cable = centerline_m[s >= plug_length_m - 1e-9]
    beyond = np.flatnonzero(cable[:, 1] > y_hi_m)
    end = beyond[0] + 1 if beyond.size else len(cable)
    return cable[: max(end, 2)]


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    c = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


UNPLUG_PULL_M = 0.12  # how far the held plug is pulled out along +y


def _unplug(world, grasp_arc_m: float) -> bool:
    """Grasp the true cable ``grasp_arc_m`` from the plug's tip (arm placed by IK), close, pull
    UNPLUG_PULL_M along +y, let it settle: the plug hangs in front of the wall, held."""
    from sim.scripted import constant, place_at_grasp, run_for

    if not place_at_grasp(world, grasp_arc_m):
        return False
    world.command_gripper(True)
    run_for(world, 1.5, on_step=lambda w: w.truth().gripper_holding)
    run_for(world, UNPLUG_PULL_M / 0.08, twist=constant([0.0, 0.08, 0.0]))
    run_for(world, 0.5)
    return world.truth().gripper_holding and world.truth().seated_in is None


def run_case(
    cable: str, initial: str, seed: int, cfg: ModelingConfig, held: bool = False
) -> SimCase:
    """One seeded scenario through rendering, perception and the model (module docstring);
    ``held``: after grasping in the middle of the grasp window and unplugging."""
    from service.perception.cable_cloud import extract_cable_cloud
    from service.perception.config import PerceptionConfig
    from sim.drivers import still_frame
    from sim.scenario import Scenario, make_world

    scenario = Scenario.from_seed(seed, cable, initial)
    world = make_world(scenario)
    if held:
        prof = cfg.profiles[cable]
        if not _unplug(world, 0.5 * (prof.d_min_m + prof.d_max_m)):
            return _score(
                cable,
                initial,
                seed,
                CableFit(False, "sim: unplug failed", cable),
                world.truth(),
                cfg,
                held,
            )
    truth = world.truth()
    cam = scenario.wrist
    frame = still_frame(cam, world)
    uv, _ = cam.project(truth.centerline_m)
    detector = TruthBoxDetector(np.asarray(uv), cam.intrinsics.width, cam.intrinsics.height)
    est = extract_cable_cloud(frame, detector, PerceptionConfig().cable)
    if not est.found:
        fit = CableFit(False, f"perception: {est.reason}", cable)
    else:
        hint = None if est.plug is None else est.plug.tip_m
        axis = None if est.plug is None else est.plug.direction
        # as the service: perception moved the points onto the cable's axis already
        # (perception.cable.axis_offset_m) and its cloud message names no camera position
        fit = fit_cable(est.points_m, cfg, cable, hint, None, axis)
    return _score(cable, initial, seed, fit, truth, cfg, held)


def _score(cable, initial, seed, fit: CableFit, truth, cfg: ModelingConfig, held=False) -> SimCase:
    nan = float("nan")
    pos = ang = dist = nan
    if fit.valid:
        T, T_true = fit.T_world_tip, truth.T_world_plug_tip
        pos = float(np.linalg.norm(T[:3, 3] - T_true[:3, 3]))
        ang = _angle_deg(T[:3, 0], T_true[:3, 0])
        plug = cfg.profiles[cable].plug_length_m
        section = observed_truth(truth.centerline_m, plug, float(fit.samples_m[-1, 1]))
        dist = symmetric_polyline_distance_m(fit.samples_m, section)
    return SimCase(
        cable,
        initial,
        seed,
        held,
        fit.valid,
        fit.reason,
        fit.point_count,
        [float(v) for v in fit.a],
        [float(v) for v in fit.b],
        pos,
        ang,
        dist,
        fit.grasp_arc_length_m if fit.grasp_index >= 0 else nan,
    )
