"""`cableplug bench sim`: how fast the simulator is, on the world's own scenes.

Three figures, each median and p99 (plus max):

1. Camera frame pairs: the world's scene (arm moving, cable held) rendered by both cameras
   with noise (``sim.render_sensor.CameraSensor``), timed by ``service.bench.render.time_cameras``.
   Budget 15 ms per pair.
2. World step (arm, gripper, sockets, rod update) while the arm pulls the held cable out of its
   socket and swings it: the step the world takes at 200 Hz of simulated time. Budget 2 ms.
3. The largest clock speed factor at which the world keeps up: for each speed of ``--speeds``,
   the world coroutine runs on a ``ScaledClock(speed)`` for ``--seconds`` of real time, with a
   100 Hz command coroutine (as the control loop) and, unless ``--no-cameras``, both sim cameras
   read at 30 Hz. It keeps up when it achieved >= 95 % of its 200 Hz step rate in simulated
   time (and the cameras >= 90 % of 30 Hz).

Figures are wall time: this machine is shared, so the load average is printed alongside.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import time

import numpy as np

from service.bench.render import add_scene_arg, stats_ms, time_cameras
from service.cli.output import add_json_arg, progress, table, write_json
from service.clock import ScaledClock
from sim.config import SimConfig
from sim.render_sensor import CameraSensor
from sim.scenario import Scenario, make_world
from sim.scripted import place_at_grasp, qdot_for_twist, run_for

BUDGET_PAIR_MS = 15.0
BUDGET_STEP_MS = 2.0


def held_world(seed: int, cable: str, clock=None, scene: str = "cluttered"):
    """A world of ``seed`` with the cable grasped 22 cm from the tip (the arm placed by IK)."""
    scenario = Scenario.from_seed(seed, cable, "middle", SimConfig(scene=scene))
    world = make_world(scenario, clock)
    place_at_grasp(world, 0.22)
    world.command_gripper(True)
    run_for(world, 0.5)
    return scenario, world


def swing(t_s: float) -> np.ndarray:
    """The benchmark's end-effector twist at time t: out of the socket, then side to side."""
    return np.array(
        [0.03 * np.sin(1.5 * t_s), 0.02 if t_s < 2.0 else 0.0, 0.01 * np.cos(1.5 * t_s), 0, 0, 0]
    )


def time_steps(world, steps: int) -> list[float]:
    """Durations [s] of ``steps`` world steps, commands renewed every 10 ms (untimed)."""
    out = []
    for k in range(steps):
        if k % 2 == 0:
            t = swing(world.time_ns / 1e9)
            world.command_velocity(qdot_for_twist(world, t[:3], t[3:]), world.time_ns)
        t0 = time.perf_counter()
        world.step(0.005)
        out.append(time.perf_counter() - t0)
    return out


async def _keeps_up(
    seed: int, cable: str, speed: float, seconds: float, cameras: bool, scene: str
) -> dict:
    from service.clock import Rate
    from sim.drivers import SimCamera

    clock = ScaledClock(speed)
    scenario, world = held_world(seed, cable, clock, scene)
    frames = {"wrist": 0, "head": 0}

    async def command() -> None:
        rate = Rate(clock, 100.0)
        while True:
            await rate.tick()
            t = swing(world.time_ns / 1e9)
            world.command_velocity(qdot_for_twist(world, t[:3], t[3:]), world.time_ns)

    async def read(cam_model) -> None:
        async with SimCamera(world, cam_model, clock) as cam:
            while True:
                await cam.next_frame()
                frames[cam_model.name] += 1

    world.time_ns = clock.now_ns()
    tasks = [asyncio.create_task(world.run()), asyncio.create_task(command())]
    if cameras:
        tasks += [
            asyncio.create_task(read(scenario.wrist)),
            asyncio.create_task(read(scenario.head)),
        ]
    t0_ns, steps0 = clock.now_ns(), world.steps
    await asyncio.sleep(seconds)
    sim_s = (clock.now_ns() - t0_ns) / 1e9
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    step_hz = (world.steps - steps0) / sim_s
    cam_hz = min(frames.values()) / sim_s if cameras else None
    ok = step_hz >= 0.95 * world.rate_hz and (cam_hz is None or cam_hz >= 0.9 * 30.0)
    return {
        "speed": speed,
        "sim_s": sim_s,
        "step_hz": step_hz,
        "camera_hz": cam_hz,
        "keeps_up": bool(ok),
    }


