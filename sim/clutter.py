"""Cluttered rooms drawn per seed: furniture, a floor edge, wall boxes and plates, a second cable,
wall colour, texture and stains, the lamp and the camera's exposure and white balance.

    dressing = draw_dressing(seed, wall_y, sockets_m, centerline_m, eyes_m)

Everything comes from its own generator (``default_rng([seed, 14])``), so the task's geometry
(sockets, anchor, cable) of a seed is the same in the clean and the cluttered scene. A rig is
set up so that the task can be done and seen; the clutter keeps to that:

- nothing within ``KEEP_OUT_M`` of the cable's centerline or of a socket's face, nothing in the
  arm's corridor in front of and between the sockets (``_in_corridor``);
- nothing between a camera and the sockets, the cable or the corridor (every candidate is
  tested against the sight lines from each camera's eye, ``_hides``); a candidate that fails is
  drawn again (a bounded number of times, then left out).

What is drawn (world: the wall is y = wall_y facing +y, z up):

- the floor ``FLOOR_BELOW_M`` below the cable's lowest point (its edge against the wall is in
  the head camera's view), grey or wooden;
- a dark cabinet against the wall beside the sockets (+x side, in both cameras' views), and a
  box and a bag on the floor below the sockets;
- two to four wall boxes and plates (switch plates, rectangular sockets with dark slots)
  around the sockets;
- a second cable on the wall, not the task's, black, grey or white;
- wall colour (white to cream, light grey or tinted), sinusoidal texture, two to five stains;
- the lamp's position and size, the exposure and white balance, the tone curve.
"""

from __future__ import annotations

import numpy as np

from sim.render_dressing import (
    LABEL_FURNITURE,
    LABEL_PLATE,
    LABEL_WALL_BOX,
    BoxGeometry,
    Dressing,
    Stain,
)

KEEP_OUT_M = 0.06
SOCKET_KEEP_OUT_M = 0.13
FLOOR_BELOW_M = (0.08, 0.20)
MAX_TRIES = 60


def draw_dressing(
    seed: int,
    wall_y: float,
    sockets_m: np.ndarray,
    centerline_m: np.ndarray,
    eyes_m: np.ndarray,
) -> Dressing:
    """The clutter of ``seed`` around sockets (K, 3) and a cable (N, 3), seen from cameras at
    ``eyes_m`` (C, 3); see the module docstring."""
    rng = np.random.default_rng([seed, 14])
    ctx = _Context(wall_y, np.asarray(sockets_m, float), np.asarray(centerline_m, float), eyes_m)
    floor_z = float(ctx.cable[:, 2].min() - rng.uniform(*FLOOR_BELOW_M))
    boxes: list[BoxGeometry] = []
    boxes += _accept(rng, ctx, boxes, lambda: _cabinet(rng, ctx, floor_z), 1)
    boxes += _accept(rng, ctx, boxes, lambda: _floor_box(rng, ctx, floor_z), 1)
    boxes += _accept(rng, ctx, boxes, lambda: _bag(rng, ctx, floor_z), 1)
    boxes += _accept(rng, ctx, boxes, lambda: _wall_item(rng, ctx), int(rng.integers(2, 5)))
    cable_p0, cable_p1, cable_r, cable_color = _second_cable(rng, ctx, boxes)
    wall = _wall_color(rng)
    light = (
        float(rng.uniform(-0.6, 0.6)),
        float(wall_y + rng.uniform(0.4, 1.2)),
        float(rng.uniform(1.8, 2.6)),
    )
    white_balance = np.array([rng.uniform(0.9, 1.1), 1.0, rng.uniform(0.9, 1.12)])
    exposure = rng.uniform(0.62, 0.78)
    return Dressing(
        boxes=tuple(boxes),
        cable_p0=cable_p0,
        cable_p1=cable_p1,
        cable_radius_m=cable_r,
        cable_color=cable_color,
        wall_color=wall,
        wall_texture=tuple(
            (
                float(rng.uniform(2, 14) * np.cos(a)),
                float(rng.uniform(2, 14) * np.sin(a)),
                float(rng.uniform(0, 2 * np.pi)),
                float(rng.uniform(0.005, 0.02)),
            )
            for a in rng.uniform(0, np.pi, size=4)
        ),
        stains=tuple(
            Stain(
                float(rng.uniform(-0.6, 0.8)),
                float(rng.uniform(floor_z, 0.9)),
                float(rng.uniform(0.02, 0.12)),
                float(rng.uniform(0.82, 0.97)),
            )
            for _ in range(int(rng.integers(2, 6)))
        ),
        floor_z=floor_z,
        floor_color=_rgb(rng.choice(_FLOORS)),
        light_m=light,
        light_radius_m=float(rng.uniform(0.1, 0.4)),
        ambient=float(rng.uniform(0.4, 0.55)),
        cable_gloss=float(rng.uniform(0.2, 0.5)),
        gains=_gains(exposure * white_balance),
        black=float(rng.uniform(0.0, 0.03)),
        flare=float(rng.uniform(32.0, 40.0)),
        gamma=float(rng.uniform(0.9, 1.05)),
        grain=float(rng.uniform(1.0, 2.5)),
        seed=int(seed),
    )


