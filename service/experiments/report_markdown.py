"""The report's Markdown: pipe tables, and the HTML twin of the subset the report uses
(headings, paragraphs, list items, pipe tables, images, inline code), without a dependency."""

from __future__ import annotations

import html
import re
from typing import Any


def md_table(headers: list[str], rows: list[list[Any]]) -> str:
    def cell(v: Any) -> str:
        if v is None:
            return "-"
        return f"{v:.2f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def md_to_html(md: str) -> str:
    """The report's Markdown subset (headings, paragraphs, lists, pipe tables, images) as HTML."""
    out: list[str] = []
    rows: list[str] = []

    def inline(t: str) -> str:
        t = html.escape(t)
        t = re.sub(
            r"!\[([^\]]*)\]\(([^)]+)\)", r'<img alt="\1" src="\2" style="max-width:100%">', t
        )
        return re.sub(r"`([^`]+)`", r"<code>\1</code>", t)

    def flush() -> None:
        if rows:
            body = [r for r in rows if not re.fullmatch(r"\|(-+\|)+", r)]
            cells = [[c.strip() for c in r.strip("|").split("|")] for r in body]
            html_rows = []
            for i, row in enumerate(cells):
                tag = "th" if i == 0 else "td"
                html_rows.append(
                    "<tr>" + "".join(f"<{tag}>{inline(c)}</{tag}>" for c in row) + "</tr>"
                )
            out.append(
                "<table border=1 cellspacing=0 cellpadding=3>" + "".join(html_rows) + "</table>"
            )
            rows.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            rows.append(line)
            continue
        flush()
        if m := re.match(r"(#+) (.*)", line):
            out.append(f"<h{len(m[1])}>{inline(m[2])}</h{len(m[1])}>")
        elif line.startswith("- "):
            out.append(f"<li>{inline(line[2:])}</li>")
        elif line.strip():
            out.append(f"<p>{inline(line)}</p>")
    flush()
    return (
        "<!doctype html><meta charset=utf-8><title>cableplug report</title>"
        "<body style='font-family:sans-serif;max-width:60em'>" + "\n".join(out) + "</body>"
    )
