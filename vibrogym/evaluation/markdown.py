"""Markdown tables whose cells cannot break out of their table.

Cells hold names read from stores, suites and agent files (env ids, labels, scenario
names, notes), which the project does not control once a store comes from elsewhere. A
``|`` would split a cell, a newline end the table, and ``<`` open raw HTML where the
Markdown is rendered (GitHub, a docs site): :func:`cell` escapes exactly those (``<`` as
``&lt;``; without a ``<`` no tag can start, so ``>`` and ``&`` stay), so text such as
"``>= 5``" stays as written in a terminal.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["cell", "table"]


def cell(text) -> str:
    """``text`` as one Markdown table cell (see the module docstring)."""
    out = " ".join(str(text).split())  # newlines and tabs become spaces
    for raw, escaped in (("<", "&lt;"), ("|", "\\|")):
        out = out.replace(raw, escaped)
    return out


def table(columns: Iterable, rows: Iterable[Iterable]) -> list[str]:
    """The lines of a Markdown table: header, rule, one line per row, every cell escaped."""
    cols = [cell(c) for c in columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return lines
