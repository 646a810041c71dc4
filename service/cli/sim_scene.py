"""`cableplug sim scene --seed S [--cable C] [--initial I] [--scene K] --out DIR`: look at a
scenario (``--scene cluttered``: in its cluttered room).

Builds the scenario's world (``sim.scenario``), renders both cameras once with their noise and
writes ``DIR/wrist_color.png``, ``DIR/wrist_depth.png`` (uint16 millimetres, 0 = no return),
the same for ``head``, and ``DIR/scene.json``: the scenario's sockets, anchor, the true
centerline and plug tip (the simulator's truth, for people and tests, never for the service).
A helper of ``service.cli.sim`` (no ``register``: it is a subcommand of ``cableplug sim``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("scene", help="render a scenario's two camera images to PNG files")
    p.add_argument("--seed", type=int, default=0, help="scenario seed (default 0)")
    p.add_argument("--cable", choices=("power", "hdmi"), default="power")
    p.add_argument("--initial", choices=("left", "middle", "right", "random"), default="middle")
    p.add_argument("--scene", choices=("clean", "cluttered"), default="clean")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.set_defaults(func=run_scene)


def run_scene(args: argparse.Namespace) -> int:
    import cv2

    from sim.config import SimConfig
    from sim.render_sensor import CameraSensor, CaptureStatus
    from sim.scenario import Scenario, ScenarioError, make_world

    try:
        scenario = Scenario.from_seed(
            args.seed, args.cable, args.initial, SimConfig(scene=args.scene)
        )
        world = make_world(scenario)
    except ScenarioError as e:
        print(f"cableplug sim scene: {e}")
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scene = world.scene_geometry()
    for cam in (scenario.wrist, scenario.head):
        cap = CameraSensor(cam).capture(scene)
        if cap.status is not CaptureStatus.DELIVERED or cap.color is None or cap.depth_m is None:
            continue
        cv2.imwrite(str(out / f"{cam.name}_color.png"), cap.color[:, :, ::-1])
        depth_mm = np.nan_to_num(cap.depth_m * 1000.0).clip(0, 65535).astype(np.uint16)
        cv2.imwrite(str(out / f"{cam.name}_depth.png"), depth_mm)
    truth = world.truth()
    info = {
        "seed": scenario.seed,
        "cable": scenario.cable,
        "initial": scenario.initial,
        "scene": scenario.scene,
        "wall_y_m": scenario.wall_y_m,
        "source_m": scenario.source_m.tolist(),
        "target_m": scenario.target_m.tolist(),
        "anchor_m": scenario.anchor_m.tolist(),
        "centerline_m": truth.centerline_m.tolist(),
        "plug_tip_m": truth.plug_tip_m.tolist(),
    }
    (out / "scene.json").write_text(json.dumps(info, indent=1))
    print(
        f"wrote {out}/wrist_color.png, wrist_depth.png, head_color.png, head_depth.png, scene.json"
    )
    return 0
