"""The design methods' names, importing nothing (the command line's parser offers them)."""

from __future__ import annotations

METHODS: tuple[str, ...] = ("grid", "nlp", "placement", "lmi")
"""Design methods: batch grid, CasADi/IPOPT, pole placement, H∞-like LMI iteration."""
