"""`cableplug perceive socket|cable`: run a perception stage on recorded images.

    cableplug perceive socket --color C.png --depth D.png --depth-scale 0.001 \\
        --fx 525 --fy 525 --cx 319.5 --cy 239.5 [--T-world-camera 16 numbers] --json
    cableplug perceive cable  (same image options) --out-points P.npy --json

The depth PNG is uint16, metres = value × depth-scale (0: no return). Results are in world when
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
    for sp in (sock, cable):
        _image_args(sp)
        sp.add_argument("--json", action="store_true", help="print one JSON object")
    cable.add_argument("--out-points", metavar="P.npy", help="write the points (N x 3 float32)")
    cable.add_argument(
        "--detector", choices=["classical", "yolo"], help="override [perception.detector] kind"
    )
    cable.add_argument("--model", metavar="M.onnx", help="YOLO ONNX model (with --detector yolo)")
    sock.set_defaults(func=run_socket)
    cable.set_defaults(func=run_cable)


def _image_args(p: argparse.ArgumentParser) -> None:
    add_config_arg(p)
    p.add_argument(
        "--color", required=True, metavar="C.png", help="color image (any OpenCV format)"
    )
    p.add_argument("--depth", required=True, metavar="D.png", help="uint16 depth PNG")
    p.add_argument("--depth-scale", type=float, required=True, metavar="S", help="metres per unit")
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


def load_frame(args: argparse.Namespace) -> RGBDFrame:
    """The RGBDFrame of the image options (InputError when they cannot be used)."""
    import cv2

    bgr = cv2.imread(args.color, cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"--color: cannot read an image from {args.color!r}")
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
    h, w = bgr.shape[:2]
    k = Intrinsics(w, h, args.fx, args.fy, args.cx, args.cy)
    depth = raw.astype(np.float32) * np.float32(args.depth_scale)
    return RGBDFrame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), depth, k, T, 0, 0, "camera")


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
    from service.perception.detectors import make_detector

    cfg = load_or_exit(args.config).perception
    det_cfg = cfg.detector
    if args.detector or args.model:
        update = {k: v for k, v in (("kind", args.detector), ("model_path", args.model)) if v}
        try:
            det_cfg = det_cfg.model_validate({**det_cfg.model_dump(), **update})
        except ValueError as e:  # pydantic's ValidationError is a ValueError
            raise InputError(f"--detector/--model: {e.errors()[0]['msg']}") from None
    est = extract_cable_cloud(load_frame(args), make_detector(det_cfg), cfg.cable)
    n = 0 if est.points_m is None else len(est.points_m)
    if args.out_points:
        np.save(args.out_points, est.points_m if n else np.zeros((0, 3), np.float32))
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
        "plug_position_m": _vec(plug.tip_m) if plug else None,
        "plug_direction": _vec(plug.direction) if plug else None,
    }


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
