"""`cableplug bench perception`: speed and accuracy of both perception stages against the
simulator's ground truth, and the plain Open3D route on the same frames for comparison.

For each seed 0..N-1: the scenario's world at its initial state (``perception_truth``), the head
frame through the socket stage (timed once) and the wrist frame through the cable stage (timed
``--repeat`` times: the first without a prior, the next ones with the previous run's cable as
the node has it from the frame before), each compared with the truth. OpenCV runs on one thread
(``--threads``), as the service's worker thread has one core to itself at best. The Open3D
route: RGBD image -> point cloud in world (``create_from_rgbd_image``) -> axis-aligned crop
around the same centre -> dark points by color; same frames, same box, no detector (its time
is a lower bound).

Held frames (``--held N``, default 4: seeds 0.. with the power and the HDMI cable in turn): the
cable held mid-way along its grasp window and pulled 8 cm out of its socket, where the task's
pre_insert phase starts, through what the node does while the gripper holds the cable: the
robot self-filter and the held-stretch mask (``node.mask_arm``, timed on its own), then the
cable stage with the jaws' pose (``--repeat`` runs, the prior chained); the plug's tip against
the truth.

Every cable-stage run is also timed in this thread's CPU time (``time.thread_time_ns``), and
(unless ``--no-steps``) each of its steps (`service.bench.perception_steps`): their medians
per tracked frame, first frame and held frame are printed after the figures.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from service.cli.output import add_json_arg, progress, table, write_json

T = TypeVar("T")

TARGETS = {
    "cable_ms": 5.0,
    "socket_ms": 50.0,
    "center_mm": 5.0,
    "normal_deg": 2.0,
    "within_1cm": 0.95,
}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("perception", help="perception speed and accuracy vs sim truth")
    p.add_argument("--scenes", type=int, default=50, help="seeded scenes (default 50)")
    p.add_argument("--repeat", type=int, default=5, help="cable-stage runs per frame (default 5)")
    p.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1)")
    p.add_argument(
        "--held", type=int, default=4, help="held-cable scenes (power, hdmi in turn; default 4)"
    )
    p.add_argument(
        "--no-steps",
        dest="steps",
        action="store_false",
        help="do not time the cable stage's steps (by default their medians are printed)",
    )
    add_json_arg(p)
    p.set_defaults(func=run)


def open3d_route(frame, center_m: np.ndarray, half_m, dark_max_gray: int) -> np.ndarray:
    """The plain Open3D pipeline: full cloud in world, crop, keep dark points."""
    import open3d as o3d

    k = frame.intrinsics
    depth = np.nan_to_num(frame.depth_m, nan=0.0).astype(np.float32)
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(np.ascontiguousarray(frame.color)),
        o3d.geometry.Image(depth),
        depth_scale=1.0,
        depth_trunc=10.0,
        convert_rgb_to_intensity=False,
    )
    intr = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
    pcd = o3d.geometry.PointCloud.create_from_rgbd_image(
        rgbd, intr, extrinsic=np.linalg.inv(frame.T_world_camera)
    )
    c, h = np.asarray(center_m, float), np.asarray(half_m, float)
    pcd = pcd.crop(o3d.geometry.AxisAlignedBoundingBox(c - h, c + h))
    rgb = np.asarray(pcd.colors)
    gray = 255.0 * (0.299 * rgb[:, 0] + 0.587 * rgb[:, 1] + 0.114 * rgb[:, 2])
    return np.asarray(pcd.points)[gray <= dark_max_gray]


def _timed(
    fn: Callable[[], T],
    repeat: int,
    cpu: list[float] | None = None,
    thread_cpu: list[float] | None = None,
) -> tuple[list[float], T]:
    """Wall times of ``repeat`` >= 1 calls (their process CPU times appended to ``cpu``, their
    thread CPU times to ``thread_cpu``) and the last call's result."""
    times: list[float] = []
    for _ in range(max(repeat, 1)):
        t0, c0, th0 = time.perf_counter(), time.process_time(), time.thread_time_ns()
        out = fn()
        th1 = time.thread_time_ns()
        times.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
        if thread_cpu is not None:
            thread_cpu.append((th1 - th0) * 1e-9)
    return times, out


