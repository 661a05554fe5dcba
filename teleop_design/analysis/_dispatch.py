"""The analyses of a digital system, found by name rather than imported.

The generic analyses (``spectrum``, ``margins``, ``criteria``, ...) take a system with a
digital controller and hand it to :mod:`teleop_design.analysis.sampled`, which builds on
their result types and helpers. So that this does not make an import circle, the sampled
package registers its implementations here (it is imported by ``analysis/__init__.py``, so
they are registered before any analysis runs) and the generic analyses look them up by name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["digital", "is_digital", "register"]

_DIGITAL: dict[str, Callable[..., Any]] = {}


def register(**implementations: Callable[..., Any]) -> None:
    """Record the digital implementation of each named analysis."""
    _DIGITAL.update(implementations)


def digital(name: str) -> Callable[..., Any]:
    """The digital implementation registered as ``name``."""
    return _DIGITAL[name]


def is_digital(system: object) -> bool:
    """Whether ``system`` runs a digital controller or is a sampled-data loop."""
    from ..models.digital import SampledLoop

    return isinstance(system, SampledLoop) or bool(getattr(system, "digital", False))
