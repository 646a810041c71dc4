"""The points the fit uses: the cluster filter, the ⊃ rule and the steep cut, with their notes.

:func:`prepare_points` runs them compiled (``prepare_kernels.prepare_pass``) and writes the notes
and reasons from its numbers; :func:`prepare_points_numpy` is the same three stages in numpy
(``clusters``, ``fold``, ``steep``), kept for grids larger than the compiled pass takes (clouds
metres wide, where the numpy form coarsens its cells) and as the reference the tests compare
the compiled pass with.
"""

from __future__ import annotations

import math

import numpy as np

from service.modeling import clusters, fold
from service.modeling import prepare_kernels as K
from service.modeling.cells import Cells, integer_ratio
from service.modeling.clusters import SUBSTANTIAL_FRACTION, cable_cluster
from service.modeling.config import ModelingConfig
from service.modeling.fold import apply_fold_rule
from service.modeling.steep import steep_cut
from service.modeling.validity import recheck_points

_NO_PLUG = np.zeros(3)
_AXIS_NAMES = {2: "y-z", 0: "y-x"}


def prepare_points(
    xyz: np.ndarray, cfg: ModelingConfig, hint: np.ndarray | None, bounds
) -> tuple[np.ndarray, str, str]:
    """(points (3, M), notes, reason) of the (3, N) float64 points ``xyz`` whose lowest and
    highest x, y, z are ``bounds`` (None: not known). Notes and reason as the numpy form's."""
    lo, hi = (xyz.min(axis=1), xyz.max(axis=1)) if bounds is None else bounds
    ratio = integer_ratio(cfg.cluster_cell_m, cfg.fold_cell_m) if bounds is not None else 0
    if _too_large(lo, hi, cfg, ratio):
        return prepare_points_numpy(xyz, cfg, hint, bounds)
    gap_cells = max(1, math.ceil(cfg.fold_gap_m / cfg.fold_cell_m - 1e-9))
    params = np.array(
        [
            cfg.cluster_cell_m,
            cfg.fold_cell_m,
            ratio,
            gap_cells,
            cfg.fold_min_overlap_m,
            cfg.steep_span_m,
            SUBSTANTIAL_FRACTION,
        ]
    )
    plug = _NO_PLUG if hint is None else np.ascontiguousarray(hint, dtype=np.float64).reshape(3)
    out, info = K.prepare_pass(np.ascontiguousarray(xyz), lo, params, plug, hint is not None)
    notes, reason = _notes(info.tolist(), out.shape[1])
    note = "; ".join(notes)
    if note and not reason:
        reason = recheck_points(out, cfg)  # what was dropped may have left too little
    return out, note, reason


def _too_large(lo: np.ndarray, hi: np.ndarray, cfg: ModelingConfig, ratio: int) -> bool:
    """True when the numpy form would coarsen its grids (a cloud metres wide)."""
    span = [b - a for a, b in zip(lo.tolist(), hi.tolist(), strict=True)]  # plain floats
    fine = [math.floor(v * (1.0 / cfg.fold_cell_m)) + 1 for v in span]
    if ratio:
        cube = [(d - 1) // ratio + 1 for d in fine]
    else:
        cube = [math.floor(v * (1.0 / cfg.cluster_cell_m)) + 1 for v in span]
    fold_cells = 2 * fine[1] * max(fine[0], fine[2])
    return cube[0] * cube[1] * cube[2] > clusters._MAX_CELLS or fold_cells > fold._MAX_CELLS


def _notes(info: list[float], kept: int) -> tuple[list[str], str]:
    """The numpy form's notes and reason from ``prepare_pass``'s info."""
    notes = []
    if info[K.CLUSTER_DROPPED] > 0 or info[K.CLUSTERS] > 1:
        why = "nearest the plug" if info[K.CLUSTER_BY_PLUG] else "at the tip end"
        notes.append(
            f"kept the cluster {why}: dropped {int(info[K.CLUSTER_DROPPED])} points in "
            f"{int(info[K.CLUSTERS]) - 1} others"
        )
    for slot, axis in ((K.FOLD_Z, 2), (K.FOLD_X, 0)):
        if info[slot]:
            side = "above" if info[slot + 1] else "below"
            notes.append(
                f"⊃ rule on {_AXIS_NAMES[axis]}: kept {int(info[slot + 2])} points {side} the "
                f"rightmost point and before the turn at y = {info[slot + 3]:.3f} m"
            )
    reason = ""
    axis_name = _AXIS_NAMES[int(info[K.REASON_AXIS])]
    if info[K.REASON] == 1:
        reason = f"nothing left after the ⊃ rule on {axis_name}"
    elif info[K.REASON] == 2:
        reason = f"the {axis_name} projection still folds after the ⊃ rule (S or α shape)"
    if info[K.STEEP_APPLIED]:
        notes.append(
            f"cut where the cable turns steep, at y = {info[K.STEEP_Y_CUT]:.3f} m "
            f"({kept} points kept)"
        )
    return notes, reason


def prepare_points_numpy(
    xyz: np.ndarray, cfg: ModelingConfig, hint: np.ndarray | None, bounds
) -> tuple[np.ndarray, str, str]:
    """:func:`prepare_points` in numpy: ``clusters``, ``fold``, ``steep`` one after the other."""
    cells = None if bounds is None else Cells.of(xyz, cfg.fold_cell_m, *bounds)
    xyz, cluster_note = cable_cluster(xyz, cfg.cluster_cell_m, hint, bounds, cells)
    xyz, fold_note, reason, spans = apply_fold_rule(
        xyz,
        cfg.fold_cell_m,
        cfg.fold_gap_m,
        cfg.fold_min_overlap_m,
        hint,
        None if cluster_note else cells,  # the cells of the points that are left
    )
    cut_note = ""
    if not reason:
        xyz, cut_note = steep_cut(xyz, cfg.fold_cell_m, cfg.fold_gap_m, cfg.steep_span_m, spans)
    note = "; ".join(n for n in (cluster_note, fold_note, cut_note) if n)
    if note and not reason:
        reason = recheck_points(xyz, cfg)  # what was dropped may have left too little
    return xyz, note, reason
