"""Checks of the public functions' arguments: a bad one is a RequestError naming it (``key``).

Each check is a few comparisons, done before any computation, so a wrong call fails at once
with the argument's name instead of an AttributeError or a TypeError from deep inside.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from .errors import RequestError

__all__ = ["check_instance", "check_count", "check_real", "check_mapping"]


def check_instance(value: Any, types: type | tuple[type, ...], name: str, what: str) -> None:
    """Raise a RequestError (``key=name``) unless ``value`` is an instance of ``types``.

    ``what`` says what is expected, in words (``"an Effector or a Teleoperator"``).
    """
    if not isinstance(value, types):
        raise RequestError(f"{name} must be {what}, got {type(value).__name__}", key=name)


def check_mapping(value: Any, name: str, *, optional: bool = True) -> None:
    """Raise a RequestError (``key=name``) unless ``value`` is a mapping (or ``None``)."""
    from collections.abc import Mapping

    if value is None and optional:
        return
    if not isinstance(value, Mapping):
        raise RequestError(
            f"{name} must be a mapping of gain names to values (a dict), got "
            f"{type(value).__name__}", key=name,
        )


def check_count(value: Any, name: str, low: int, high: int) -> int:
    """``value`` as an int if it is an integer (not a bool) in ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise RequestError(f"{name} must be an integer from {low} to {high}, got {value!r}",
                           key=name)
    if not low <= value <= high:
        raise RequestError(f"{name} must be from {low} to {high}, got {value}", key=name)
    return int(value)


def check_real(value: Any, name: str, low: float, high: float, *, open_low: bool = False) -> float:
    """``value`` as a float if it is a real number (not a bool, not NaN) in ``[low, high]``
    (``(low, high]`` with ``open_low``); ``high`` may be ``inf``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise RequestError(f"{name} must be a number, got {value!r}", key=name)
    try:
        x = float(value)
    except OverflowError:
        raise RequestError(f"{name} is too large, got an integer of {len(str(value))} digits",
                           key=name) from None
    if math.isnan(x) or x > high or x < low or (open_low and x == low):
        side = "above" if open_low else "from"
        raise RequestError(f"{name} must be {side} {low:g} to {high:g}, got {x:g}", key=name)
    return x
