"""`cableplug bench render`: time the simulated cameras, both per frame pair and per stage.

Each frame builds a new `SceneGeometry` (the cable sways, as the world's would; in a cluttered
room unless ``--scene clean``), then every
camera's `CameraSensor.capture` renders it (ideal image: cached static layer + capsules) and
applies sensor noise and faults. Figures are milliseconds, median and p99 over the frames, both
wall time (what a 30 Hz loop sees, inflated when other processes share the cores) and the
process's CPU time (the work itself, OpenCV's worker threads included), and the minimum (the
nearest to an idle machine). Since this machine is shared, the load average and the slowdown of
a fixed numpy workload (median / best, before and after the run) are printed alongside.

`time_cameras` is the reusable part: ``cableplug bench sim`` times the world's own scenes with it.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from service.cli.output import add_json_arg, progress, table, write_json
from sim.camera import (
    D435_DISPARITY_STEP_PER_M,
    D435_NOISE,
    KINECT_DISPARITY_STEP_PER_M,
    KINECT_NOISE,
    NO_NOISE,
    head_camera,
    wrist_camera,
)
from sim.render_example import example_scene
from sim.render_scene import SceneGeometry
from sim.render_sensor import CameraSensor

BUDGET_PAIR_MS = 15.0
SCENES = ("clean", "cluttered")


def add_scene_arg(p: argparse.ArgumentParser) -> None:
    """``--scene clean|cluttered`` (benchmarks: cluttered unless asked; clean is the paper's)."""
    p.add_argument(
        "--scene",
        choices=SCENES,
        default="cluttered",
        help="cluttered (default: furniture, second cable, lamp, exposure, realistic depth) or "
        "clean (the paper's uniform wall)",
    )


def stats_ms(samples_s: Sequence[float]) -> dict[str, float]:
    """Median, p99, mean, min and max [ms] of durations in seconds."""
    a = np.asarray(samples_s, dtype=float) * 1e3
    return {
        "median_ms": float(np.median(a)),
        "p99_ms": float(np.percentile(a, 99)),
        "mean_ms": float(a.mean()),
        "min_ms": float(a.min()),
        "max_ms": float(a.max()),
    }


def contention(samples: int = 60) -> dict[str, float]:
    """How busy the cores are: a fixed numpy workload about a frame long (200 float32 products
    of 100k elements) timed ``samples`` times; ``slowdown`` = median / min (1.0 when idle)."""
    a = np.ones(100_000, dtype=np.float32)
    times = []
    for _ in range(samples):
        t = time.perf_counter()
        for _ in range(200):
            np.multiply(a, a)
        times.append(time.perf_counter() - t)
    st = stats_ms(times)
    return {
        "reference_median_ms": st["median_ms"],
        "reference_min_ms": st["min_ms"],
        "slowdown": st["median_ms"] / st["min_ms"],
        "load_average_1min": os.getloadavg()[0],
    }


def time_cameras(
    scene_at: Callable[[int], SceneGeometry],
    sensors: Sequence[CameraSensor],
    frames: int,
    warmup: int = 3,
) -> dict[str, dict]:
    """Capture ``frames`` frames of ``scene_at(i)`` with every sensor (after ``warmup`` untimed
    frames, which build the static layers). Returns ``{"pair": {"wall": stats, "cpu": stats},
    <camera name>: {"wall", "cpu", "render_wall", "noise_wall"}}``, stats as `stats_ms`; the
    scene's construction is not timed."""
    for i in range(warmup):
        for s in sensors:
            s.capture(scene_at(i))
    wall: dict[str, list[float]] = {s.camera.name: [] for s in sensors}
    cpu: dict[str, list[float]] = {name: [] for name in wall}
    render: dict[str, list[float]] = {name: [] for name in wall}
    noise: dict[str, list[float]] = {name: [] for name in wall}
    pair_wall, pair_cpu = [], []
    for i in range(frames):
        scene = scene_at(warmup + i)
        w0, c0 = time.perf_counter(), time.process_time()
        for s in sensors:
            w, c = time.perf_counter(), time.process_time()
            s.capture(scene)
            wall[s.camera.name].append(time.perf_counter() - w)
            cpu[s.camera.name].append(time.process_time() - c)
            render[s.camera.name].append(s.last_render_s)
            noise[s.camera.name].append(s.last_noise_s)
        pair_wall.append(time.perf_counter() - w0)
        pair_cpu.append(time.process_time() - c0)
    out: dict[str, dict] = {"pair": {"wall": stats_ms(pair_wall), "cpu": stats_ms(pair_cpu)}}
    for name in wall:
        out[name] = {
            "wall": stats_ms(wall[name]),
            "cpu": stats_ms(cpu[name]),
            "render_wall": stats_ms(render[name]),
            "noise_wall": stats_ms(noise[name]),
        }
    return out


def time_parallel_pairs(
    scene_at: Callable[[int], SceneGeometry], sensors: Sequence[CameraSensor], frames: int
) -> dict[str, float]:
    """Wall time of a frame pair when each camera renders in its own worker thread, as the sim
    drivers do (`asyncio.to_thread`); numpy and OpenCV release the GIL in their loops."""
    times = []
    with ThreadPoolExecutor(max_workers=len(sensors)) as pool:
        for i in range(frames):
            scene = scene_at(i)
            t = time.perf_counter()
            list(pool.map(CameraSensor.capture, sensors, [scene] * len(sensors)))
            times.append(time.perf_counter() - t)
    return stats_ms(times)


def cameras_of(scene: str, noise: bool) -> list[CameraSensor]:
    """Sensors of the default wrist and head cameras with the noise of ``scene``."""
    if not noise:
        return [
            CameraSensor(wrist_camera(noise=NO_NOISE)),
            CameraSensor(head_camera(noise=NO_NOISE)),
        ]
    wrist, head = D435_NOISE, KINECT_NOISE
    if scene == "cluttered":
        wrist = wrist.realistic(D435_DISPARITY_STEP_PER_M)
        head = head.realistic(KINECT_DISPARITY_STEP_PER_M)
    return [CameraSensor(wrist_camera(noise=wrist)), CameraSensor(head_camera(noise=head))]


def compare_real(args: argparse.Namespace) -> int:
    """`--compare-real DIR`: the cable's grey levels and the dark pixels that are not cable, on
    the real frames of DIR and on ``--seeds`` cluttered (or ``--scene``) simulated scenes."""
    from sim.config import SimConfig
    from sim.realism import frame_stats, real_frames_stats, sim_cable_on_wall
    from sim.scenario import Scenario, make_world

    real = real_frames_stats(args.compare_real)
    if not real:
        print(f"cableplug bench render: no PNG frames in {args.compare_real}")
        return 2
    rows, sim_medians, true_medians = [], [], []
    for name, st in real:
        rows.append(["real " + name, st.cable_median_gray, "-", st.wall_p90_gray,
                     st.dark_not_cable_fraction])  # fmt: skip
    for seed in range(args.seeds):
        sc = Scenario.from_seed(seed, "power", "random", SimConfig(scene=args.scene))
        world = make_world(sc)
        scene = world.scene_geometry()
        n_cable = len(world.rod.positions_m) - 2
        for cam in (sc.wrist, sc.head):
            rgb, on_wall = sim_cable_on_wall(scene, cam, range(0, n_cable))
            st = frame_stats(rgb, on_wall)
            sim_medians.append(st.cable_median_gray)
            true_medians.append(st.true_cable_median_gray)
            rows.append([f"sim {args.scene} seed {seed} {cam.name}", st.cable_median_gray,
                         st.true_cable_median_gray, st.wall_p90_gray,
                         st.dark_not_cable_fraction])  # fmt: skip
    print(
        table(
            ["frame", "thin-dark median gray", "true cable on wall", "wall p90", "dark not cable"],
            rows,
        )
    )
    real_med = [st.cable_median_gray for _, st in real if st.cable_median_gray is not None]
    true = [m for m in true_medians if m is not None]
    print(
        f"real frames: cable median gray {min(real_med):.0f}-{max(real_med):.0f} "
        f"(median {np.median(real_med):.0f}); simulated {args.scene} scenes: true cable on a "
        f"wall {min(true):.0f}-{max(true):.0f} (median {np.median(true):.0f}) over "
        f"{len(true)} frames"
    )
    write_json(args.json, {"rows": rows, "scene": args.scene, "seeds": args.seeds})
    return 0


def moved_arm(scene: SceneGeometry, offset_m: float) -> SceneGeometry:
    """``scene`` with its last 7 capsules (the example's arm links and fingers) shifted by
    ``offset_m`` along x and z: every capsule moves, none is drawn from the still background."""
    from dataclasses import replace

    shift = np.zeros_like(scene.capsules_p0)
    shift[-7:] = [offset_m, 0.0, offset_m]
    return replace(
        scene, capsules_p0=scene.capsules_p0 + shift, capsules_p1=scene.capsules_p1 + shift
    )


def run(args: argparse.Namespace) -> int:
    if args.compare_real:
        return compare_real(args)
    sensors = cameras_of(args.scene, args.noise)
    dressed = args.scene == "cluttered"

    def scene_at(i: int) -> SceneGeometry:
        scene = example_scene(
            cable_segments=args.segments, sway_m=0.08 * np.sin(0.2 * i), dressed=dressed
        )
        return moved_arm(scene, 0.02 * np.sin(0.3 * i)) if args.arm_moves else scene

    progress(
        f"rendering {args.frames} frame pairs of {args.segments + 8} capsules, {args.scene} "
        f"scene, {'arm and cable move' if args.arm_moves else 'the cable sways, the arm rests'} "
        f"(load average {os.getloadavg()[0]:.2f})"
    )
    t0 = time.perf_counter()
    before = contention()
    result = time_cameras(scene_at, sensors, args.frames)
    result["pair_threads"] = {"wall": time_parallel_pairs(scene_at, sensors, args.frames)}
    after = contention()
    result["contention"] = {"before": before, "after": after}
    result["load_average_1min"] = os.getloadavg()[0]
    result["frames"] = args.frames
    result["capsules"] = args.segments + 8
    result["scene"] = args.scene
    result["arm_moves"] = args.arm_moves
    result["budget_pair_ms"] = BUDGET_PAIR_MS
    progress(f"done in {time.perf_counter() - t0:.1f} s")
    rows = [
        ["pair (wall)", *_row(result["pair"]["wall"])],
        ["pair (cpu)", *_row(result["pair"]["cpu"])],
        ["pair, 2 threads (wall)", *_row(result["pair_threads"]["wall"])],
    ]
    for s in sensors:
        r = result[s.camera.name]
        rows += [
            [f"{s.camera.name} (wall)", *_row(r["wall"])],
            ["  render", *_row(r["render_wall"])],
            ["  noise+faults", *_row(r["noise_wall"])],
        ]
    print(table(["frames [ms]", "median", "p99", "min", "max"], rows))
    median = result["pair"]["wall"]["median_ms"]
    verdict = "within" if median <= BUDGET_PAIR_MS else "OVER"
    slowdown = 0.5 * (before["slowdown"] + after["slowdown"])
    print(
        f"{args.scene} scene: pair median {median:.1f} ms: {verdict} the "
        f"{BUDGET_PAIR_MS:.0f} ms budget "
        f"(load average {result['load_average_1min']:.2f} on {os.cpu_count()} cores; a fixed "
        f"numpy workload ran {slowdown:.1f}x slower at its median than at its best)"
    )
    write_json(args.json, result)
    return 0


def _row(s: dict[str, float]) -> list[float]:
    return [s["median_ms"], s["p99_ms"], s["min_ms"], s["max_ms"]]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("render", help="time the simulated RGB-D cameras (frame pairs)")
    p.add_argument("--frames", type=int, default=200, help="timed frame pairs (default 200)")
    p.add_argument("--segments", type=int, default=50, help="cable segments (default 50)")
    p.add_argument(
        "--no-noise", dest="noise", action="store_false", help="ideal images only (no sensor noise)"
    )
    add_scene_arg(p)
    p.add_argument(
        "--arm-moves",
        action="store_true",
        help="the arm moves every frame too, the renderer's worst case (by default only the "
        "cable sways and the resting arm is drawn from the still-capsule background)",
    )
    p.add_argument(
        "--compare-real",
        metavar="DIR",
        help="instead of timing: compare the cable's grey levels and the dark pixels that are "
        "not cable on the real frames of DIR (*.png) with --seeds simulated scenes",
    )
    p.add_argument("--seeds", type=int, default=6, help="simulated scenes to compare (default 6)")
    add_json_arg(p)
    p.set_defaults(func=run)
