"""`cableplug bench plug --trials 2 --json F --report DIR` as a user runs it (a subprocess):
the JSON's figures are present and typed, and its summary agrees with a recount from the
per-trial records and the simulator's truth; the report and its figures exist. Whatever the
task's success rate: failures are data."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CLI = Path(sys.executable).parent / "cableplug"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def bench(tmp_path_factory) -> tuple[dict, Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("bench")
    cmd = [
        str(CLI),
        "bench",
        "plug",
        "--trials",
        "2",
        "--seed",
        "3",
        "--timeout",
        "20",
        "--speed",
        "2",
        "--scene",
        "clean",
        "--json",
        str(out / "plug.json"),
        "--report",
        str(out / "report"),
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=150)
    assert proc.returncode in (0, 1), proc.stderr[-3000:]  # 1: some trial failed (data)
    return json.loads((out / "plug.json").read_text()), out, proc


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


@pytest.mark.slow
def test_json_has_every_figure_typed(bench):
    data, _, proc = bench
    assert data["bench"] == "plug" and data["seed"] == 3 and data["cable"] == "power"
    assert data["version"]["cableplug"] and isinstance(data["config"]["sim"], dict)
    assert data["config"]["clock"]["speed"] == 1.0  # the base config; trials carry their own
    assert _number(data["wall_s"]) and data["wall_s"] > 0
    trials, s = data["trials"], data["summary"]
    assert len(trials) == 2 and [t["seed"] for t in trials] == [3, 4]
    for t in trials:
        assert isinstance(t["success"], bool) and t["truth_success"] in (True, False)
        assert _number(t["total_s"]) and _number(t["wall_s"]) and t["speed"] == 2.0
        assert all(_number(v) for v in t["phase_durations_s"].values())
        assert isinstance(t["velocity_limit_hits"], int) and isinstance(t["stale_steps"], int)
        assert t["plug_state"] in ("source", "target", "held", "free")
        assert 0.0 <= t["keep_up"] <= 1.0
    for key in ("successes", "truth_successes", "false_successes", "limit_violations"):
        assert isinstance(s[key], int)
    assert set(s["completion_s"]) == {"min", "max", "mean", "p50"}
    assert data["paper"]["completion_mean_s"] == 31.53
    assert "trial 2/2 seed 4" in proc.stderr  # progress per trial on stderr
    assert "paper (hardware)" in proc.stdout and "31.53" in proc.stdout


@pytest.mark.slow
def test_summary_agrees_with_a_recount_from_truth(bench):
    data, _, _ = bench
    trials, s = data["trials"], data["summary"]
    truth_ok = [t["plug_state"] == "target" for t in trials]  # whole task: seated in target
    assert [t["truth_success"] for t in trials] == truth_ok
    assert s["truth_successes"] == sum(truth_ok)
    assert s["false_successes"] == sum(
        t["success"] and not ok for t, ok in zip(trials, truth_ok, strict=True)
    )
    assert s["successes"] == sum(t["success"] for t in trials)
    assert s["limit_violations"] == sum(
        t["velocity_limit_hits"] + t["position_limit_hits"] for t in trials
    )
    ok_times = [t["total_s"] for t in trials if t["success"]]
    if ok_times:
        assert s["completion_s"]["min"] == pytest.approx(min(ok_times))
        assert s["completion_s"]["max"] == pytest.approx(max(ok_times))
    else:
        assert s["completion_s"]["mean"] is None


@pytest.mark.slow
def test_report_and_figures_written(bench):
    _, out, _ = bench
    md = (out / "report" / "report.md").read_text()
    assert "paper (hardware)" in md and "31.53" in md
    assert (out / "report" / "report.html").read_text().startswith("<!doctype html>")
    for name in ("completion.png", "fig5_wrist.png", "fig6_head.png", "fig9_model.png"):
        assert (out / "report" / name).read_bytes()[:8] == PNG_MAGIC, name
        assert f"({name})" in md
