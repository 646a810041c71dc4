"""The source tree's layering (ARCHITECTURE.md, "Layers"): no import circle between modules, and
no import from a lower layer up, read from the code by grimp (import-linter's import graph).

Every import counts: at module level, inside functions and under ``TYPE_CHECKING``. Each
module belongs to the first unit of ``LAYERS`` that is its name or a package above it; a module
may import its own unit and any unit of a lower layer. Units of one layer are independent (the
nodes talk over the bus, never through imports)."""

from __future__ import annotations

import grimp
import pytest

#: Top to bottom. A module of a unit may import its own unit and the units of the layers below.
LAYERS: list[tuple[str, ...]] = [
    ("service.experiments",),  # the paper's experiments and the report (extra: experiments)
    ("service.bench",),  # micro-benchmarks (`cableplug bench ...`)
    ("service.cli",),  # the commands
    ("sim.harness",),  # a trial: the service on the simulator, judged by the truth
    ("service.app",),  # the process: the nodes, their drivers, the bus
    ("service.devices", "service.config"),  # drivers by configuration; the whole configuration
    ("service.record",),  # recordings, replay, rerun of perception and modelling
    ("service.task",),  # the phase machine (talks to control through its client)
    ("service.control", "service.perception", "service.modeling"),  # the nodes
    ("sim",),  # the simulator: world, rod, renderer, sim drivers
    ("drivers",),  # the hardware drivers and their protocols
    ("service.bus", "service.realtime", "service.systemd"),  # the bus; the process's scheduling
    ("service.kinematics", "service.clock", "service.config_base", "schemas"),  # the ground
]
PACKAGES = ("service", "drivers", "schemas", "sim")
#: Third-party packages only an upper unit may import (the base install does not have them).
EXTRA_ONLY = {"matplotlib": "service.experiments"}


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return grimp.build_graph(*PACKAGES, include_external_packages=True)


def unit_of(module: str) -> tuple[int, str]:
    """(layer index, unit) of ``module``: the unit with the longest name that contains it."""
    best: tuple[int, str] | None = None
    for i, units in enumerate(LAYERS):
        for u in units:
            if (module == u or module.startswith(u + ".")) and (
                best is None or len(u) > len(best[1])
            ):
                best = (i, u)
    if best is None:
        raise AssertionError(f"{module} is in no unit of LAYERS: place it in a layer")
    return best


def _internal(graph: grimp.ImportGraph) -> list[str]:
    """cableplug's modules (``service`` itself is an empty namespace, in no unit)."""
    return sorted(m for m in graph.modules if m.split(".")[0] in PACKAGES and m != "service")


def test_every_module_has_a_layer(graph: grimp.ImportGraph) -> None:
    for m in _internal(graph):
        unit_of(m)


def test_no_import_goes_up_or_sideways(graph: grimp.ImportGraph) -> None:
    wrong = []
    for m in _internal(graph):
        layer, unit = unit_of(m)
        for t in graph.find_modules_directly_imported_by(m):
            if t.split(".")[0] not in PACKAGES or t == "service":
                continue
            t_layer, t_unit = unit_of(t)
            if t_unit != unit and t_layer <= layer:
                wrong.append(f"{m} ({unit}) imports {t} ({t_unit})")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_no_import_circle(graph: grimp.ImportGraph) -> None:
    modules = _internal(graph)
    edges = {
        m: [t for t in graph.find_modules_directly_imported_by(m) if t in set(modules)]
        for m in modules
    }
    circles = [c for c in strongly_connected(edges) if len(c) > 1]
    assert not circles, "import circles:\n" + "\n".join(" <-> ".join(sorted(c)) for c in circles)


def test_extras_are_imported_only_above(graph: grimp.ImportGraph) -> None:
    for package, owner in EXTRA_ONLY.items():
        users = {m for m in graph.find_modules_that_directly_import(package)}
        outside = sorted(m for m in users if unit_of(m)[1] != owner)
        assert not outside, f"{package} (extra of {owner}) imported by {outside}"


def strongly_connected(edges: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of a directed graph, iteratively."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(edges[w])))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    out.append(comp)
    return out


def test_strongly_connected_finds_a_circle_and_no_false_one() -> None:
    edges = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": []}
    comps = sorted(sorted(c) for c in strongly_connected(edges))
    assert comps == [["a", "b", "c"], ["d"]]