def run(args: argparse.Namespace) -> int:
    load0 = os.getloadavg()[0]
    progress(
        f"world steps and frame pairs, seed {args.seed}, {args.cable}, {args.scene} scene "
        f"(load {load0:.2f})"
    )
    scenario, world = held_world(args.seed, args.cable, scene=args.scene)
    steps = time_steps(world, args.steps)
    sensors = [CameraSensor(scenario.wrist), CameraSensor(scenario.head)]

    def scene_at(i: int):
        time_steps(world, 7)  # ~30 Hz of world time between frames
        return world.scene_geometry()

    cams = time_cameras(scene_at, sensors, args.frames)
    result = {
        "seed": args.seed,
        "cable": args.cable,
        "scene": args.scene,
        "load_average_1min": load0,
        "world_step": stats_ms(steps),
        "pair": cams["pair"]["wall"],
        "wrist": cams["wrist"]["wall"],
        "head": cams["head"]["wall"],
        "speeds": [],
    }
    for speed in args.speeds:
        progress(f"clock speed {speed:g}x for {args.seconds:g} s")
        r = asyncio.run(
            _keeps_up(args.seed, args.cable, speed, args.seconds, args.cameras, args.scene)
        )
        result["speeds"].append(r)
    good = [r["speed"] for r in result["speeds"] if r["keeps_up"]]
    result["max_speed_keeping_up"] = max(good) if good else None
    _print(result)
    write_json(args.json, result)
    return 0


def _print(r: dict) -> None:
    rows = [
        [name, r[key]["median_ms"], r[key]["p99_ms"], r[key]["max_ms"], budget]
        for name, key, budget in (
            ("world step", "world_step", BUDGET_STEP_MS),
            ("camera pair", "pair", BUDGET_PAIR_MS),
            ("  wrist", "wrist", ""),
            ("  head", "head", ""),
        )
    ]
    print(table(["[ms]", "median", "p99", "max", "budget"], rows))
    rows = [
        [
            s["speed"],
            s["step_hz"],
            s["camera_hz"] if s["camera_hz"] is not None else "-",
            "yes" if s["keeps_up"] else "no",
        ]
        for s in r["speeds"]
    ]
    print(table(["clock speed", "world steps [Hz, sim]", "camera [Hz, sim]", "keeps up"], rows))
    print(
        f"largest speed keeping up: {r['max_speed_keeping_up']} "
        f"(load average {r['load_average_1min']:.2f} on {os.cpu_count()} cores)"
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sim",
        help="time the simulator: world step, camera pairs, largest clock speed it keeps up with",
    )
    p.add_argument("--seed", type=int, default=0, help="scenario seed (default 0)")
    p.add_argument("--cable", choices=("power", "hdmi"), default="power")
    add_scene_arg(p)
    p.add_argument("--steps", type=int, default=1000, help="timed world steps (default 1000)")
    p.add_argument("--frames", type=int, default=60, help="timed frame pairs (default 60)")
    p.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=[1, 2, 4, 8],
        help="clock speed factors to try (default 1 2 4 8)",
    )
    p.add_argument("--seconds", type=float, default=2.0, help="real seconds per speed (default 2)")
    p.add_argument(
        "--no-cameras",
        dest="cameras",
        action="store_false",
        help="speed test of the world alone (no camera reads)",
    )
    add_json_arg(p)
    p.set_defaults(func=run)
