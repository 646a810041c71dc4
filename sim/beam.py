"""Small-deflection Euler-Bernoulli reference for a clamped cable with a rigid plug at its end.

The comparison ``cableplug sim cable-shape`` prints, and a quick way to size a profile. A
cantilever: flexible length a [m], bending stiffness EI, uniform weight w [N/m]; at its end a
rigid piece (the plug) of length c with weight P_p at its middle and a point weight P_t at its
far end. The loads the rigid piece puts on the beam's end are F = P_p + P_t and the moment
M = P_p c / 2 + P_t c. Superposing the textbook cases (Timoshenko & Gere, table of cantilever
deflections):

    delta_end = w a^4 / (8 EI) + F a^3 / (3 EI) + M a^2 / (2 EI)
    theta_end = w a^3 / (6 EI) + F a^2 / (2 EI) + M a / EI
    delta_tip = delta_end + theta_end c          (the rigid piece turns by theta_end)

With the clamp pitched up by psi, only the loads' components across the beam, cos(psi) times
them, bend it (the axial components only compress or stretch an inextensible rod).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class CantileverDeflection:
    """Deflection across the beam at the tip [m] (positive downwards for a horizontal clamp)
    and the tip's turning angle [rad] (positive downwards)."""

    tip_deflection_m: float
    tip_rotation_rad: float


def cantilever_with_plug(
    flexible_length_m: float,
    ei_nm2: float,
    weight_per_m_n: float,
    plug_length_m: float = 0.0,
    plug_weight_n: float = 0.0,
    tip_weight_n: float = 0.0,
    clamp_pitch_rad: float = 0.0,
) -> CantileverDeflection:
    """The superposition of the module docstring."""
    a, c, cos_psi = flexible_length_m, plug_length_m, math.cos(clamp_pitch_rad)
    w = weight_per_m_n * cos_psi
    force = (plug_weight_n + tip_weight_n) * cos_psi
    moment = (plug_weight_n * c / 2.0 + tip_weight_n * c) * cos_psi
    delta_end = (w * a**4 / 8.0 + force * a**3 / 3.0 + moment * a**2 / 2.0) / ei_nm2
    theta_end = (w * a**3 / 6.0 + force * a**2 / 2.0 + moment * a) / ei_nm2
    return CantileverDeflection(delta_end + theta_end * c, theta_end)
