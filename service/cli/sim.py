"""`cableplug sim ...`: simulator tools. `cableplug sim cable-shape`: check and tune a cable;
`cableplug sim scene`: render a scenario; `cableplug sim serve`: the world as its own process.

`cable-shape` computes the static shape of a cable clamped at the origin under gravity, as the
simulator's cable (``--profile``/``--preset``, or ``--config FILE``'s ``[sim.cable]``, with the
same keys as overrides: ``--ei-nm2``, ``--mass-per-m-kg``, ``--diameter-m``, ``--plug-length-m``,
``--plug-diameter-m``, validated as the configuration is), as the
gripper holds it in the task: the clamp's direction pitched by ``--clamp-pitch-deg`` from the
horizontal (positive up), ``--length-m`` of cable from the clamp, then the profile's rigid plug
(unless ``--no-plug``) and an optional point mass at the plug's tip (the paper's Experiment 3).
Frame: the clamp's; x along its horizontal axis, z up, the cable in the x-z plane; "tip" is the
free end. The rod is the simulator's own (``sim.rod``), so what you see is what the world does.

``--json`` prints ``{"points_m": [[x, y, z], ...], "tip_position_m": [x, y, z],
"tip_angle_rad": a}``, points from the clamp to the tip, the tip angle the direction of the tip
(from the rod towards the free end) above the horizontal. Without it, a summary compared with
the small-deflection Euler-Bernoulli formula (``sim.beam``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from sim.beam import cantilever_with_plug
from sim.cable import PROFILES, CableProfile
from sim.rod import DEFAULT_NODES, Clamp, Rod, RodStatus

#: Default free length: the task's gripper holds the cable ~20 cm behind the plug (d_s 18-30 cm
#: from the plug tip, paper Sec. IV), so cable + plug is the task's cantilever.
DEFAULT_LENGTH_M = 0.20
G = 9.81


def _positive(text: str) -> float:
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _non_negative(text: str) -> float:
    value = _finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _pitch(text: str) -> float:
    value = _finite(text)
    if not -90.0 <= value <= 90.0:
        raise argparse.ArgumentTypeError(f"expected a pitch in [-90, 90] deg, got {text!r}")
    return value


def _nodes(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 3 <= value <= 2000:
        raise argparse.ArgumentTypeError(f"expected a node count in [3, 2000], got {text!r}")
    return value


def profile_from_args(args: argparse.Namespace) -> CableProfile:
    """The cable of the command line: ``--config``'s ``[sim.cable]`` (or ``--profile``'s
    preset) with the given keys replaced, validated as ``[sim.cable]`` is; the free length is
    ``--length-m``. Raises ValueError with the reason."""
    from pydantic import ValidationError

    from sim.config import SimCableConfig

    base = {"preset": args.profile}
    if getattr(args, "config", None):
        from service.config import load_config

        base = load_config(args.config).sim.cable_config.model_dump(exclude_none=True)
        if args.profile_given:
            base["preset"] = args.profile
    for key in ("ei_nm2", "mass_per_m_kg", "diameter_m", "plug_length_m", "plug_diameter_m"):
        if getattr(args, key, None) is not None:
            base[key] = getattr(args, key)
    for key in ("color_rgb", "plug_color_rgb"):
        if getattr(args, key, None) is not None:
            base[key] = tuple(getattr(args, key))
    try:
        cable = SimCableConfig.model_validate(base)
    except ValidationError as e:
        first = e.errors()[0]
        key = ".".join(str(p) for p in first["loc"]) or "cable"
        raise ValueError(f"[sim.cable] {key}: {first['msg']}") from None
    p = cable.profile().with_changes(length_m=args.length_m)
    if args.no_plug:
        p = p.with_changes(plug_length_m=0.0, plug_mass_kg=0.0, plug_radius_m=0.0)
    return p


def cable_shape(
    profile: CableProfile, tip_mass_kg: float, clamp_pitch_deg: float, n_nodes: int
) -> tuple[Rod, RodStatus, dict]:
    """The static shape in the clamp frame: the solved rod, its status, the ``--json``
    document."""
    pitch = math.radians(clamp_pitch_deg)
    d = np.array([math.cos(pitch), 0.0, math.sin(pitch)])
    rod = Rod(profile, n_nodes)
    rod.set_shape(np.array([d * rod.total_length_m, [0.0, 0.0, 0.0]]))
    rod.set_clamp("clamp", Clamp(n_nodes - 1, np.zeros(3), tangent=-d))
    if tip_mass_kg > 0:
        rod.add_point_mass("tip", 0, tip_mass_kg)
    status = rod.solve_static()
    axis = rod.tip_axis
    doc = {
        "points_m": rod.positions_m[::-1].tolist(),
        "tip_position_m": rod.tip_position_m.tolist(),
        "tip_angle_rad": math.atan2(axis[2], math.hypot(axis[0], axis[1])),
    }
    return rod, status, doc


def summary(rod: Rod, st: RodStatus, doc: dict, tip_mass_kg: float, clamp_pitch_deg: float) -> str:
    p = rod.profile
    pitch = math.radians(clamp_pitch_deg)
    up_normal = np.array([-math.sin(pitch), 0.0, math.cos(pitch)])
    deflection_m = -float(np.asarray(doc["tip_position_m"]) @ up_normal)
    rotation_rad = pitch - doc["tip_angle_rad"]
    beam = cantilever_with_plug(
        p.length_m,
        p.ei_nm2,
        p.mass_per_m_kg * G,
        p.plug_length_m,
        p.plug_mass_kg * G,
        tip_mass_kg * G,
        pitch,
    )
    force = rod.reaction_force_n("clamp")
    torque = rod.reaction_torque_nm("clamp")
    plug = (
        f"plug {p.plug_length_m * 100:.1f} cm {p.plug_mass_kg * 1e3:.0f} g"
        if p.plug_length_m > 0
        else "no plug"
    )
    x, _, z = doc["tip_position_m"]
    lines = [
        f"cable {p.name}: {p.length_m:.3f} m of cable, {plug}, EI {p.ei_nm2:g} N m^2, "
        f"{p.mass_per_m_kg * 1e3:.0f} g/m, tip mass {tip_mass_kg * 1e3:.0f} g",
        f"clamp pitch {clamp_pitch_deg:+.1f} deg, {rod.n_nodes} nodes: "
        + (
            f"converged in {st.iterations} iterations"
            if st.converged
            else f"NOT converged after {st.iterations} iterations"
        )
        + f" (residual {st.residual_n:.1e} N, max strain {st.max_strain:.1e})",
        f"tip position      x {x * 100:8.2f} cm   z {z * 100:8.2f} cm",
        f"tip deflection    {deflection_m * 1e3:8.2f} mm across the clamp axis;  "
        f"small-deflection formula {beam.tip_deflection_m * 1e3:8.2f} mm "
        f"({_percent(deflection_m, beam.tip_deflection_m)})",
        f"tip angle         {math.degrees(doc['tip_angle_rad']):+8.2f} deg "
        f"(turned {math.degrees(rotation_rad):+.2f} deg);  "
        f"small-deflection {math.degrees(pitch - beam.tip_rotation_rad):+8.2f} deg",
        f"clamp holds       {np.linalg.norm(force):.3f} N, moment {np.linalg.norm(torque):.4f} N m",
    ]
    if abs(beam.tip_rotation_rad) > 0.25:
        lines.append("(large deflection: the small-deflection formula overestimates here)")
    return "\n".join(lines)


def _percent(value: float, reference: float) -> str:
    return f"{(value / reference - 1) * 100:+.1f} %" if reference else "-"


def run_cable_shape(args: argparse.Namespace) -> int:
    args.profile_given = args.profile is not None
    if args.profile is None:
        args.profile = "power"
    try:
        profile = profile_from_args(args)
        rod, status, doc = cable_shape(profile, args.tip_mass_kg, args.clamp_pitch_deg, args.nodes)
    except (ValueError, OSError) as e:  # ConfigError is a ValueError
        print(f"cableplug sim cable-shape: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(doc))
    else:
        print(summary(rod, status, doc, args.tip_mass_kg, args.clamp_pitch_deg))
    if not status.converged:
        print(f"cableplug sim cable-shape: the rod did not converge ({status})", file=sys.stderr)
        return 1
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    sim = subparsers.add_parser("sim", help="simulator tools (cableplug sim -h)")
    commands = sim.add_subparsers(dest="sim_command", metavar="SUBCOMMAND", required=True)
    p = commands.add_parser(
        "cable-shape",
        help="static shape of a clamped cable under gravity (check a profile)",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawTextHelpFormatter,
    )
    p.add_argument(
        "--profile",
        "--preset",
        choices=sorted(PROFILES),
        default=None,
        help="cable preset to start from (default: --config's [sim.cable], else power)",
    )
    p.add_argument(
        "--config",
        metavar="FILE",
        help="take the cable from this configuration's [sim.cable] (the keys below override)",
    )
    p.add_argument("--diameter-m", type=_positive, help="cable diameter [m] (override)")
    p.add_argument("--plug-length-m", type=_positive, help="plug body length [m] (override)")
    p.add_argument("--plug-diameter-m", type=_positive, help="plug diameter [m] (override)")
    p.add_argument(
        "--color-rgb", type=int, nargs=3, metavar=("R", "G", "B"), help="colour (validated only)"
    )
    p.add_argument(
        "--plug-color-rgb",
        type=int,
        nargs=3,
        metavar=("R", "G", "B"),
        help="plug colour (validated only)",
    )
    p.add_argument(
        "--length-m",
        type=_positive,
        default=DEFAULT_LENGTH_M,
        help=f"cable from the clamp to the plug [m] (default {DEFAULT_LENGTH_M})",
    )
    p.add_argument("--ei-nm2", type=_positive, help="bending stiffness EI [N m^2] (override)")
    p.add_argument("--mass-per-m-kg", type=_positive, help="cable mass per length [kg/m]")
    p.add_argument(
        "--tip-mass-kg",
        type=_non_negative,
        default=0.0,
        help="point mass at the tip [kg] (default 0)",
    )
    p.add_argument(
        "--clamp-pitch-deg",
        type=_pitch,
        default=0.0,
        help="clamp direction above the horizontal [deg] (default 0)",
    )
    p.add_argument(
        "--nodes", type=_nodes, default=DEFAULT_NODES, help=f"rod nodes (default {DEFAULT_NODES})"
    )
    p.add_argument("--no-plug", action="store_true", help="a bare cable end, no plug")
    p.add_argument("--json", action="store_true", help="print the shape as JSON")
    p.set_defaults(func=run_cable_shape)
    from service.cli.sim_scene import add_parser as add_scene_parser  # `cableplug sim scene`
    from service.cli.sim_serve import add_parser as add_serve_parser  # `cableplug sim serve`

    add_scene_parser(commands)
    add_serve_parser(commands)
