"""The command line: help, version, discovery, a broken module, JSON logs, bench bus."""

from __future__ import annotations

import json
import subprocess
import sys
import types

import pytest

from service.cli import main as cli


def run_cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "service.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_help_lists_the_discovered_commands(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for cmd in ("bench", "run"):
        assert cmd in out


def test_version(capsys) -> None:
    with pytest.raises(SystemExit):
        cli.main(["--version"])
    assert capsys.readouterr().out.startswith("cableplug ")


def test_bench_lists_bus(capsys) -> None:
    with pytest.raises(SystemExit):
        cli.main(["bench", "--help"])
    assert "bus" in capsys.readouterr().out


def test_a_module_that_fails_to_import_breaks_only_its_command(monkeypatch, capsys) -> None:
    real_import = cli.importlib.import_module

    def fake_import(name: str):
        if name == "service.cli.run":
            raise ImportError("libfoo.so.1: cannot open shared object file")
        return real_import(name)

    monkeypatch.setattr(cli.importlib, "import_module", fake_import)
    assert cli.main(["run", "--anything"]) == 2
    assert "the command 'run' is not available: ImportError: libfoo.so.1" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        cli.main(["bench", "bus", "--help"])  # the others still work
    assert exit_.value.code == 0


def test_command_exit_code_and_errors_are_returned(monkeypatch, capsys) -> None:
    def register(subparsers):
        p = subparsers.add_parser("boom")
        p.set_defaults(func=lambda args: 1 / 0)
        q = subparsers.add_parser("three")
        q.set_defaults(func=lambda args: 3)

    fake = types.ModuleType("service.cli.fake")
    fake.register = register
    real_discover = cli.discover

    def discover(package, subparsers, skip):
        real_discover(package, subparsers, skip)
        if package == "service.cli":
            fake.register(subparsers)

    monkeypatch.setattr(cli, "discover", discover)
    assert cli.main(["three"]) == 3
    assert cli.main(["boom"]) == 1
    assert "cableplug boom: ZeroDivisionError" in capsys.readouterr().err


def test_json_log_lines(capsys) -> None:
    import logging

    from service.cli.logs import setup_logging

    setup_logging("info", "json")
    try:
        logging.getLogger("cableplug.test").warning("hello %s", "there")
        line = capsys.readouterr().err.strip().splitlines()[-1]
        rec = json.loads(line)
        assert rec["msg"] == "hello there" and rec["level"] == "warning"
        assert rec["logger"] == "cableplug.test"
    finally:
        logging.getLogger().handlers.clear()


@pytest.mark.slow
def test_bench_bus_writes_its_figures(tmp_path) -> None:
    out = tmp_path / "bus.json"
    proc = run_cli("bench", "bus", "--seconds", "3", "--points", "2000", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    raw_name = "raw zenoh-python ArmState bytes@100Hz"
    assert set(data["bus"]) == {raw_name, "ArmState@100Hz", "CableCloud@30Hz"}
    arm = data["bus"]["ArmState@100Hz"]
    assert arm["sent"] == 100 and arm["received"] > 90 and arm["decode_errors"] == 0
    lat = arm["latency_us"]
    assert 0 < lat["p50"] <= lat["p99"] <= lat["max"]
    # the hop's steps: decoded in the callback, then handed over, within the whole hop
    assert 0 < arm["put_to_decoded_us"]["p50"] and 0 <= arm["handover_us"]["p50"]
    assert arm["put_to_decoded_us"]["max"] <= lat["max"]
    raw = data["bus"][raw_name]
    assert raw["sent"] == 100 and raw["received"] > 90 and raw["latency_us"]["p50"] > 0
    assert "hop: put -> coroutine" in proc.stdout
    assert data["codec"]["CableCloud[2000]"]["bytes"] > 2000 * 12
    assert "ArmState@100Hz" in proc.stdout
