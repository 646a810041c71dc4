"""The report's pieces on constructed data: Markdown tables to HTML, alignment attempts laid end
to end in time, the figures are PNGs, the weight hook fires once, Table I rows."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="the report's figures need the experiments extra")

from service.experiments import report_figures as figs  # noqa: E402
from service.experiments.disturb import add_weight_at, align_row, group_summary  # noqa: E402
from service.experiments.grasp import model_row  # noqa: E402
from service.experiments.paper import PLUG_TASK  # noqa: E402
from service.experiments.report_markdown import md_table, md_to_html  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_markdown_table_to_html():
    md = "# Title\n\n" + md_table(["a", "b"], [[1, 2.5], [None, "x<y"]]) + "\n\n![f](f.png)\n"
    h = md_to_html(md)
    assert "<h1>Title</h1>" in h
    assert "<tr><th>a</th><th>b</th></tr>" in h
    assert "<tr><td>1</td><td>2.50</td></tr>" in h
    assert "<td>-</td><td>x&lt;y</td>" in h  # None as '-', text escaped
    assert '<img alt="f" src="f.png"' in h
    assert "---" not in h  # the separator row is not a table row


def test_alignment_figure_takes_the_last_attempt():
    """Two ALIGN goals in task time: the last one's samples from its own start, and the truth
    samples of the same span (not those of the first attempt)."""
    align = [
        (7, 10.0, 0.2, 0.1),
        (7, 11.5, 0.1, 0.05),
        (9, 20.0, 0.08, 0.04),
        (9, 22.0, 0.005, 0.01),
    ]
    truth = [(10.0, 0.21, 0.1), (11.0, 0.15, 0.06), (20.0, 0.09, 0.04), (22.0, 0.004, 0.01)]
    a, tt = figs.last_attempt(align, truth)
    assert a.tolist() == [[0.0, 0.08, 0.04], [2.0, 0.005, 0.01]]
    assert tt[:, 0].tolist() == [0.0, 2.0] and tt[-1, 1] == 0.004
    empty, _ = figs.last_attempt([], truth)
    assert len(empty) == 0


def test_figures_are_pngs(tmp_path):
    tr = {
        "align_trace": [(1, 0.1 * k, 0.2 * 0.8**k, 0.1 * 0.8**k) for k in range(30)],
        "truth_trace": [(0.1 * k, 0.21 * 0.8**k, 0.11 * 0.8**k) for k in range(30)],
    }
    figs.fig_alignment({"power": tr, "hdmi": tr}, tmp_path / "a.png")
    plug = {"trials": [{"success": True, "total_s": 12.0}, {"success": False, "total_s": 60.0}]}
    figs.fig_completion(plug, tmp_path / "c.png", PLUG_TASK)
    for name in ("a.png", "c.png"):
        assert (tmp_path / name).read_bytes()[:8] == PNG_MAGIC


def test_weight_hook_sets_the_mass_in_every_trial():
    """The hook is shared by the trials of one weight: each world gets the mass when its
    pre_insert begins, and only then."""
    hook = add_weight_at("pre_insert", 0.05)
    for _ in range(2):  # two trials, two worlds
        calls = []
        world = SimpleNamespace(set_tip_mass=calls.append, time_ns=5)
        for phase in ("initialize", "grasp", "unplug"):
            hook(phase, world)
        assert calls == []
        hook("pre_insert", world)
        assert calls == [0.05]


def _record(success, truth, align_s, retries=0, model=None, failed_phase=None):
    return {
        "seed": 1,
        "cable": "power",
        "initial": "left",
        "success": success,
        "truth_success": truth,
        "false_success": success and truth is False,
        "phase_durations_s": {"pre_insert": align_s, "grasp": 2.0},
        "retries": {"pre_insert": retries},
        "failed_phase": failed_phase,
        "failure_reason": "",
        "truth_trace": [(0.0, 0.2, 0.1), (1.0, 0.004, 0.01)],
        "true_tip_radial_m": 0.002,
        "tip_mass_kg": 0.02,
        "extra": {"model_at_grasp": model},
    }


def test_alignment_group_summary():
    rows = [
        align_row(_record(True, True, 3.0), 20),
        align_row(_record(True, False, 5.0, 1), 20),
        align_row(_record(False, False, 9.0, 2, failed_phase="pre_insert"), 20),
    ]
    assert rows[1]["attempts"] == 2 and rows[0]["true_final_position_error_m"] == 0.004
    g = group_summary(rows)
    assert g["converged"] == 2 and g["false_successes"] == 1 and g["truth_successes"] == 1
    assert g["align_mean_s"] == pytest.approx(4.0) and g["align_max_s"] == 5.0
    assert g["weight_not_applied"] == 0  # the records carry 20 g at the tip
    assert group_summary([align_row(_record(True, True, 3.0), 50)])["weight_not_applied"] == 1


def test_table_i_row_from_the_model_at_grasp():
    model = {
        "valid": True,
        "a": [0.1, 0.2, 0.3],
        "b": [-1.0, -2.0, -3.0],
        "grasp_arc_length_m": 0.24,
    }
    row = model_row(_record(True, True, 1.0, model=model))
    assert row["coefficients"] == [0.1, 0.2, 0.3, -1.0, -2.0, -3.0]
    assert model_row(_record(True, True, 1.0, model={"valid": False}))["coefficients"] is None
    assert np.isclose(row["grasp_arc_length_m"], 0.24)


def test_load_results_sorts_the_saved_files(tmp_path):
    import json

    from service.experiments.report_build import load_results

    files = {
        "a.json": {
            "bench": "disturb",
            "cable": "hdmi",
            "rows": [{"weight_g": 0.0}],
            "by_weight_g": {"0": {"trials": 1}},
            "trials": [],
        },
        "b.json": {
            "bench": "disturb",
            "cable": "power",
            "rows": [{"weight_g": 20.0}],
            "by_weight_g": {},
            "trials": [],
        },
        "c.json": {"cable": "power", "model_source": "truth", "summary": {"trials": 10}},
        "d.json": {"bench": "grasp", "rows": []},
    }
    for name, data in files.items():
        (tmp_path / name).write_text(json.dumps(data))
    res = load_results([str(tmp_path / n) for n in files])
    assert res["align"]["hdmi"]["summary"] == {"trials": 1}  # weights all 0: Experiment 2
    assert res["disturb"]["cable"] == "power"
    assert res["align_controller"]["power"] == {"trials": 10}
    assert res["grasp"] == {"bench": "grasp", "rows": []}
    (tmp_path / "e.json").write_text(json.dumps({"bench": "bus"}))
    with pytest.raises(SystemExit, match="bench = 'bus'"):
        load_results([str(tmp_path / "e.json")])
