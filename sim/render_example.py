"""A representative scene for the renderer's tests and benchmark, independent of the world model.

The wall at y = -0.60 with two sockets (source at x = -0.15, target at x = +0.15, z = 0.38), a
plug seated in the source socket, a 1 m cable of ``cable_segments`` capsules sagging from the
plug to an anchor near the robot, and a JACO-sized arm (4 link capsules, 3 fingers) reaching
down to the cable: 58 capsules by default, the size of the real simulator's scene.
"""

from __future__ import annotations

import numpy as np

from sim.render_scene import SceneGeometry, SocketGeometry

WALL_Y = -0.60
SOURCE_SOCKET_M = (-0.15, WALL_Y + 0.01, 0.38)
TARGET_SOCKET_M = (0.15, WALL_Y + 0.01, 0.38)
CABLE_RADIUS_M = 0.004
CABLE_COLOR = (28, 28, 30)
LINK_COLOR = (55, 55, 60)


def example_scene(
    cable_segments: int = 50,
    sway_m: float = 0.0,
    floor_z: float | None = 0.0,
    dressed: bool = False,
    seed: int = 0,
) -> SceneGeometry:
    """The scene above; ``sway_m`` shifts the cable's middle sideways (x) to animate it.
    ``dressed``: in the cluttered room of ``seed`` (`sim.clutter`, drawn around the unswayed
    cable and seen from the default cameras; its own floor replaces ``floor_z``)."""
    plug_p0 = np.array(SOURCE_SOCKET_M)
    plug_p1 = plug_p0 + [0.0, 0.05, 0.0]
    s = np.linspace(0.0, 1.0, cable_segments + 1)[:, None]
    anchor = np.array([0.10, -0.12, 0.12])
    bump = 4.0 * s * (1.0 - s)
    pts = plug_p1 + s * (anchor - plug_p1) + bump * np.array([sway_m, 0.0, -0.18])
    links = np.array(
        [
            [[0.0, 0.0, 0.0], [0.0, 0.0, 0.28], [0.05, 0.0, 0.0]],
            [[0.0, 0.0, 0.28], [0.06, -0.28, 0.58], [0.045, 0.0, 0.0]],
            [[0.06, -0.28, 0.58], [0.02, -0.36, 0.36], [0.04, 0.0, 0.0]],
            [[0.02, -0.36, 0.36], [0.0, -0.37, 0.27], [0.035, 0.0, 0.0]],
        ]
    )
    tip = np.array([0.0, -0.37, 0.27])
    fingers = [
        (tip + off, tip + off + [0.0, 0.0, -0.06])
        for off in ([0.02, 0.0, 0.0], [-0.01, 0.017, 0.0], [-0.01, -0.017, 0.0])
    ]
    p0 = [plug_p0, *pts[:-1], *links[:, 0], *(f[0] for f in fingers)]
    p1 = [plug_p1, *pts[1:], *links[:, 1], *(f[1] for f in fingers)]
    radius = [0.012] + [CABLE_RADIUS_M] * cable_segments + list(links[:, 2, 0]) + [0.008] * 3
    color = [CABLE_COLOR] * (1 + cable_segments) + [LINK_COLOR] * 7
    dressing, gloss = None, None
    if dressed:
        dressing = _dressing(seed, cable_segments)
        gloss = [0.6] + [0.35] * cable_segments + [0.3] * 7
        floor_z = None
    return SceneGeometry(
        wall_y=WALL_Y,
        dressing=dressing,
        capsules_gloss=None if gloss is None else np.array(gloss),
        sockets=[
            SocketGeometry(np.array(SOURCE_SOCKET_M)),
            SocketGeometry(np.array(TARGET_SOCKET_M)),
        ],
        capsules_p0=np.array(p0),
        capsules_p1=np.array(p1),
        capsules_radius_m=np.array(radius),
        capsules_color=np.array(color, dtype=np.uint8),
        floor_z=floor_z,
    )


_DRESSINGS: dict = {}


def _dressing(seed: int, cable_segments: int):
    """The example's cluttered room of ``seed`` (one object per seed, so the renderer's static
    cache holds across frames)."""
    key = (seed, cable_segments)
    if key not in _DRESSINGS:
        from sim.camera import HEAD_EYE_M, WRIST_EYE_M
        from sim.clutter import draw_dressing

        still = example_scene(cable_segments)
        centerline = np.concatenate(
            [
                still.capsules_p0[: cable_segments + 1],
                still.capsules_p1[cable_segments : cable_segments + 1],
            ]
        )
        _DRESSINGS[key] = draw_dressing(
            seed,
            WALL_Y,
            np.array([SOURCE_SOCKET_M, TARGET_SOCKET_M]),
            centerline,
            np.array([WRIST_EYE_M, HEAD_EYE_M]),
        )
    return _DRESSINGS[key]
