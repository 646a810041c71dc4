"""Cable profiles: the physical constants of the simulated cables (power cord, HDMI).

A profile is what the rod (``sim.rod``) needs: the flexible cable's length, bending stiffness EI,
mass per length and axial stiffness EA, and the rigid plug at its tip. Values are engineering
estimates for the cables of the paper (Sec. II and IV), chosen so that the shapes the task sees
are plausible; each field says where its number comes from.

Sag check (the length that matters in the task: the gripper holds the cable d_s = 18-30 cm from
the plug tip, paper Sec. IV): a horizontal cantilever of 20 cm of cable plus the plug, small-
deflection Euler-Bernoulli (``sim.beam``), sags at the plug tip by about (the rod's exact value in
brackets)

- power: 2.7 cm (2.6 cm, tip angle -8 deg), moderate: in the paper's figures the power cable stays
  nearly straight between gripper and plug;
- hdmi: 6.0 cm (5.7 cm, tip angle -19 deg), clearly more: the paper reports that the HDMI cable
  "has more deformation" and needs twice the alignment time (12.3 s vs 5.6 s).

``cableplug sim cable-shape --profile power`` prints the exact (large-deflection) shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any


@dataclass(frozen=True)
class CableProfile:
    """A cable with a rigid plug at its tip. SI units; every field is > 0 except the plug's
    length and mass (>= 0: 0 means a bare cable end).

    - ``length_m``: the flexible cable, plug excluded (the rod's total length is
      ``length_m + plug_length_m``).
    - ``ei_nm2``: bending stiffness E*I [N m^2].
    - ``mass_per_m_kg``: linear density of the cable [kg/m].
    - ``radius_m``: the cable's outer radius (rendering, grasp width).
    - ``plug_length_m``, ``plug_mass_kg``, ``plug_radius_m``: the rigid plug body.
    - ``axial_stiffness_n``: E*A [N]; strain under a pull F is F / EA.
    - ``color_rgb``: the jacket's colour (rendering), near-black by default.
    - ``plug_color_rgb``: the plug body's colour (rendering); None: `default_plug_color` of the
      jacket's (the presets' black plug for a dark cable, the jacket's colour for a light one).
    """

    name: str
    length_m: float
    ei_nm2: float
    mass_per_m_kg: float
    radius_m: float
    plug_length_m: float
    plug_mass_kg: float
    plug_radius_m: float
    axial_stiffness_n: float
    color_rgb: tuple[int, int, int] = (22, 22, 24)
    plug_color_rgb: tuple[int, int, int] | None = None

    def __post_init__(self) -> None:
        for key in ("color_rgb", "plug_color_rgb"):
            c = getattr(self, key)
            if c is None and key == "plug_color_rgb":
                continue
            if not (len(c) == 3 and all(isinstance(v, int) and 0 <= v <= 255 for v in c)):
                raise ValueError(
                    f"cable profile {self.name!r}: expected {key} three integers 0..255, got {c!r}"
                )
            object.__setattr__(self, key, tuple(c))
        for f in fields(self):
            if f.name in ("name", "color_rgb", "plug_color_rgb"):
                continue
            value = getattr(self, f.name)
            may_be_zero = f.name in ("plug_length_m", "plug_mass_kg", "plug_radius_m")
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            ok = ok and (value >= 0 if may_be_zero else value > 0)
            if not ok:
                bound = ">= 0" if may_be_zero else "> 0"
                raise ValueError(
                    f"cable profile {self.name!r}: expected a finite {f.name} "
                    f"{bound}, got {value!r}"
                )
        if self.plug_mass_kg > 0 and self.plug_length_m == 0:
            raise ValueError(
                f"cable profile {self.name!r}: a plug mass "
                f"({self.plug_mass_kg} kg) needs a plug length > 0"
            )

    @property
    def plug_rgb(self) -> tuple[int, int, int]:
        """The plug's colour: ``plug_color_rgb``, else the one `default_plug_color` derives from
        the jacket's."""
        if self.plug_color_rgb is not None:
            return self.plug_color_rgb
        return default_plug_color(self.color_rgb)

    @property
    def total_length_m(self) -> float:
        """Plug tip to far end [m]."""
        return self.length_m + self.plug_length_m

    @property
    def weight_n(self) -> float:
        """Weight of cable and plug under standard gravity [N]."""
        return (self.mass_per_m_kg * self.length_m + self.plug_mass_kg) * 9.81

    def with_changes(self, **changes: Any) -> CableProfile:
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)


