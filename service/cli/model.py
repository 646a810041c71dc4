"""`cableplug model fit`: the cable model of a saved cloud, offline (no bus, no service).

    cableplug model fit --points P.npy [--profile power|hdmi] [--samples N] [--config FILE]
                        [--plug-position X Y Z] [--camera-position X Y Z] [--json]

P.npy holds an (N, 3) array of world points [m] (the plug's removed), as ``numpy.save`` writes
it. Prints the model (JSON with --json: valid, reason, a, b, samples_m, tip, grasp,
residual_rms_m, ...). Exit status: 0 valid model, 1 invalid model (the reason says why),
2 the file or the arguments cannot be used.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from service.cli.common import add_config_arg, load_or_exit


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("model", help="the cable model offline (paper III-C, III-D)")
    sub = p.add_subparsers(dest="model_cmd", required=True, metavar="fit")
    f = sub.add_parser("fit", help="fit the two-plane model to a saved (N, 3) cloud")
    f.add_argument("--points", required=True, metavar="P.npy", help="(N, 3) world points [m]")
    f.add_argument("--profile", help="cable profile (default: the config's, 'power')")
    f.add_argument("--samples", type=int, metavar="N", help="sample count (default: config, 10)")
    f.add_argument(
        "--plug-position",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="the plug's tip as perception measured it (world, m), if known",
    )
    f.add_argument(
        "--camera-position",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="where the camera saw the points from (world, m): samples moved to the axis",
    )
    f.add_argument("--json", action="store_true", help="print the model as JSON")
    add_config_arg(f)
    f.set_defaults(func=fit_main)


def load_points(path: str) -> np.ndarray:
    """The (N, 3) array in ``path``; ValueError with what was expected and what came."""
    try:
        arr = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except (OSError, ValueError, EOFError) as e:
        raise ValueError(f"{path}: not a .npy array file: {e}") from None
    if isinstance(arr, np.lib.npyio.NpzFile):
        raise ValueError(f"{path}: an .npz archive, expected one (N, 3) array in a .npy file")
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.dtype.kind not in "fiu":
        raise ValueError(
            f"{path}: expected an (N, 3) array of numbers, got {arr.shape} {arr.dtype}"
        )
    return arr


def fit_main(args: argparse.Namespace) -> int:
    from service.modeling.model import fit_cable, to_json

    cfg = load_or_exit(args.config).modeling
    if args.samples is not None:
        if not 3 <= args.samples <= 500:
            print(
                f"cableplug model fit: --samples must be in 3..500, got {args.samples}",
                file=sys.stderr,
            )
            return 2
        cfg = cfg.model_copy(update={"sample_count": args.samples})
    if args.profile is not None and args.profile not in cfg.profiles:
        print(
            f"cableplug model fit: unknown --profile {args.profile!r}, expected one of "
            f"{sorted(cfg.profiles)}",
            file=sys.stderr,
        )
        return 2
    try:
        points = load_points(args.points)
    except ValueError as e:
        print(f"cableplug model fit: {e}", file=sys.stderr)
        return 2
    result = to_json(fit_cable(points, cfg, args.profile, args.plug_position, args.camera_position))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(_summary(result))
    return 0 if result["valid"] else 1


def _summary(r: dict) -> str:
    lines = [f"valid: {r['valid']}" + (f" ({r['reason']})" if r["reason"] else "")]
    lines.append("a: " + ", ".join(f"{v:.4f}" for v in r["a"]) + "   (x = a0 + a1 y + a2 y²)")
    lines.append("b: " + ", ".join(f"{v:.4f}" for v in r["b"]) + "   (z = b0 + b1 y + b2 y²)")
    lines.append(
        f"residual RMS: {r['residual_rms_m'] * 1000:.2f} mm over {r['point_count']} points"
    )
    if r["tip"]:
        lines.append(f"cable_tip: {_fmt(r['tip'])}")
    if r["grasp"]:
        g = r["grasp"]
        lines.append(f"grasp: sample {g['index']} at d_s {g['arc_length_m']:.3f} m, {_fmt(g)}")
    return "\n".join(lines)


def _fmt(pose: dict) -> str:
    p, q = pose["position_m"], pose["quat_xyzw"]
    return (
        "position_m ("
        + ", ".join(f"{v:.4f}" for v in p)
        + ") quat_xyzw ("
        + ", ".join(f"{v:.4f}" for v in q)
        + ")"
    )
