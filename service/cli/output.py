"""Output helpers shared by commands and benchmarks: ``--json FILE``, progress on stderr, tables.

Results go to stdout (a table for people) and, with ``--json FILE``, the same figures as JSON;
progress lines go to stderr so that stdout stays clean for pipes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def add_json_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--json FILE`` (``-`` for stdout)."""
    p.add_argument(
        "--json", metavar="FILE", help="also write the figures as JSON to FILE (- = stdout)"
    )


def _clean(obj: Any) -> Any:
    """JSON-safe: NaN/inf become null, numpy scalars and arrays plain numbers and lists."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _clean(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(path: str | None, data: Any) -> None:
    """Write ``data`` as indented JSON to ``path`` (nothing if None, stdout if ``-``)."""
    if not path:
        return
    text = json.dumps(_clean(data), indent=2, sort_keys=True, default=str) + "\n"
    if path == "-":
        sys.stdout.write(text)
    else:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text)
        progress(f"wrote {path}")


def progress(msg: str) -> None:
    """A progress line on stderr (flushed at once)."""
    print(f"cableplug: {msg}", file=sys.stderr, flush=True)


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A plain text table, columns right-aligned except the first; floats as %.1f."""
    cells = [[_cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(headers)]

    def line(values: Sequence[str]) -> str:
        first = values[0].ljust(widths[0])
        rest = [v.rjust(w) for v, w in zip(values[1:], widths[1:], strict=True)]
        return "  ".join([first, *rest])

    out = [line(list(headers)), line(["-" * w for w in widths])]
    out += [line(r) for r in cells]
    return "\n".join(out)


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.1f}"
    return str(v)