def _gains(g) -> tuple[float, float, float]:
    r, gr, b = (float(v) for v in g)
    return r, gr, b


_FLOORS = np.array([[150, 152, 150], [128, 130, 132], [150, 118, 84], [118, 92, 66]])
_DARK = np.array([[22, 24, 22], [34, 28, 24], [40, 40, 44], [28, 30, 36]])
_WALLS = np.array([[228, 228, 226], [232, 226, 210], [214, 216, 218], [222, 226, 232]])


def _rgb(c) -> tuple[int, int, int]:
    """Three 0..255 ints of a colour (an array or a sequence)."""
    r, g, b = (int(v) for v in c)
    return r, g, b


def _box_of(lo, hi, color, label: int, gloss: float = 0.0) -> BoxGeometry:
    """A box from ``lo`` to ``hi`` (sequences of three metres)."""
    return BoxGeometry(
        np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), _rgb(color), label, gloss
    )


def _wall_color(rng) -> tuple[int, int, int]:
    c = _WALLS[rng.integers(len(_WALLS))] + rng.integers(-6, 7, size=3)
    return _rgb(np.clip(c, 0, 255))


class _Context:
    """What the clutter must keep clear of."""

    def __init__(self, wall_y, sockets, cable, eyes):
        self.wall_y = wall_y
        self.sockets = sockets
        self.cable = cable
        self.eyes = np.atleast_2d(np.asarray(eyes, dtype=float))
        xs = np.concatenate([sockets[:, 0], cable[:, 0]])
        self.x_lo, self.x_hi = float(xs.min()), float(xs.max())
        corridor = [s + [0.0, dy, dz] for s in sockets for dy in (0.05, 0.2) for dz in (-0.1, 0.1)]
        self.targets = np.concatenate([sockets, cable[::2], np.array(corridor)])


def _accept(rng, ctx: _Context, placed, make, count: int) -> list[BoxGeometry]:
    """Up to ``count`` items of ``make()`` (a list of boxes each) that keep clear (module doc)."""
    out: list[BoxGeometry] = []
    for _ in range(count):
        for _try in range(MAX_TRIES):
            item = make()
            if all(_clear(ctx, b) for b in item) and not any(
                _overlap(b, o) for b in item[:1] for o in placed + out
            ):
                out += item
                break
    return out


def _clear(ctx: _Context, box: BoxGeometry) -> bool:
    lo, hi = box.min_m - KEEP_OUT_M, box.max_m + KEEP_OUT_M
    if np.any(np.all((ctx.cable >= lo) & (ctx.cable <= hi), axis=1)):
        return False
    s_lo, s_hi = box.min_m - SOCKET_KEEP_OUT_M, box.max_m + SOCKET_KEEP_OUT_M
    if np.any(np.all((ctx.sockets >= s_lo) & (ctx.sockets <= s_hi), axis=1)):
        return False
    return not _in_corridor(ctx, box) and not _hides(ctx, box)


def _in_corridor(ctx: _Context, box: BoxGeometry) -> bool:
    """The arm works in front of and between the sockets, from 20 cm below them up."""
    lo = np.array([ctx.x_lo - 0.08, ctx.wall_y + 0.02, ctx.sockets[:, 2].min() - 0.2])
    hi = np.array([ctx.x_hi + 0.08, ctx.wall_y + 0.6, 1.2])
    return bool(np.all(box.max_m > lo) and np.all(box.min_m < hi))


def _hides(ctx: _Context, box: BoxGeometry) -> bool:
    """Whether the box crosses a sight line from a camera to the sockets, cable or corridor."""
    for eye in ctx.eyes:
        v = ctx.targets - eye
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (box.min_m - eye) / v
            t2 = (box.max_m - eye) / v
        t_near = np.nanmax(np.minimum(t1, t2), axis=1)
        t_far = np.nanmin(np.maximum(t1, t2), axis=1)
        if np.any((t_near <= t_far) & (t_far > 0) & (t_near < 0.98)):
            return True
    return False


def _overlap(a: BoxGeometry, b: BoxGeometry) -> bool:
    return bool(np.all(a.max_m > b.min_m) and np.all(b.max_m > a.min_m))


def _dark(rng) -> tuple[int, int, int]:
    return _rgb(_DARK[rng.integers(len(_DARK))])


