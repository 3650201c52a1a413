"""Markdown tables: the one way modbot writes them (study reports, sweep and comparison tables,
the tools' summaries), so that every table escapes its cells the same way."""

from __future__ import annotations

from typing import Iterable, Sequence


def _cell(value: object) -> str:
    # A '|' inside a cell would end it; a newline would end the row.
    return str(value).replace("|", "\\|").replace("\n", " ")


def markdown_table(header: Sequence[object], rows: Iterable[Sequence[object]]) -> list[str]:
    """The lines of a GitHub Markdown table: the header, the rule, one line per row."""
    lines = ["| " + " | ".join(map(_cell, header)) + " |", "|" + "---|" * len(header)]
    for row in rows:
        row = list(row)
        if len(row) != len(header):
            raise ValueError(f"a table row has {len(row)} cells, its header {len(header)}")
        lines.append("| " + " | ".join(map(_cell, row)) + " |")
    return lines
