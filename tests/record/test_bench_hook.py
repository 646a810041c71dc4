"""`bench plug --record DIR`: one MCAP file per trial, named in the trial's record and linked
from the report's list of failed trials."""

from __future__ import annotations

import argparse
import asyncio

from mcap.reader import make_reader

from service.config import ServiceConfig
from service.experiments.report_sections import _recording_link
from service.experiments.runs import recording_path
from sim.harness.trials import run_trial, trial_config


def test_one_file_per_trial_under_the_folder(tmp_path) -> None:
    args = argparse.Namespace(record=str(tmp_path / "rec"))
    a, b = recording_path(args, 0, 3, "power"), recording_path(args, 1, 4, "power")
    assert a != b and a.endswith("trial-001-power-seed3.mcap")
    assert recording_path(argparse.Namespace(), 0, 3, "power") is None


def test_a_failed_trial_links_its_recording() -> None:
    t = {"extra": {"recording": "rec/trial-002-hdmi-seed5.mcap"}}
    assert (
        _recording_link(t)
        == " (recording: [trial-002-hdmi-seed5.mcap](rec/trial-002-hdmi-seed5.mcap))"
    )
    assert _recording_link({"extra": {}}) == ""


def test_a_recorded_trial_keeps_its_bus_with_the_camera_frames(tmp_path) -> None:
    path = tmp_path / "trial.mcap"
    cfg = trial_config(ServiceConfig(), seed=1, cable="power", initial="middle", speed=1.0)
    trial = asyncio.run(run_trial(cfg, timeout_s=20.0, stop_after="initialize", record_path=path))
    assert trial.extra["recording"] == str(path)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {ch.topic for ch in summary.channels.values()}
    assert {"camera/wrist/frame", "task/status", "arm/state", "/camera/wrist/color"} <= topics
