"""`cableplug bench rod` runs (in-process, short) and its figures are sane."""

from __future__ import annotations

import argparse
import json

from service.bench import rod as bench_rod


def test_bench_rod_runs_and_reports(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    bench_rod.register(parser.add_subparsers())
    out = tmp_path / "rod.json"
    args = parser.parse_args(
        ["rod", "--profile", "power", "--steps", "400", "--nodes", "21", "--json", str(out)]
    )
    assert args.func(args) == 0
    assert "steady" in capsys.readouterr().out
    result = json.loads(out.read_text())["results"][0]
    assert result["profile"] == "power" and result["initial_solve"]["converged"]
    assert result["unplugged_at_s"] is not None  # the pull beat the magnets
    steady = result["steady"]
    assert steady["converged_share"] > 0.95 and steady["cpu_median_ms"] > 0
    assert result["max_strain"] < 0.01


def test_bench_rod_rejects_bad_arguments():
    parser = argparse.ArgumentParser()
    bench_rod.register(parser.add_subparsers())
    args = parser.parse_args(["rod", "--steps", "10"])
    assert args.func(args) == 2
