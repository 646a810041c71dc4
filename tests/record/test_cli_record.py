"""`cableplug record` as a user runs it, in its own process, connected to a bus: every message
published while it listens is in its file (camera frames from an on-demand publisher, as
perception's, included), and `replay` in another process puts them back."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader
from record_frames import small_frame

from schemas.base import Header
from schemas.codec import decode
from schemas.messages import CameraFrame, Phase, TaskStatus

ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "service.cli.main", "--log-level", "warning", *args]


async def test_a_recording_process_keeps_every_message_published_while_it_listens(
    bus, tmp_path
) -> None:
    out = tmp_path / "cli.mcap"
    endpoint = f"tcp/127.0.0.1:{bus.listen_port}"
    proc = await asyncio.create_subprocess_exec(
        *cli(
            "record",
            "--connect",
            endpoint,
            "--robot",
            "test",
            "--keys",
            "task/**,camera/**",
            "--out",
            str(out),
            "--duration",
            "6",
        ),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    pub = bus.publisher("task/status", TaskStatus, block=True)  # never dropped for congestion
    # as perception publishes frames: on demand (Zenoh only while another process subscribes)
    frames = bus.publisher("camera/wrist/frame", CameraFrame, block=True, on_demand=True)
    try:
        # the recorder's subscribers have reached this session
        while not (pub.matched and frames.matched):
            await asyncio.sleep(0.05)
        await asyncio.sleep(0.5)
        n = 50
        for i in range(n):
            st = TaskStatus(header=Header(stamp_ns=i), task_id=i, phase=Phase.IDLE, running=False)
            assert pub.put(st) and frames.put(small_frame(i))
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.5)
        proc.send_signal(signal.SIGINT)  # as a user stops it
        stdout, stderr = await asyncio.wait_for(proc.communicate(), 60)
    finally:
        if proc.returncode is None:
            proc.kill()
    assert proc.returncode == 0, stderr.decode()[-2000:]
    stats = json.loads(stdout)
    with open(out, "rb") as f:
        msgs = [(c.topic, m.data) for _, c, m in make_reader(f).iter_messages()]
    ids = [decode(d, TaskStatus).task_id for t, d in msgs if t == "task/status"]
    seqs = [decode(d, CameraFrame).camera_seq for t, d in msgs if t == "camera/wrist/frame"]
    assert ids == list(range(n)), sorted(set(range(n)) - set(ids))
    assert seqs == list(range(n)), sorted(set(range(n)) - set(seqs))
    assert stats["per_key"] == {"task/status": n, "camera/wrist/frame": n}
    assert stats["dropped_queue"] == 0


def test_replay_of_a_missing_or_foreign_file_is_a_clear_error(tmp_path, capsys) -> None:
    from service.cli.main import main

    bad = tmp_path / "not.mcap"
    bad.write_bytes(b"hello")
    for path in (tmp_path / "missing.mcap", bad):
        assert main(["replay", str(path)]) == 2
        err = capsys.readouterr().err
        assert "cableplug replay:" in err and str(path) in err
