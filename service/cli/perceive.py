"""`cableplug perceive socket|cable`: run a perception stage on recorded images.

    cableplug perceive socket --color C.png --depth D.png --depth-scale 0.001 \\
        --fx 525 --fy 525 --cx 319.5 --cy 239.5 [--T-world-camera 16 numbers] --json
    cableplug perceive cable --color C.png [--depth D.png --depth-scale S] --fx --fy --cx --cy \
        [--out-points P.npy] [--out-mask M.png] [--overlay O.png] --json

The depth PNG is uint16, metres = value × depth-scale (0: no return). Without --depth (cable
only) the image stages run alone: the cable's pixels, no cloud. --out-mask writes the chosen
cable's pixels (uint8 0/255, the image's size); --overlay the image with the chosen cable and
every rejected candidate with the reason it lost. Results are in world when
--T-world-camera (row-major 4x4) is given, else in the camera's optical frame (x right, y down,
z forward); then the wall-verticality rule of the socket stage is off (nothing is "vertical" in
a camera frame). Exit code: 0 found, 1 not found, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from drivers.protocol import Intrinsics, RGBDFrame
from service.cli.common import add_config_arg, load_or_exit


class InputError(ValueError):
    """An image or option that cannot be used; the message says what was expected."""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("perceive", help="run a perception stage on recorded images")
    stages = p.add_subparsers(dest="stage", required=True)
    sock = stages.add_parser("socket", help="the target socket's pose (paper III-A)")
    cable = stages.add_parser("cable", help="the cable's point cloud (paper III-B)")
    for sp, depth_required in ((sock, True), (cable, False)):
        _image_args(sp, depth_required)
        sp.add_argument("--json", action="store_true", help="print one JSON object")
    cable.add_argument("--out-points", metavar="P.npy", help="write the points (N x 3 float32)")
    cable.add_argument("--out-mask", metavar="M.png", help="write the cable's pixels (0/255)")
    cable.add_argument(
        "--overlay", metavar="O.png", help="write the image with the chosen and rejected curves"
    )
    cable.add_argument(
        "--detector", choices=["classical", "yolo"], help="override [perception.detector] kind"
    )
    cable.add_argument("--model", metavar="M.onnx", help="YOLO ONNX model (with --detector yolo)")
    sock.set_defaults(func=run_socket)
    cable.set_defaults(func=run_cable)


def _image_args(p: argparse.ArgumentParser, depth_required: bool) -> None:
    add_config_arg(p)
    p.add_argument(
        "--color", required=True, metavar="C.png", help="color image (any OpenCV format)"
    )
    extra = "" if depth_required else " (without it: the image stages alone)"
    p.add_argument(
        "--depth", required=depth_required, metavar="D.png", help="uint16 depth PNG" + extra
    )
    p.add_argument(
        "--depth-scale", type=float, required=depth_required, metavar="S", help="metres per unit"
    )
    for name in ("fx", "fy", "cx", "cy"):
        p.add_argument(f"--{name}", type=float, required=True, help="intrinsics [px]")
    p.add_argument(
        "--T-world-camera",
        dest="T_world_camera",
        type=float,
        nargs=16,
        metavar="T",
        help="camera pose in world, 16 numbers, row-major",
    )


def load_color(args: argparse.Namespace) -> np.ndarray:
    """The RGB uint8 image of --color (InputError when it cannot be read)."""
    import cv2

    bgr = cv2.imread(args.color, cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"--color: cannot read an image from {args.color!r}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def load_frame(args: argparse.Namespace) -> RGBDFrame:
    """The RGBDFrame of the image options (InputError when they cannot be used)."""
    import cv2

    rgb = load_color(args)
    if args.depth is None or args.depth_scale is None:
        raise InputError("--depth and --depth-scale go together")
    raw = cv2.imread(args.depth, cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise InputError(f"--depth: cannot read an image from {args.depth!r}")
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise InputError(
            f"--depth: expected a single-channel uint16 PNG, got {raw.dtype} with shape {raw.shape}"
        )
    if not (np.isfinite(args.depth_scale) and args.depth_scale > 0):
        raise InputError(f"--depth-scale must be > 0, got {args.depth_scale}")
    T = np.eye(4) if args.T_world_camera is None else np.asarray(args.T_world_camera).reshape(4, 4)
    h, w = rgb.shape[:2]
    if raw.shape != (h, w):
        raise InputError(f"--depth is {raw.shape[1]}x{raw.shape[0]}, --color is {w}x{h}")
    k = Intrinsics(w, h, args.fx, args.fy, args.cx, args.cy)
    depth = raw.astype(np.float32) * np.float32(args.depth_scale)
    return RGBDFrame(rgb, depth, k, T, 0, 0, "camera")


def _vec(v) -> list[float] | None:
    return None if v is None else [float(x) for x in np.asarray(v).reshape(-1)]


def socket_result(args: argparse.Namespace) -> dict:
    from schemas.geometry import quat_xyzw_from_matrix
    from service.perception.socket_pose import estimate_socket_pose

    cfg = load_or_exit(args.config).perception.socket
    if args.T_world_camera is None:
        cfg = cfg.model_copy(update={"wall_max_tilt_deg": 90.0})
    est = estimate_socket_pose(load_frame(args), cfg)
    T = est.T_world_socket
    return {
        "found": est.found,
        "reason": est.reason,
        "frame": "world" if args.T_world_camera is not None else "camera",
        "position_m": _vec(T[:3, 3]) if T is not None else None,
        "normal": _vec(est.normal),
        "quat_xyzw": _vec(quat_xyzw_from_matrix(T[:3, :3])) if T is not None else None,
        "position_on_plane_m": _vec(est.position_on_plane_m),
        "pixel": _vec(est.pixel_uv),
        "radius_px": est.radius_px,
        "depth_m": est.depth_m,
        "confidence": est.confidence,
        "inlier_ratio": est.inlier_ratio,
        "candidates": [
            {
                "pixel": list(c.pixel_uv),
                "radius_px": c.radius_px,
                "score": c.score,
                "reason": c.reason,
            }
            for c in est.candidates[:8]
        ],
    }


def cable_result(args: argparse.Namespace) -> dict:
    from service.perception.cable_cloud import extract_cable_cloud
    from service.perception.cable_instances import find_cable
    from service.perception.detectors import make_detector

    cfg = load_or_exit(args.config).perception
    det_cfg = cfg.detector
    if args.detector or args.model:
        update = {k: v for k, v in (("kind", args.detector), ("model_path", args.model)) if v}
        try:
            det_cfg = det_cfg.model_validate({**det_cfg.model_dump(), **update})
        except ValueError as e:  # pydantic's ValidationError is a ValueError
            raise InputError(f"--detector/--model: {e.errors()[0]['msg']}") from None
    if args.depth is None:
        if det_cfg.kind != "classical":
            raise InputError("without --depth only the classical detector runs (image stages)")
        if args.out_points:
            raise InputError("--out-points needs --depth (a cloud needs depth)")
        color = load_color(args)
        choice = find_cable(color, det_cfg)
        _write_images(args, color, choice)
        return {"found": choice.found, "reason": choice.reason, "frame": "image"} | _image_part(
            choice
        )
    frame = load_frame(args)
    est = extract_cable_cloud(frame, make_detector(det_cfg), cfg.cable)
    n = 0 if est.points_m is None else len(est.points_m)
    if args.out_points:
        np.save(args.out_points, est.points_m if n else np.zeros((0, 3), np.float32))
    if est.choice is not None:
        _write_images(args, frame.color, est.choice)
    elif args.out_mask or args.overlay:
        raise InputError("--out-mask/--overlay need the classical detector")
    plug = est.plug
    return {
        "found": est.found,
        "reason": est.reason,
        "frame": "world" if args.T_world_camera is not None else "camera",
        "box_uv": _vec(est.box_uv),
        "box_score": est.box_score,
        "center_pixel": _vec(est.center_pixel_uv),
        "center_m": _vec(est.center_m),
        "point_count": n,
        "points_file": args.out_points,
        "plug_tip_m": _vec(plug.tip_m) if plug else None,
        "plug_direction": _vec(plug.direction) if plug else None,
    } | (_image_part(est.choice) if est.choice is not None else {})


def _image_part(choice) -> dict:
    """The image stages' figures: the chosen cable and the candidates with their reasons."""
    c = choice.chosen if choice.found else None
    return {
        "cable_pixels": None
        if c is None
        else {
            "polarity": c.polarity,
            "length_px": round(c.length_px, 1),
            "width_px": round(c.width_px, 2),
            "depth_m": c.depth_m,
        },
        "candidates": [
            {
                "polarity": k.polarity,
                "length_px": round(k.length_px, 1),
                "width_px": round(k.width_px, 2),
                "turn_deg": round(k.turn_deg, 1),
                "reason": k.reason or ("chosen" if k is c else "runner-up"),
            }
            for k in sorted(choice.candidates, key=lambda k: -k.length_px)[:12]
        ],
    }


def _write_images(args: argparse.Namespace, color: np.ndarray, choice) -> None:
    import cv2

    from service.perception.overlay import draw_choice

    if args.out_mask and not cv2.imwrite(args.out_mask, choice.full_mask(color)):
        raise InputError(f"--out-mask: cannot write {args.out_mask!r}")
    if args.overlay:
        img = cv2.cvtColor(draw_choice(color, choice), cv2.COLOR_RGB2BGR)
        if not cv2.imwrite(args.overlay, img):
            raise InputError(f"--overlay: cannot write {args.overlay!r}")


def _report(result: dict, as_json: bool) -> int:
    if as_json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            if key != "candidates":
                print(f"{key}: {value}")
    return 0 if result["found"] else 1


def _guarded(fn, args: argparse.Namespace) -> int:
    from service.perception.detectors import DetectorError

    try:
        return _report(fn(args), args.json)
    except (InputError, DetectorError, OSError) as e:
        print(f"cableplug perceive: {e}", file=sys.stderr)
        return 2


def run_socket(args: argparse.Namespace) -> int:
    return _guarded(socket_result, args)


def run_cable(args: argparse.Namespace) -> int:
    return _guarded(cable_result, args)
