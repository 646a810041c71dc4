"""`[record]` / `[viewer]` in the configuration file: defaults off, bad values named."""

from __future__ import annotations

import pytest

from service.config import ConfigError, load_config
from service.record.keys import KeyFilter, parse_keys


def test_recording_and_viewer_are_off_by_default_and_the_viewer_on_loopback() -> None:
    cfg = load_config(None)
    assert not cfg.record.enabled and not cfg.viewer.enabled and not cfg.record.camera_frames
    assert cfg.viewer.host == "127.0.0.1"


def test_the_sections_load_and_bad_values_are_named(tmp_path) -> None:
    good = tmp_path / "good.toml"
    good.write_text(
        '[record]\nenabled = true\npath = "r/{time}.mcap"\nkeys = ["perception/**", "arm/state"]'
        "\ncamera_frames = true\nmax_size_mb = 10\n[viewer]\nenabled = true\nport = 0\n"
    )
    cfg = load_config(good)
    assert cfg.record.keys == ["perception/**", "arm/state"] and cfg.viewer.port == 0
    for text, where in (
        ("[record]\nkeys = ['/abs']", "record.keys"),
        ("[record]\nmax_size_mb = 0", "record.max_size_mb"),
        ("[record]\ncompression = 'gzip'", "record.compression"),
        ("[viewer]\nport = 70000", "viewer.port"),
        ("[viewer]\nhots = 'x'", "viewer.hots"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ConfigError, match=where.replace(".", r"\.")):
            load_config(bad)


def test_key_expressions_match_as_zenoh_does() -> None:
    f = KeyFilter(parse_keys("perception/*,camera/**"))
    assert f("perception/socket") and f("camera/wrist/frame")
    assert not f("perception/a/b") and not f("model/cable")
    assert parse_keys(None) == ["**"]
    with pytest.raises(ValueError, match="key expression"):
        parse_keys("a//b")
