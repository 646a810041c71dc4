"""What the cameras see of the world's cable: its plug drawn in the plug's colour (the cable's own
for a light cable, black for the presets, or the configured one), checked on the rendered
pixels the simulator's labels give to the plug."""

from __future__ import annotations

import numpy as np
import pytest

from sim.cable import BLACK_PLUG_RGB
from sim.config import SimCableConfig, SimConfig
from sim.render import render_with_labels
from sim.scenario import Scenario, make_world
from sim.world_scene import build_scene

WHITE = (235, 235, 228)


def _plug_pixels(cable: SimCableConfig) -> tuple[np.ndarray, tuple[int, int, int]]:
    """(the wrist camera's colours (N, 3) on the plug's capsule, the colour the scene gives it)
    of the clean scene of seed 0 with ``cable``."""
    sc = Scenario.from_config(SimConfig(seed=0, cable=cable.model_dump()))
    world = make_world(sc)
    scene = build_scene(world)
    plug = len(world.rod.positions_m) - 2  # after the cable's segments 1..n-2
    color, _, label = render_with_labels(scene, sc.wrist)
    assert (label == plug).sum() >= 20, "set-up: the wrist camera does not see the plug"
    return color[label == plug], tuple(int(c) for c in scene.capsules_color[plug])


def test_a_white_cables_plug_is_drawn_white_and_a_presets_black():
    white, white_rgb = _plug_pixels(SimCableConfig(color_rgb=WHITE))
    black, black_rgb = _plug_pixels(SimCableConfig(preset="power"))
    assert white_rgb == WHITE and black_rgb == BLACK_PLUG_RGB
    # headlight-shaded (ambient 0.35 at grazing rays, full facing the camera): a light plug
    # stays light, a black one dark
    assert np.median(white, axis=0).min() >= 0.6 * min(WHITE)
    assert np.median(black, axis=0).max() <= max(BLACK_PLUG_RGB)


def test_a_configured_plug_colour_is_drawn_over_the_derived_one():
    grey_on_black = SimCableConfig(color_rgb=(20, 20, 20), plug_color_rgb=(150, 150, 150))
    grey, grey_rgb = _plug_pixels(grey_on_black)
    red, _ = _plug_pixels(SimCableConfig(color_rgb=WHITE, plug_color_rgb=(200, 30, 30)))
    assert grey_rgb == (150, 150, 150)
    assert np.median(grey, axis=0).min() >= 0.6 * 150
    r, g, b = np.median(red, axis=0)
    assert r > 3 * g and r > 3 * b


@pytest.mark.parametrize(
    ("cable", "plug"),
    [
        ({"preset": "power"}, BLACK_PLUG_RGB),
        ({"preset": "hdmi"}, BLACK_PLUG_RGB),
        ({"color_rgb": WHITE}, WHITE),
        ({"color_rgb": (200, 30, 30)}, BLACK_PLUG_RGB),  # saturated, dark by luma: black plug
        ({"color_rgb": (20, 20, 20), "plug_color_rgb": (150, 150, 150)}, (150, 150, 150)),
    ],
)
def test_the_plug_colour_derives_from_the_cables_unless_given(cable, plug):
    assert SimCableConfig.model_validate(cable).profile().plug_rgb == plug
