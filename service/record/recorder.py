"""The recording pipeline: bus -> bounded queue -> writer thread -> Foxglove sinks.

::

    rec = Recorder(bus, clock, keys=["**"], path="run.mcap")       # and/or viewer=ViewerConfig
    rec.start()
    ...
    rec.close()          # drains the queue, finishes the file; rec.stats() says what was kept

What this process publishes comes through the bus's in-process tap (``Bus.tap``: the encoded
bytes the publisher made, the same object, on the publishing thread), what other processes
publish through a Zenoh subscriber per key expression that takes only other sessions' samples
(``allowed_origin=REMOTE``; on Zenoh's threads, which copy the bytes out): each message once.
Either stamps it with the clock (the file's log time) and queues it; it never blocks and never
decodes: a message that does not fit the queue (``queue_mb``) is dropped and counted. One
writer thread drains the queue in batches (every 20 ms): every message goes to its lossless
channel (``raw``), the viewed ones also through ``views`` to Foxglove's schemas. The channels
live in a foxglove-sdk ``Context`` whose sinks are the MCAP file (foxglove-sdk's writer) and,
with ``[viewer]``, the WebSocket server: both see the same channels. The event loop and the 100 Hz
control loop never wait for any of it.

Only samples put on the bus are recorded (not queries, replies or liveliness tokens).
"""

from __future__ import annotations

import datetime
import logging
import os
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import zenoh
from foxglove import Context, open_mcap
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from service.bus.allocator import keep_large_blocks
from service.bus.ratelog import RateLimitedLog
from service.record.config import RecordConfig, ViewerConfig
from service.record.keys import check_key_expr
from service.record.queue import ByteQueue
from service.record.raw import RawChannels
from service.record.views import Views

log = logging.getLogger("cableplug.record")

PROFILE = "cableplug"
"""The MCAP profile of the files (header record)."""

_COMPRESSION = {"none": None, "lz4": MCAPCompression.Lz4, "zstd": MCAPCompression.Zstd}
_SIZE_CHECK_S = 0.5
_BATCH_S = 0.02  # the writer drains the queue at most this often


def resolve_path(template: str, now: datetime.datetime | None = None) -> Path:
    """The file of a ``[record] path``: ``{time}`` -> UTC start time; folders created."""
    now = now or datetime.datetime.now(datetime.UTC)
    path = Path(template.replace("{time}", now.strftime("%Y%m%dT%H%M%SZ")))
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_options(compression: str) -> MCAPWriteOptions:
    """Chunked, indexed, with a summary; no CRC over the data (it costs ~3x the write itself on
    camera frames), compression as configured, in the writer thread only."""
    return MCAPWriteOptions(
        compression=_COMPRESSION[compression],
        profile=PROFILE,
        chunk_size=4 << 20,
        calculate_chunk_crcs=False,
        calculate_data_section_crc=False,
        compression_threads=0,
    )


def _lower_priority(nice: int) -> None:
    """This thread's nice value +``nice`` (Linux: per thread), so that on a busy machine the
    scheduler runs the event loop's thread before the writer's."""
    if nice <= 0:
        return
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
    except (OSError, AttributeError) as e:
        log.debug("record: cannot lower the writer's priority: %s", e)


