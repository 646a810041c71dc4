"""deploy/foxglove-layout.json names only topics (and fields) a recording has."""

from __future__ import annotations

import json
import re
from pathlib import Path

from mcap.reader import make_reader

from service.record.views import JSON_SCHEMAS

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
        summary = make_reader(f).get_summary()
    recorded = {ch.topic for ch in summary.channels.values()}
    # a JSON view whose key the short task did not publish (e.g. no goal reported on yet)
    # is still one the recorder makes
    assert topics <= recorded | set(JSON_SCHEMAS), topics - recorded
    for path in paths:
        topic, field = re.match(r"^(/[^.]+)\.(\w+)", path).groups()
        assert field in JSON_SCHEMAS[topic]["properties"], path