def _one_scene(seed, cfg, detector, repeat, d_max_m, acc, steps=None) -> None:
    from service.perception.cable_cloud import CableEstimate, extract_cable_cloud
    from service.perception.socket_pose import estimate_socket_pose
    from sim.harness.perception_truth import cable_errors, make_scene, socket_errors

    scene = make_scene(seed)
    t, sock = _timed(lambda: estimate_socket_pose(scene.head, cfg.socket), 1, acc["socket_cpu_s"])
    acc["socket_s"] += t
    acc["socket"].append({"seed": seed, **socket_errors(sock, scene)})
    # the first run sees the frame cold (no prior, the "first" figures); the next ones get the
    # previous result's cable, as the node has it at 30 Hz (continuity)
    cable = None
    for i in range(repeat):
        prior = cable.cable_2d if cable is not None else None
        cpu: list[float] = []
        if steps is not None:
            steps.frame("first" if i == 0 else "tracked")
        t, cable = _timed(
            lambda p=prior: extract_cable_cloud(scene.wrist, detector, cfg.cable, p),
            1,
            cpu,
            acc["cable_thread_cpu_s"],
        )
        acc["cable_s"] += t
        acc["cable_cpu_s"] += cpu
        if i == 0:
            acc["cable_first_cpu_s"] += cpu
    acc["cable"].append({"seed": seed, **cable_errors(cable, scene, d_max_m)})
    if cable.found:
        half = cfg.cable.passthrough_half_m
        t, pts = _timed(
            lambda: open3d_route(scene.wrist, cable.center_m, half, cfg.cable.dark_max_gray), repeat
        )
        acc["o3d_s"] += t
        o3d_est = CableEstimate(found=len(pts) > 0, points_m=pts.astype(np.float32))
        acc["o3d"].append(cable_errors(o3d_est, scene, d_max_m))


def _one_held_scene(i, cfg, detector, repeat, acc, steps=None) -> None:
    from service.perception.cable_cloud import extract_cable_cloud
    from service.perception.node import held_cloud, mask_arm
    from service.perception.self_filter import SelfFilter
    from sim.harness.perception_truth import make_held_scene

    seed, cable = i // 2, ("power", "hdmi")[i % 2]
    scene = make_held_scene(seed, cable)
    if scene is None:
        progress(f"held scene {seed} ({cable}): skipped: the scripted grasp did not hold it")
        return
    sf, est, prior = SelfFilter(), None, None
    for _ in range(repeat):
        cpu: list[float] = []
        if steps is not None:
            steps.frame("held")
        _, frame = _timed(
            lambda: mask_arm(
                scene.wrist, sf, scene.q_rad, True, scene.T_world_ee, cfg.cable.dark_max_gray
            ),
            1,
            acc["held_mask_cpu_s"],
        )
        _, est = _timed(
            lambda p=prior, f=frame: extract_cable_cloud(
                f, detector, cfg.cable, p, scene.T_world_ee
            ),
            1,
            cpu,
        )
        acc["held_cable_cpu_s"] += cpu
        acc["held_total_cpu_s"].append(acc["held_mask_cpu_s"][-1] + cpu[0])
        prior = est.cable_2d
    est = held_cloud(est, cfg.cable)
    out = {"seed": seed, "cable": cable, "found": est.found, "reason": est.reason}
    if est.found:
        tip = scene.T_world_plug_tip[:3, 3]
        out["plug_tip_error_mm"] = 1000 * float(np.linalg.norm(est.plug.tip_m - tip))
    acc["held"].append(out)


def _stats(x, scale=1.0) -> dict:
    a = np.asarray(x, dtype=float) * scale
    if a.size == 0:
        return {"n": 0}
    return {
        "n": int(a.size),
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "min": float(a.min()),
    }


