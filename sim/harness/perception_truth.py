"""Simulator scenes and ground-truth metrics for ``cableplug bench perception``.

A scene is a seeded scenario's world at its initial state (the plug seated in the source socket,
the arm at home), captured by both simulated cameras with the simulator's sensor noise. Truth
comes from ``World.truth()``: for benchmarks only, it never reaches the service.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.protocol import RGBDFrame
from service.perception.cable_cloud import CableEstimate
from service.perception.socket_pose import SocketEstimate


@dataclass
class Scene:
    seed: int
    head: RGBDFrame
    wrist: RGBDFrame
    T_world_target: np.ndarray
    centerline_m: np.ndarray  # node 0 = the plug tip
    T_world_plug_tip: np.ndarray
    cable_radius_m: float
    plug_length_m: float


def make_scene(seed: int) -> Scene:
    """The initial state of seed ``seed``'s scenario, seen by the head and the wrist camera."""
    from sim.drivers import still_frame
    from sim.scenario import Scenario, make_world

    sc = Scenario.from_seed(seed)
    world = make_world(sc)
    truth = world.truth()
    frames = {}
    for cam in (sc.head, sc.wrist):
        frames[cam.name] = still_frame(cam, world, truth.time_ns, 0)
    prof = sc.cable_profile
    return Scene(
        seed,
        frames["head"],
        frames["wrist"],
        truth.T_world_target,
        truth.centerline_m.copy(),
        truth.T_world_plug_tip,
        prof.radius_m,
        prof.plug_length_m,
    )


@dataclass
class HeldScene:
    """The cable held mid-way along its grasp window and pulled 8 cm out of its socket (where
    the task's pre_insert starts), seen by the wrist camera; the arm's joints and end effector
    (what `arm/state` reports) for the self-filter and the held-stretch rule."""

    seed: int
    cable: str
    wrist: RGBDFrame
    q_rad: np.ndarray
    T_world_ee: np.ndarray
    T_world_plug_tip: np.ndarray


def make_held_scene(seed: int, cable: str = "power") -> HeldScene | None:
    """Seed ``seed``'s scenario with ``cable`` (a preset) held out of its socket
    (``sim.scripted.hold_pulled_out``); None when the scripted grasp does not hold it."""
    from service.modeling.config import ModelingConfig
    from sim.drivers import still_frame
    from sim.scenario import Scenario, make_world
    from sim.scripted import hold_pulled_out

    sc = Scenario.from_seed(seed, cable)
    world = make_world(sc)
    prof = ModelingConfig().profiles[cable]
    if not hold_pulled_out(world, 0.5 * (prof.d_min_m + prof.d_max_m)):
        return None
    truth = world.truth()
    frame = still_frame(sc.wrist, world, truth.time_ns, 0)
    return HeldScene(seed, cable, frame, truth.q_rad, truth.T_world_ee, truth.T_world_plug_tip)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def socket_errors(est: SocketEstimate, scene: Scene) -> dict:
    """Centre error [mm] and normal error [deg] against the true target socket frame."""
    if not est.found:
        return {"found": False, "reason": est.reason}
    T = scene.T_world_target
    return {
        "found": True,
        "center_error_mm": 1000 * float(np.linalg.norm(est.T_world_socket[:3, 3] - T[:3, 3])),
        "normal_error_deg": angle_deg(est.normal, T[:3, 0]),
        "confidence": est.confidence,
    }


def distance_to_polyline(p: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance (N,) of points (N, 3) to the polyline through c (M, 3)."""
    a, ab = c[:-1], np.diff(c, axis=0)
    L2 = np.maximum((ab * ab).sum(axis=1), 1e-18)
    out = np.empty(len(p))
    for i in range(0, len(p), 1024):
        q = p[i : i + 1024, None, :]
        t = np.clip(((q - a) * ab).sum(axis=-1) / L2, 0.0, 1.0)
        out[i : i + 1024] = np.linalg.norm(q - (a + t[..., None] * ab), axis=-1).min(axis=1)
    return out


def arc_lengths(c: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])


def resample(c: np.ndarray, s0: float, s1: float, step: float) -> np.ndarray:
    """Points along the polyline c at arc lengths s0..s1 every ``step``."""
    s = arc_lengths(c)
    ss = np.arange(s0, min(s1, s[-1]) + 1e-9, step)
    return np.stack([np.interp(ss, s, c[:, i]) for i in range(3)], axis=-1)


def cable_errors(est: CableEstimate, scene: Scene, d_max_m: float) -> dict:
    """Kept points within 1 cm of the true cable surface; coverage of the true cable between the
    plug and the grasp window's far end (arc length from the tip in [plug length, d_max]): the
    share of 5 mm stations with a kept point within 1 cm; the plug's tip and axis errors."""
    if not est.found:
        return {"found": False, "reason": est.reason}
    c = scene.centerline_m
    pts = est.points_m.astype(np.float64)
    surface = np.abs(distance_to_polyline(pts, c) - scene.cable_radius_m)
    stations = resample(c, scene.plug_length_m, d_max_m, 0.005)
    covered = distance_to_polyline(stations, pts) < 0.01 if len(pts) > 1 else np.zeros(1, bool)
    out = {
        "found": True,
        "points": len(pts),
        "within_1cm": float(np.mean(surface < 0.01)),
        "coverage": float(np.mean(covered)),
        "plug_found": est.plug is not None,
    }
    if est.plug is not None:
        T = scene.T_world_plug_tip
        out["plug_tip_error_mm"] = 1000 * float(np.linalg.norm(est.plug.tip_m - T[:3, 3]))
        out["plug_axis_error_deg"] = angle_deg(est.plug.direction, T[:3, 0])
    return out
