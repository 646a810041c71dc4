"""``service.cli.common.run_then_exit``, the end of `cableplug serve` and `cableplug sim serve`:
the process ends with the coroutine's exit code once the coroutine returned, even while a
worker thread is still inside a job that never ends (``asyncio.run`` would wait for it)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.timeout(120)
REPO = Path(__file__).resolve().parents[2]

DAEMON = """
import asyncio, logging, threading
from service.cli.common import run_then_exit

async def main() -> int:
    loop = asyncio.get_running_loop()
    started = asyncio.Event()
    def job() -> None:  # a worker's job that outlives the service (it never ends)
        loop.call_soon_threadsafe(started.set)
        threading.Event().wait()
    loop.run_in_executor(None, job)
    await started.wait()
    logging.getLogger("test").warning("service stopped")
    return 3

run_then_exit(main())
"""


def test_the_process_ends_with_the_code_while_a_worker_thread_is_still_busy() -> None:
    p = subprocess.run(
        [sys.executable, "-c", DAEMON],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=90,  # a hang guard: with asyncio.run this process would never end
    )
    assert p.returncode == 3, p.stderr
    assert "service stopped" in p.stderr  # the logs were flushed before the end


def test_a_coroutine_that_raises_is_said_and_ends_the_process_with_1() -> None:
    script = (
        "from service.cli.common import run_then_exit\n"
        "async def main() -> int:\n"
        "    raise RuntimeError('the drivers would not open')\n"
        "run_then_exit(main())\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=90
    )
    assert p.returncode == 1
    assert "RuntimeError: the drivers would not open" in p.stderr
