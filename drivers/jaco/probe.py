"""Is there a JACO on the bus? Kinova's SDK asked safely, in a process of its own.

    python -m drivers.jaco.probe /usr/lib/USBCommandLayerUbuntu.so

prints one JSON object: ``init`` (InitAPI's code), ``devices`` (serials, when InitAPI succeeded),
``close`` (CloseAPI's code), or ``error`` (the library could not be loaded). The calls are those
a safe start-up makes: InitAPI, then GetDevices only when InitAPI succeeded, then CloseAPI (safe
whatever InitAPI returned). A child process keeps a misbehaving SDK (a crash inside it) away from
the caller: :func:`probe` reports a signal as a problem.
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

from drivers.jaco.errors import NO_ERROR_KINOVA


def _ask(path: str) -> dict[str, Any]:
    from drivers.jaco.sdk import KinovaSDK
    from drivers.protocol import DriverError

    try:
        sdk = KinovaSDK(path)
    except DriverError as e:
        return {"error": str(e)}
    out: dict[str, Any] = {"init": int(sdk.lib.InitAPI())}
    if out["init"] == NO_ERROR_KINOVA:
        try:
            out["devices"] = [d.SerialNumber.decode(errors="replace") for d in sdk.get_devices()]
        except DriverError as e:
            out["devices_error"] = str(e)
    out["close"] = int(sdk.lib.CloseAPI())
    return out


def probe(path: str, timeout_s: float = 30.0) -> dict[str, Any]:
    """:func:`_ask` in a child process; a crash or a hang becomes ``error``."""
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "drivers.jaco.probe", path],
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
    except subprocess.TimeoutExpired:
        return {"error": f"the SDK did not answer within {timeout_s:g} s"}
    if proc.returncode < 0:
        return {"error": f"the SDK crashed (signal {-proc.returncode}) while probing"}
    try:
        return json.loads(proc.stdout.strip().splitlines()[-1])
    except (json.JSONDecodeError, IndexError):
        return {"error": f"the probe failed: {proc.stderr.strip()[-300:] or 'no output'}"}


def main() -> int:
    print(json.dumps(_ask(sys.argv[1])), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
