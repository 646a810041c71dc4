"""The connected cubes of a cloud (``service.perception.voxel_kernels``) against a breadth-first
search over the occupied cubes, neighbours by their integer coordinates."""

from __future__ import annotations

import numpy as np

from service.perception.voxel_kernels import voxel_labels


def _brute_partition(p: np.ndarray, side: float) -> list[frozenset[int]]:
    cube = [tuple(int(np.floor(p[k, i] / side)) for k in range(3)) for i in range(p.shape[1])]
    cubes = sorted(set(cube))
    comp: dict[tuple, int] = {}
    for start in cubes:
        if start in comp:
            continue
        comp[start] = len(comp)
        todo = [start]
        while todo:
            c = todo.pop()
            for o in cubes:
                if o not in comp and max(abs(a - b) for a, b in zip(c, o, strict=True)) <= 1:
                    comp[o] = comp[start]
                    todo.append(o)
    groups: dict[int, set[int]] = {}
    for i, c in enumerate(cube):
        groups.setdefault(comp[c], set()).add(i)
    return sorted(frozenset(g) for g in groups.values())


def _partition(label: np.ndarray) -> list[frozenset[int]]:
    groups: dict[int, set[int]] = {}
    for i, g in enumerate(label.tolist()):
        groups.setdefault(g, set()).add(i)
    return sorted(frozenset(g) for g in groups.values())


def test_voxel_labels_give_the_connected_cubes():
    rng = np.random.default_rng(5)
    # sparse enough for several components, with negative coordinates
    p = rng.uniform(-0.08, 0.08, (3, 120))
    got = _partition(voxel_labels(p, 0.01))
    assert got == _brute_partition(p, 0.01)
    assert 5 < len(got) < 120


def test_a_line_of_touching_cubes_is_one_label_and_a_gap_splits_it():
    x = np.concatenate([np.arange(0.0, 0.1, 0.01), np.arange(0.125, 0.2, 0.01)]) + 0.005
    p = np.stack([x, np.zeros_like(x), np.zeros_like(x)])
    label = voxel_labels(p, 0.01)
    assert len(set(label[:10].tolist())) == 1 and len(set(label[10:].tolist())) == 1
    assert label[0] != label[-1]
    assert len(voxel_labels(np.zeros((3, 0)), 0.01)) == 0
