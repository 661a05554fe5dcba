"""Markdown tables for the reports the package writes (the design report, the reproduction)."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["table"]


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """The lines of a Markdown table (``|`` in a cell escaped), then a blank line."""
    out = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    return out + [""]
