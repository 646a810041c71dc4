"""Putting a recording back on the bus with its original timing (``cableplug replay``).

Only the lossless channels (message encoding ``cableplug-msgpack``) are replayed, each on its
own key under this bus's ``cableplug/{robot}/``, byte for byte (stamps included: they are the
recorded run's). The schedule is the file's log times (when each message was seen on the bus)
divided by ``speed``, on the replaying process's clock. Publishers use congestion control
BLOCK: a replay waits rather than drops.
"""

from __future__ import annotations

import asyncio
import logging
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh
from mcap.exceptions import McapError
from mcap.reader import make_reader

from service.record.keys import KeyFilter
from service.record.raw import MESSAGE_ENCODING

log = logging.getLogger("cableplug.record")

SETTLE_S = 0.5
"""Pause between declaring the publishers and the first message (Zenoh's matching)."""


class RecordingError(ValueError):
    """A file that is not a readable cableplug recording: the file and why."""


@dataclass
class Recorded:
    """One lossless message of a recording."""

    key: str
    log_time_ns: int
    data: bytes


@dataclass
class ReplayStats:
    published: Counter[str] = field(default_factory=Counter)
    failed: int = 0
    duration_s: float = 0.0

    @property
    def total(self) -> int:
        return sum(self.published.values())


def recorded_keys(path: str | Path) -> dict[str, int]:
    """The lossless keys of a recording and their message counts (from its summary)."""
    with _open(path) as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception as e:  # the reader raises McapError, struct.error, ValueError ...
            raise RecordingError(f"{path}: not a readable MCAP file: {e}") from None
        if summary is None or summary.statistics is None:
            raise RecordingError(f"{path}: no summary (an unfinished recording?)")
        counts = summary.statistics.channel_message_counts
        return {
            ch.topic: counts.get(cid, 0)
            for cid, ch in summary.channels.items()
            if ch.message_encoding == MESSAGE_ENCODING
        }


def read_recording(
    path: str | Path, keys: list[str] | None = None, exclude: list[str] | None = None
) -> Iterator[Recorded]:
    """The lossless messages of ``keys`` (None: all) but ``exclude``, in log-time order."""
    want = KeyFilter(keys or ["**"])
    skip = KeyFilter(exclude) if exclude else None
    with _open(path) as f:
        reader = make_reader(f)
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                key = channel.topic
                if channel.message_encoding != MESSAGE_ENCODING or not want(key):
                    continue
                if skip is not None and skip(key):
                    continue
                yield Recorded(key, message.log_time, message.data)
        except (McapError, ValueError) as e:
            raise RecordingError(f"{path}: {e}") from None


def _open(path: str | Path) -> Any:
    try:
        return open(path, "rb")  # noqa: SIM115 (closed by the callers' with)
    except OSError as e:
        raise RecordingError(f"{path}: cannot open: {e.strerror}") from None


async def replay(
    bus: Any,
    path: str | Path,
    keys: list[str] | None = None,
    *,
    exclude: list[str] | None = None,
    speed: float = 1.0,
    on_message: Callable[[Recorded], None] | None = None,
) -> ReplayStats:
    """Publish the recording's messages on ``bus`` at their recorded pace / ``speed``."""
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed!r}")
    present = recorded_keys(path)
    want = KeyFilter(keys or ["**"])
    skip = KeyFilter(exclude) if exclude else (lambda k: False)
    pubs = {k: bus.raw_publisher(k, block=True) for k in present if want(k) and not skip(k)}
    stats = ReplayStats()
    clock = bus.clock
    try:
        await asyncio.sleep(SETTLE_S)
        it = read_recording(path, keys, exclude)
        t0 = clock.now_ns()
        first: int | None = None
        while True:
            rec = await asyncio.to_thread(next, it, None)
            if rec is None:
                break
            first = rec.log_time_ns if first is None else first
            due = t0 + int((rec.log_time_ns - first) / speed)
            if due > clock.now_ns():
                await clock.sleep_until(due)
            try:
                pubs[rec.key].put_bytes(rec.data)
                stats.published[rec.key] += 1
            except zenoh.ZError as e:
                stats.failed += 1
                log.warning("replay: %s: %s", rec.key, e)
            if on_message is not None:
                on_message(rec)
        stats.duration_s = (clock.now_ns() - t0) * 1e-9
    finally:
        for p in pubs.values():
            p.close()
    return stats