def summarize(acc: dict) -> dict:
    sock = [s for s in acc["socket"] if s["found"]]
    cab = [c for c in acc["cable"] if c["found"]]
    o3d = [c for c in acc["o3d"] if c["found"]]
    return {
        "scenes": len(acc["socket"]),
        "socket_ms": _stats(acc["socket_s"], 1e3),
        "cable_ms": _stats(acc["cable_s"], 1e3),
        "open3d_route_ms": _stats(acc["o3d_s"], 1e3),
        "socket_cpu_ms": _stats(acc["socket_cpu_s"], 1e3),
        "cable_cpu_ms": _stats(acc["cable_cpu_s"], 1e3),
        "cable_thread_cpu_ms": _stats(acc["cable_thread_cpu_s"], 1e3),
        "cable_first_cpu_ms": _stats(acc["cable_first_cpu_s"], 1e3),
        "socket_found": len(sock),
        "socket_center_error_mm": _stats([s["center_error_mm"] for s in sock]),
        "socket_normal_error_deg": _stats([s["normal_error_deg"] for s in sock]),
        "cable_found": len(cab),
        "cable_within_1cm": _stats([c["within_1cm"] for c in cab]),
        "cable_coverage": _stats([c["coverage"] for c in cab]),
        "cable_points": _stats([c["points"] for c in cab]),
        "plug_found": sum(c["plug_found"] for c in cab),
        "plug_tip_error_mm": _stats([c["plug_tip_error_mm"] for c in cab if c["plug_found"]]),
        "plug_axis_error_deg": _stats([c["plug_axis_error_deg"] for c in cab if c["plug_found"]]),
        "open3d_within_1cm": _stats([c["within_1cm"] for c in o3d]),
        "open3d_points": _stats([c["points"] for c in o3d]),
        "held_scenes": len(acc["held"]),
        "held_found": sum(h["found"] for h in acc["held"]),
        "held_mask_cpu_ms": _stats(acc["held_mask_cpu_s"], 1e3),
        "held_cable_cpu_ms": _stats(acc["held_cable_cpu_s"], 1e3),
        "held_total_cpu_ms": _stats(acc["held_total_cpu_s"], 1e3),
        "held_plug_tip_error_mm": _stats(
            [h["plug_tip_error_mm"] for h in acc["held"] if h["found"]]
        ),
        "not_found": [s for s in acc["socket"] + acc["cable"] + acc["held"] if not s["found"]],
        "targets": TARGETS,
    }


def _row(name, st, target="", key="median"):
    if not st.get("n"):
        return [name, "-", "-", "-", target]
    return [name, f"{st[key]:.3f}", f"{st['p99']:.3f}", f"{st['max']:.3f}", target]


def report(s: dict) -> str:
    rows = [
        _row("cable stage [ms]", s["cable_ms"], "median <= 5"),
        _row("cable stage CPU [ms]", s["cable_cpu_ms"], "(process CPU)"),
        _row("cable stage thread CPU [ms]", s["cable_thread_cpu_ms"], "(this thread)"),
        _row("  first frame, no prior", s["cable_first_cpu_ms"], "(process CPU)"),
        _row("open3d route [ms]", s["open3d_route_ms"], "(comparison)"),
        _row("socket stage [ms]", s["socket_ms"], "<= 50"),
        _row("socket stage CPU [ms]", s["socket_cpu_ms"], "(process CPU)"),
        _row("socket centre error [mm]", s["socket_center_error_mm"], "< 5 each"),
        _row("socket normal error [deg]", s["socket_normal_error_deg"], "< 2 each"),
        _row("cable within 1 cm (share)", s["cable_within_1cm"], ">= 0.95"),
        _row("open3d within 1 cm (share)", s["open3d_within_1cm"], "(comparison)"),
        _row("coverage plug..d_max (share)", s["cable_coverage"], ""),
        _row("plug tip error [mm]", s["plug_tip_error_mm"], "(visible surface)"),
        _row("plug axis error [deg]", s["plug_axis_error_deg"], ""),
        _row("held: mask_arm CPU [ms]", s["held_mask_cpu_ms"], "(process CPU)"),
        _row("held: cable stage CPU [ms]", s["held_cable_cpu_ms"], "(process CPU)"),
        _row("held: both CPU [ms]", s["held_total_cpu_ms"], "(process CPU)"),
        _row("held: plug tip error [mm]", s["held_plug_tip_error_mm"], ""),
    ]
    head = (
        f"{s['scenes']} scenes: socket found {s['socket_found']}, cable found "
        f"{s['cable_found']}, plug identified {s['plug_found']}; held: {s['held_found']}/"
        f"{s['held_scenes']} found with the plug"
    )
    return head + "\n" + table(["figure", "median", "p99", "max", "target"], rows)