#: The moulded plug of a dark cable: black (the presets' plugs).
BLACK_PLUG_RGB = (12, 12, 12)
#: Luma (ITU-R BT.601, 0..255) from which a jacket counts as light.
LIGHT_JACKET_LUMA = 128.0


def default_plug_color(cable_rgb: tuple[int, int, int]) -> tuple[int, int, int]:
    """The plug colour a cable of jacket colour ``cable_rgb`` usually has: a light jacket (luma
    >= ``LIGHT_JACKET_LUMA``: white, light grey, beige) comes with a plug moulded in the same
    colour; a dark or saturated one with the common black plug (``BLACK_PLUG_RGB``). A black
    cable with a grey plug, or any other pairing, is set explicitly (``plug_color_rgb``)."""
    r, g, b = cable_rgb
    luma = 0.299 * r + 0.587 * g + 0.114 * b
    return (r, g, b) if luma >= LIGHT_JACKET_LUMA else BLACK_PLUG_RGB


#: The paper's power cable: Deka Wire DW04914-1 (14 AWG) cord with an Optronics A7WCB plug.
#: - EI 0.04 N m^2: measured bending stiffnesses of 7-9 mm PVC/rubber-jacketed power cords are
#:   of order 1e-2..1e-1 N m^2 (two stranded 2.1 mm^2 conductors, the jacket adds most of it);
#:   0.04 gives the moderate 2.7 cm sag of a 25 cm cantilever (module docstring).
#: - 75 g/m: 2 x 2.08 mm^2 copper = 37 g/m, insulation and jacket ~38 g/m.
#: - radius 4 mm (an 8 mm cord).
#: - plug: 5 cm body, 20 g (moulded plastic, blades, the glued neodymium disc), radius 9 mm.
#: - EA 1e5 N: the copper alone gives ~4e5 N; stranding and the jacket lower the effective value.
#:   Strain under a 20 N pull: 2e-4, far inside the 1 % the simulator promises.
POWER = CableProfile(
    name="power",
    length_m=1.0,
    ei_nm2=0.04,
    mass_per_m_kg=0.075,
    radius_m=0.004,
    plug_length_m=0.05,
    plug_mass_kg=0.020,
    plug_radius_m=0.009,
    axial_stiffness_n=1.0e5,
)

#: The paper's HDMI cable (Experiment 2), more compliant:
#: - EI 0.01 N m^2: a 6-7 mm HDMI cable (19 thin conductors, foil shields, a soft PVC jacket)
#:   bends much more easily than the power cord; 0.01 gives 6.5 cm sag on 25 cm.
#: - 50 g/m (typical 28 AWG HDMI cables weigh 40-55 g/m); radius 3.5 mm.
#: - plug: the overmoulded type-A connector, 4 cm, 12 g, radius 7 mm (as a round body).
#: - EA 5e4 N: many thin stranded conductors; strain 4e-4 under 20 N.
HDMI = CableProfile(
    name="hdmi",
    length_m=1.0,
    ei_nm2=0.01,
    mass_per_m_kg=0.050,
    radius_m=0.0035,
    plug_length_m=0.04,
    plug_mass_kg=0.012,
    plug_radius_m=0.007,
    axial_stiffness_n=5.0e4,
)

PROFILES: dict[str, CableProfile] = {"power": POWER, "hdmi": HDMI}


def profile(name: str) -> CableProfile:
    """The named profile; an unknown name lists the known ones."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(
            f"unknown cable profile {name!r}, expected one of {sorted(PROFILES)}"
        ) from None
