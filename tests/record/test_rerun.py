"""Replay of a recorded simulated task through perception and modelling gives the models of the
live run, and a plain replay puts every message back byte for byte, in order."""

from __future__ import annotations

from collections import Counter

import zenoh

from service.bus import Bus
from service.bus.loopback import loopback_config
from service.clock import MonotonicClock
from service.record.replay import read_recording, recorded_keys, replay
from service.record.rerun import compare_models, recorded_models, rerun


async def test_perception_and_modelling_on_the_replay_make_the_live_models(recorded_task) -> None:
    recorded = recorded_models(recorded_task.path)
    assert sum(m.valid for m in recorded) >= 3, "the live run made too few valid models"
    with Bus.open(loopback_config(), robot="jaco", clock=MonotonicClock()) as bus:
        stats, models, perception = await rerun(bus, recorded_task.cfg, recorded_task.path)
    assert stats.published["camera/wrist/frame"] == recorded_task.sent["camera/wrist/frame"]
    assert "perception/cable_cloud" not in stats.published  # made again, not replayed
    diff = compare_models(recorded, models)
    # every frame made a cloud again; modelling (a queue of one) may skip a cloud when the
    # machine is loaded, as it may live: most, not all, clouds are modelled in both runs
    assert perception.counters["cable_frames"] >= stats.published["camera/wrist/frame"]
    assert diff.matched >= 0.8 * len(recorded), diff
    assert diff.same_validity == diff.matched, diff.examples
    assert diff.mismatched_sample_counts == 0
    assert diff.max_coef_diff <= 1e-9 and diff.max_sample_diff_m <= 1e-9, diff
    assert diff.max_tip_diff_m <= 1e-9, diff


async def test_replay_puts_back_every_message_byte_for_byte_in_order(recorded_task) -> None:
    keys = ["task/**", "control/status", "model/cable"]
    want = [(r.key, r.data) for r in read_recording(recorded_task.path, keys)]
    got: list[tuple[str, bytes]] = []
    with Bus.open(loopback_config(), robot="other", clock=MonotonicClock()) as bus:
        prefix = len(bus.prefix) + 1

        def on_sample(sample: zenoh.Sample) -> None:
            got.append((str(sample.key_expr)[prefix:], sample.payload.to_bytes()))

        sub = bus.session.declare_subscriber(bus.key("**"), on_sample)
        stats = await replay(bus, recorded_task.path, keys, speed=20.0)
        sub.undeclare()
    assert stats.total == len(want) and stats.failed == 0
    assert got == want
    counts = Counter(k for k, _ in want)
    assert {k: counts[k] for k in counts} == {
        k: n for k, n in recorded_keys(recorded_task.path).items() if k in counts
    }
