"""Key expressions (Zenoh's: ``*`` one chunk, ``**`` any number) relative to the robot prefix."""

from __future__ import annotations

import zenoh


def check_key_expr(expr: str) -> str:
    """``expr`` if it is a valid relative key expression, else ValueError naming it."""
    if not isinstance(expr, str) or not expr or expr.startswith("/"):
        raise ValueError(f"expected a relative key expression like 'perception/**', got {expr!r}")
    try:
        zenoh.KeyExpr(f"cableplug/x/{expr}")
    except zenoh.ZError as e:
        raise ValueError(f"{expr!r} is not a valid key expression: {e}") from None
    return expr


def parse_keys(text: str | None) -> list[str]:
    """``--keys`` (comma-separated expressions) as a list; None or empty: everything."""
    if not text:
        return ["**"]
    return [check_key_expr(k.strip()) for k in text.split(",") if k.strip()]


class KeyFilter:
    """Whether a relative key matches any of the expressions."""

    def __init__(self, exprs: list[str]) -> None:
        self._exprs = [zenoh.KeyExpr(f"p/{check_key_expr(e)}") for e in exprs]

    def __call__(self, key: str) -> bool:
        try:
            k = zenoh.KeyExpr(f"p/{key}")
        except zenoh.ZError:
            return False
        return any(e.intersects(k) for e in self._exprs)
