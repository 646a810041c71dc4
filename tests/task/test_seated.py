"""The seated verdict of one look, against analytic geometry: a socket on the wall y = -0.6
facing +y, plugs placed in it, beside it, in front of it, hanging from it."""

from __future__ import annotations

import numpy as np

from schemas.geometry import frame_from_x_axis
from service.task.seated import Look, SeatedTolerance, judge

T_SOCKET = frame_from_x_axis(np.array([0.0, 1.0, 0.0]), np.array([0.1, -0.59, 0.35]))
CENTRE, INTO_WALL = T_SOCKET[:3, 3], np.array([0.0, -1.0, 0.0])
TOL = SeatedTolerance(lateral_m=0.01, axial_m=0.015, max_angle_deg=20.0, model_agreement_m=0.03)
PLUG_M = 0.04


def _cable_from(tip: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Model samples: the cable leaves the plug's back end along -axis."""
    back = tip - PLUG_M * axis
    return back + np.outer(np.linspace(0.0, 0.25, 10), -axis)


def _look(tip, axis=INTO_WALL, samples=None, model=True) -> Look:
    tip = np.asarray(tip, dtype=float)
    cable = _cable_from(tip, axis) if samples is None else samples
    return Look(
        cloud_stamp_ns=1,
        plug_tip_m=tip,
        plug_axis=axis,
        model_tip_m=tip if model else None,
        model_axis=axis if model else None,
        model_samples_m=cable if model else None,
        plug_length_m=PLUG_M,
    )


def test_a_seated_plug_is_seated():
    assert judge(_look(CENTRE + [0.002, 0.001, -0.003]), T_SOCKET, TOL) == (True, "")


def test_a_plug_against_the_face_beside_the_hole_is_not():
    verdict, why = judge(_look(CENTRE + [0.013, 0.0, 0.0]), T_SOCKET, TOL)
    assert verdict is False and "off the socket axis" in why


def test_a_plug_in_front_of_the_hole_is_not():
    verdict, why = judge(_look(CENTRE + [0.0, 0.025, 0.0]), T_SOCKET, TOL)
    assert verdict is False and "along its axis" in why


def test_a_plug_hanging_with_its_tip_near_the_hole_is_not():
    down = np.array([0.0, -0.2, -1.0]) / np.linalg.norm([0.0, -0.2, -1.0])
    verdict, why = judge(_look(CENTRE + [0.0, 0.0, -0.004], axis=down), T_SOCKET, TOL)
    assert verdict is False and "plug axis" in why


def test_a_cable_modelled_elsewhere_contradicts_the_plug():
    elsewhere = _cable_from(CENTRE + [0.2, 0.0, 0.0], INTO_WALL)
    verdict, why = judge(_look(CENTRE, samples=elsewhere), T_SOCKET, TOL)
    assert verdict is False and "modelled cable" in why


def test_without_a_measured_plug_the_model_must_pass_the_same_tests():
    seated = Look(1, model_tip_m=CENTRE, model_axis=INTO_WALL)
    beside = Look(1, model_tip_m=CENTRE + [0.0, 0.0, 0.02], model_axis=INTO_WALL)
    assert judge(seated, T_SOCKET, TOL)[0] is True
    assert judge(beside, T_SOCKET, TOL)[0] is False
    assert judge(Look(1), T_SOCKET, TOL)[0] is None  # nothing seen: no evidence
    strict = SeatedTolerance(0.01, 0.015, 20.0, 0.03, require_plug=True)
    assert judge(seated, T_SOCKET, strict)[0] is None  # the model alone is not enough there
