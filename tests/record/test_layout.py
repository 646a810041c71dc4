"""deploy/foxglove-layout.json names only topics (and fields) a recording has."""

from __future__ import annotations

import json
import re
from pathlib import Path

from mcap.reader import make_reader

LAYOUT = Path(__file__).resolve().parents[2] / "deploy" / "foxglove-layout.json"


def _topics_and_paths(layout: dict) -> tuple[set[str], set[str]]:
    topics, paths = set(), set()
    for panel in layout["configById"].values():
        topics |= set(panel.get("topics", {}))
        for k in ("imageTopic", "calibrationTopic"):
            if k in panel.get("imageMode", {}):
                topics.add(panel["imageMode"][k])
        if "topicPath" in panel:
            topics.add(panel["topicPath"])
        paths |= {p["value"] for p in panel.get("paths", [])}
    return topics, paths


def test_every_topic_and_plotted_field_of_the_layout_is_in_a_recording(recorded_task) -> None:
    topics, paths = _topics_and_paths(json.loads(LAYOUT.read_text()))
    with open(recorded_task.path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {ch.topic: ch for ch in summary.channels.values()}
        assert topics <= set(channels), topics - set(channels)
        fields: dict[str, set[str]] = {}
        for schema, ch, _ in reader.iter_messages():
            if ch.message_encoding == "json" and ch.topic not in fields:
                fields[ch.topic] = set(json.loads(schema.data)["properties"])
    for path in paths:
        topic, field = re.match(r"^(/[^.]+)\.(\w+)", path).groups()
        assert field in fields[topic], path