def _cabinet(rng, ctx: _Context, floor_z: float) -> list[BoxGeometry]:
    width, depth = rng.uniform(0.35, 0.6), rng.uniform(0.3, 0.45)
    x0 = ctx.x_hi + rng.uniform(0.12, 0.3)
    top = rng.uniform(-0.1, 0.15)
    return [
        _box_of(
            [x0, ctx.wall_y, floor_z],
            [x0 + width, ctx.wall_y + depth, top],
            _dark(rng),
            LABEL_FURNITURE,
            gloss=float(rng.uniform(0.0, 0.4)),
        )
    ]


def _floor_box(rng, ctx: _Context, floor_z: float) -> list[BoxGeometry]:
    w, d, h = rng.uniform(0.15, 0.35), rng.uniform(0.12, 0.22), rng.uniform(0.1, 0.3)
    x0 = rng.uniform(ctx.x_lo - 0.4, ctx.x_hi + 0.1)
    color = _dark(rng) if rng.random() < 0.6 else (150, 116, 76)
    return [
        _box_of(
            [x0, ctx.wall_y, floor_z], [x0 + w, ctx.wall_y + d, floor_z + h], color, LABEL_FURNITURE
        )
    ]


def _bag(rng, ctx: _Context, floor_z: float) -> list[BoxGeometry]:
    """A paper or dark bag: a body and its handle (a thin box above it)."""
    w, d, h = rng.uniform(0.15, 0.25), rng.uniform(0.08, 0.14), rng.uniform(0.2, 0.35)
    x0 = rng.uniform(ctx.x_lo - 0.6, ctx.x_hi + 0.3)
    y0 = ctx.wall_y + rng.uniform(0.0, 0.05)
    color = (176, 138, 96) if rng.random() < 0.5 else _dark(rng)
    body = _box_of([x0, y0, floor_z], [x0 + w, y0 + d, floor_z + h], color, LABEL_FURNITURE)
    handle = _box_of(
        [x0 + 0.3 * w, y0 + 0.4 * d, floor_z + h],
        [x0 + 0.7 * w, y0 + 0.5 * d, floor_z + h + 0.07],
        (20, 20, 20),
        LABEL_FURNITURE,
    )
    return [body, handle]


def _wall_item(rng, ctx: _Context) -> list[BoxGeometry]:
    """A wall box (white plastic, 3-6 cm proud) or a plate with a rocker or two dark slots."""
    x = rng.uniform(-0.4, 0.7)
    z = rng.uniform(-0.05, 0.7)
    y = ctx.wall_y
    kind = rng.integers(3)
    white = _rgb(np.clip(rng.integers(225, 245) + rng.integers(-5, 6, 3), 0, 255))
    if kind == 0:
        w, h, p = rng.uniform(0.07, 0.14), rng.uniform(0.07, 0.12), rng.uniform(0.03, 0.06)
        return [_box_of([x, y, z], [x + w, y + p, z + h], white, LABEL_WALL_BOX, gloss=0.2)]
    w = h = rng.uniform(0.07, 0.09)
    plate = _box_of([x, y, z], [x + w, y + 0.008, z + h], white, LABEL_PLATE, gloss=0.3)
    if kind == 1:
        rocker = _box_of(
            [x + 0.3 * w, y + 0.008, z + 0.2 * h],
            [x + 0.7 * w, y + 0.013, z + 0.8 * h],
            white,
            LABEL_PLATE,
            gloss=0.3,
        )
        return [plate, rocker]
    slots = [
        _box_of(
            [x + f * w - 0.0015, y + 0.008, z + 0.38 * h],
            [x + f * w + 0.0015, y + 0.009, z + 0.62 * h],
            (18, 18, 18),
            LABEL_PLATE,
        )
        for f in (0.35, 0.65)
    ]
    return [plate, *slots]


def _second_cable(rng, ctx: _Context, boxes):
    """A cable hanging across the wall (a sagging curve 1 cm in front of it) clear of the task."""
    for _ in range(MAX_TRIES):
        x0, x1 = rng.uniform(-0.5, 0.1), rng.uniform(0.3, 0.9)
        z0, z1 = rng.uniform(0.5, 0.8), rng.uniform(0.45, 0.8)
        sag = rng.uniform(0.02, 0.2)
        s = np.linspace(0.0, 1.0, 41)
        pts = np.stack(
            [
                x0 + s * (x1 - x0),
                np.full_like(s, ctx.wall_y + 0.01),
                z0 + s * (z1 - z0) - 4 * sag * s * (1 - s),
            ],
            -1,
        )
        r = float(rng.uniform(0.002, 0.004))
        seg = [_box_of(np.minimum(a, b) - r, np.maximum(a, b) + r, (0, 0, 0), 0)
               for a, b in zip(pts[:-1:5], pts[5::5], strict=True)]  # fmt: skip
        if all(_clear(ctx, b) for b in seg):
            color = [(26, 26, 28), (90, 90, 92), (225, 225, 220), (200, 190, 160)][rng.integers(4)]
            return pts[:-1], pts[1:], r, color
    return np.zeros((0, 3)), np.zeros((0, 3)), 0.003, (30, 30, 32)
