"""`cableplug record` as a user runs it, in its own process, connected to a bus: every message
published while it listens is in its file, and `replay` in another process puts them back."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

from schemas.base import Header
from schemas.codec import decode
from schemas.messages import Phase, TaskStatus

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
            "task/**",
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
    try:
        # the recorder's subscriber has reached this session (Publisher.matched is the status
        # object, always true: its .matching is the flag)
        while not pub._zpub.matching_status.matching:
            await asyncio.sleep(0.05)
        await asyncio.sleep(0.5)
        n = 50
        for i in range(n):
            st = TaskStatus(header=Header(stamp_ns=i), task_id=i, phase=Phase.IDLE, running=False)
            assert pub.put(st)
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
        ids = [
            decode(m.data, TaskStatus).task_id
            for _, c, m in make_reader(f).iter_messages()
            if c.topic == "task/status"
        ]
    assert ids == list(range(n)), sorted(set(range(n)) - set(ids))
    assert stats["per_key"] == {"task/status": n} and stats["dropped_queue"] == 0


def test_replay_of_a_missing_or_foreign_file_is_a_clear_error(tmp_path, capsys) -> None:
    from service.cli.main import main

    bad = tmp_path / "not.mcap"
    bad.write_bytes(b"hello")
    for path in (tmp_path / "missing.mcap", bad):
        assert main(["replay", str(path)]) == 2
        err = capsys.readouterr().err
        assert "cableplug replay:" in err and str(path) in err