class Recorder:
    """Records ``keys`` of ``bus`` into ``path`` (None: no file) and/or serves them live
    (``viewer``). See the module docstring."""

    def __init__(
        self,
        bus: Any,
        clock: Any,
        keys: list[str] | None = None,
        *,
        path: str | Path | None = None,
        options: RecordConfig | None = None,
        viewer: ViewerConfig | None = None,
        metadata: dict[str, str] | None = None,
    ) -> None:
        self.options = options or RecordConfig()
        self.keys = [check_key_expr(k) for k in (keys or self.options.keys)]
        self.bus, self.clock = bus, clock
        self.path = Path(path) if path is not None else None
        self.viewer_cfg = viewer
        self.metadata = metadata or {}
        self.context = Context()
        self.server: Any = None
        self.port: int | None = None
        self.received: Counter[str] = Counter()
        self.written: Counter[str] = Counter()
        self.dropped_queue = 0
        self.dropped_size = 0
        self.cpu_s = 0.0
        self.bytes_written = 0
        self._queue = ByteQueue(int(self.options.queue_mb * 1e6))
        self._lock = threading.Lock()
        self._writer: Any = None
        self._subs: list[zenoh.Subscriber] = []
        self._taps: list[Any] = []
        self._thread: threading.Thread | None = None
        self._ratelog = RateLimitedLog(log)
        o = self.options
        self._views = Views(self.context, o.image_rate_hz, o.view_rate_hz, o.depth_images)
        self._raw = RawChannels(self.context)
        self._prefix_len = len(bus.prefix) + 1
        self._closed = False

    # -- start ---------------------------------------------------------------------------------

    def start(self) -> Recorder:
        """Open the sinks, start the writer thread, subscribe. Errors (a file that cannot be
        created, a port in use) raise before anything is subscribed."""
        keep_large_blocks()  # frame-sized buffers reused, not faulted in again per message
        if self.path is not None:
            self._writer = open_mcap(
                self.path,
                context=self.context,
                allow_overwrite=True,
                writer_options=write_options(self.options.compression),
            )
            meta = {"robot": self.bus.robot, "keys": ",".join(self.keys), **self.metadata}
            self._writer.write_metadata("cableplug", meta)
        if self.viewer_cfg is not None:
            from service.record.viewer import start_viewer

            self.server = start_viewer(self.viewer_cfg, self.context)
            self.port = self.server.port
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._thread.start()
        for expr in self.keys:
            self._taps.append(self.bus.tap(expr, self._take))
            self._subs.append(
                self.bus.session.declare_subscriber(
                    self.bus.key(expr), self._on_sample, allowed_origin=zenoh.Locality.REMOTE
                )
            )
        what = [f"file {self.path}"] if self.path else []
        if self.port is not None and self.viewer_cfg is not None:
            what.append(f"viewer ws://{self.viewer_cfg.host}:{self.port}")
        log.info("record: %s, keys %s", ", ".join(what) or "nothing", ",".join(self.keys))
        return self

    # -- bus side (Zenoh's and publishers' threads) ---------------------------------------------

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """Another session's sample (Zenoh's thread)."""
        try:
            if sample.kind == zenoh.SampleKind.PUT:
                self._take(str(sample.key_expr), sample.payload.to_bytes())
        except Exception:  # never into Zenoh's thread
            log.exception("record: unexpected error in the bus callback")

    def _take(self, full_key: str, data: bytes) -> None:
        """Stamp and queue one message (any thread: Zenoh's, or a publisher's through the tap).
        Never raises, never blocks."""
        try:
            key = full_key[self._prefix_len :]
            t_ns = self.clock.now_ns()
            ok = self._queue.put((key, data, t_ns), len(data))
            with self._lock:
                self.received[key] += 1
                if not ok:
                    self.dropped_queue += 1
            if not ok:
                self._ratelog.warning(
                    "queue", f"record: queue full ({self.options.queue_mb:g} MB): dropped {key}"
                )
        except Exception:  # never into a publisher's or Zenoh's thread
            log.exception("record: unexpected error taking a message")

    # -- writer thread -------------------------------------------------------------------------

    def _drain(self) -> None:
        """Every ``_BATCH_S`` (later when behind), everything queued: one wake-up per batch,
        not per message."""
        _lower_priority(self.options.writer_nice)
        cpu0 = time.thread_time()
        next_check = time.monotonic() + _SIZE_CHECK_S
        next_wake = time.monotonic()
        while True:
            now = time.monotonic()
            next_wake = max(next_wake + _BATCH_S, now)
            items = self._queue.get_all(next_wake - now)
            if not items and self._queue.closed:
                break
            for key, data, t_ns in items:
                try:
                    self._write(key, data, t_ns)
                except Exception as e:  # a bad message must not stop the recording
                    self._ratelog.warning(f"write:{key}", f"record: {key}: {type(e).__name__}: {e}")
                time.sleep(0)  # hand the GIL over between messages: the event loop waits least
            if time.monotonic() >= next_check:
                next_check = time.monotonic() + _SIZE_CHECK_S
                self._check_size()
            self.cpu_s = time.thread_time() - cpu0
        self.cpu_s = time.thread_time() - cpu0

    def _write(self, key: str, data: bytes, t_ns: int) -> None:
        if self._writer is None and self.server is None:
            with self._lock:
                self.dropped_size += 1
            return
        self._raw.log(key, data, t_ns)
        self.written[key] += 1
        try:
            self._views.handle(key, data, t_ns)
        except Exception as e:  # a view's defect: the raw channel has the message
            self._views.errors += 1
            self._ratelog.warning(f"view:{key}", f"record: view of {key}: {type(e).__name__}: {e}")

    def _check_size(self) -> None:
        if self._writer is None or self.path is None:
            return
        try:
            self.bytes_written = os.path.getsize(self.path)
        except OSError:
            return
        if self.bytes_written >= self.options.max_size_mb * 1e6:
            log.warning(
                "record: %s reached %.0f MB ([record] max_size_mb): closed; later messages are "
                "dropped",
                self.path,
                self.bytes_written / 1e6,
            )
            self._close_file()

    def _close_file(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
            if self.path is not None:
                self.bytes_written = os.path.getsize(self.path)

    # -- stop ----------------------------------------------------------------------------------

    def close(self) -> dict[str, Any]:
        """Unsubscribe, write what is queued, finish the file, stop the viewer. Idempotent;
        returns :meth:`stats`."""
        if self._closed:
            return self.stats()
        self._closed = True
        for tap in self._taps:
            tap.close()
        self._taps.clear()
        for sub in self._subs:
            try:
                sub.undeclare()
            except zenoh.ZError as e:
                log.debug("record: undeclare: %s", e)
        self._subs.clear()
        self._queue.close()
        if self._thread is not None:
            self._thread.join()
        self._close_file()
        if self.server is not None:
            self.server.stop()
        s = self.stats()
        log.info(
            "record: %d messages on %d keys%s; dropped %d (queue full), %d (size limit); "
            "writer thread %.2f CPU-s",
            s["written"],
            len(self.written),
            f" into {self.path} ({s['bytes'] / 1e6:.1f} MB)" if self.path else "",
            s["dropped_queue"],
            s["dropped_size"],
            s["cpu_s"],
        )
        return s

    def stats(self) -> dict[str, Any]:
        """Counts so far: received, written, dropped (queue, size), per key; bytes, CPU."""
        with self._lock:
            received = dict(self.received)
            dq, ds = self.dropped_queue, self.dropped_size
        return {
            "path": str(self.path) if self.path else None,
            "received": sum(received.values()),
            "written": sum(self.written.values()),
            "dropped_queue": dq,
            "dropped_size": ds,
            "per_key": {k: self.written.get(k, 0) for k in sorted(received)},
            "views": dict(self._views.counts),
            "view_errors": self._views.errors,
            "bytes": self.bytes_written,
            "cpu_s": self.cpu_s,
        }