def steps_report(steps_ms: dict) -> str:
    """The steps' medians per frame kind as a table (`service.bench.perception_steps`)."""
    names = [name for name, _, _ in steps_ms["tracked"] + steps_ms["first"] + steps_ms["held"]]
    names = list(dict.fromkeys(names))
    by = {k: {name: ms for name, ms, _ in v} for k, v in steps_ms.items()}
    rows = [[n] + [f"{by[k][n]:.3f}" if n in by[k] else "-" for k in by] for n in names]
    head = "cable stage per step, thread CPU per frame, median [ms] (steps include inner ones)"
    return head + "\n" + table(["step", "tracked", "first frame", "held"], rows)


def run(args: argparse.Namespace) -> int:
    import cv2

    from service.bench.perception_steps import StepTimer
    from service.config import ServiceConfig
    from service.perception import skeleton
    from service.perception.detectors import make_detector

    if args.scenes < 1 or args.repeat < 1 or args.held < 0:
        progress(
            f"--scenes and --repeat must be >= 1 and --held >= 0, got {args.scenes}, "
            f"{args.repeat} and {args.held}"
        )
        return 2
    cv2.setNumThreads(max(1, args.threads))
    cfg = ServiceConfig()
    d_max_m = cfg.modeling.profiles["power"].d_max_m
    detector = make_detector(cfg.perception.detector)
    skeleton.warm_up()  # compiled or cached kernels, as the node does before its first frame
    acc: dict[str, list[Any]] = {
        k: []
        for k in (
            "socket_s",
            "cable_s",
            "o3d_s",
            "socket_cpu_s",
            "cable_cpu_s",
            "cable_first_cpu_s",
            "cable_thread_cpu_s",
            "socket",
            "cable",
            "o3d",
            "held_mask_cpu_s",
            "held_cable_cpu_s",
            "held_total_cpu_s",
            "held",
        )
    }
    steps = StepTimer() if args.steps else None
    with steps if steps is not None else contextlib.nullcontext():
        for seed in range(args.scenes):
            try:
                _one_scene(seed, cfg.perception, detector, max(1, args.repeat), d_max_m, acc, steps)
            except Exception as e:  # a scenario the simulator cannot build is reported, not fatal
                progress(f"seed {seed}: skipped: {type(e).__name__}: {e}")
            if (seed + 1) % 10 == 0:
                progress(f"{seed + 1}/{args.scenes} scenes")
        for i in range(args.held):
            try:
                _one_held_scene(i, cfg.perception, detector, max(1, args.repeat), acc, steps)
            except Exception as e:  # as above
                progress(f"held scene {i}: skipped: {type(e).__name__}: {e}")
    summary = summarize(acc)
    if steps is not None:
        summary["steps_ms"] = {k: steps.summary(k) for k in ("tracked", "first", "held")}
    print(report(summary))
    if steps is not None:
        print(steps_report(summary["steps_ms"]))
    write_json(
        args.json,
        {"summary": summary, "socket": acc["socket"], "cable": acc["cable"], "held": acc["held"]},
    )
    ok = (
        summary["socket_found"] == summary["scenes"]
        and summary["cable_found"] == summary["scenes"]
        and summary["held_found"] == summary["held_scenes"]
    )
    return 0 if ok else 1
