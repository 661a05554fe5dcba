"""The accepted range of every value a user gives, in one table, and the checks that use it.

The ranges are physical: each is wide enough for every real device (a decade or more beyond
any real hardware each way), and a value outside it is a mistake (a wrong unit, a misprint
such as the paper's Km = 51.9×10³ N·m/A, a value meant as "infinite"), not a design. They
also keep the numerics within float64: 1e-300 or 1e300 for a mass, a gain or a delay is
outside every range. SI units throughout (those of
:data:`~teleop_design.params.PARAM_INFO` and ``GAIN_UNITS``).

=====================  ===============================  =========
value                  accepted                          unit
=====================  ===============================  =========
Km                     1e-5 to 1e4                       N·m/A
R                      1e-4 to 1e5                       Ω
Jm                     0, or 1e-10 to 100                kg·m²
Bm                     0 to 1000                         N·m·s/rad
L                      0, or 1e-8 to 100                 H
tau_amp                0, or 1e-9 to 10                  s
G                      0.1 to 1e7                        rad/m
B3, B4, B5, B6         0 to 1e7                          N·s/m
M3, M5, M6             0, or 1e-6 to 1e5                 kg
K4, K5, Ke             0 to 1e12                         N/m
Sp, Sf                 1e-4 to 1e4                       1
Kp                     -1e10 to 1e10                     V/m
Kf                     -1e6 to 1e6                       V/N
Kd                     -1e8 to 1e8                       V·s/m
channel T (each way)   0, or 1e-9 to 1e4                 s
channel order          1 to 10 (an integer)              1
=====================  ===============================  =========

and for the ``[design]`` table :data:`DESIGN_RANGES`: ``common_gain_margin`` 1 to 100,
``min_damping`` 0 to 1, ``spectral_abscissa`` -1e6 to 1e6 rad/s, ``delay_max`` 0 to 1 s,
``Ke_max`` 0 to 1e9 N/m, ``max_drag`` 0 to 1e8 N·s/m, ``max_mass`` 0 to 1e6 kg,
``min_force_reflection`` and ``max_force_reflection`` 0 to 1000, ``force_reflection`` 1e-3 to
1e3, ``Ts_min`` 1e-6 to 1 s (the range of a controller's ``Ts``), and each variable's ``low``
and ``high`` within its gain's range (the sample period ``Ts``'s within ``controller.Ts``'s).

Whether a zero (a massless drive, no inductance) leaves the equations proper is checked when
a model is built, where the structure is known. Analyses that sweep a parameter beyond its
range (a root locus out to infinity) build their models inside :func:`beyond_ranges`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from contextvars import ContextVar
from dataclasses import dataclass

from .errors import RequestError

__all__ = [
    "Range", "PARAM_RANGES", "GAIN_RANGES", "CHANNEL_RANGES", "DESIGN_RANGES",
    "beyond_ranges", "check_number", "ranges_checked", "within_ranges",
]


@dataclass(frozen=True)
class Range:
    """An accepted range: ``low <= x <= high``, or exactly 0 where ``zero`` says so.

    Attributes
    ----------
    low, high
        The bounds, in ``unit``.
    unit
        The SI unit (``"1"`` for a ratio).
    zero
        Whether 0 is accepted besides ``[low, high]`` (a term that may be absent: a mass,
        an inductance, a delay).
    """

    low: float
    high: float
    unit: str
    zero: bool = False

    def __contains__(self, x: object) -> bool:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            return False
        try:
            x = float(x)
        except OverflowError:
            return False
        return (self.zero and x == 0.0) or self.low <= x <= self.high

    def describe(self) -> str:
        """``"0, or 1e-6 to 1e5 kg"``: the range in words, with its unit."""
        unit = "" if self.unit == "1" else f" {self.unit}"
        span = f"{_num(self.low)} to {_num(self.high)}{unit}"
        return f"0, or {span}" if self.zero and self.low > 0 else span


def _num(x: float) -> str:
    """``1e-09`` as ``1e-9``, ``100000`` as ``1e5``: short, exact for the table's values."""
    text = f"{x:g}"
    if abs(x) >= 1e4 and "e" not in text:
        text = f"{x:e}"
    mant, _, exp = text.partition("e")
    if not exp:
        return text
    mant = mant.rstrip("0").rstrip(".") if "." in mant else mant
    return f"{mant}e{int(exp)}"


PARAM_RANGES: dict[str, Range] = {
    "Km": Range(1e-5, 1e4, "N·m/A"),
    "R": Range(1e-4, 1e5, "Ω"),
    "Jm": Range(1e-10, 1e2, "kg·m²", zero=True),
    "Bm": Range(0.0, 1e3, "N·m·s/rad"),
    "L": Range(1e-8, 1e2, "H", zero=True),
    "tau_amp": Range(1e-9, 10.0, "s", zero=True),
    "G": Range(0.1, 1e7, "rad/m"),  # a pulley of radius 10 m down to a 1e7 rad/m screw-gear
    "B3": Range(0.0, 1e7, "N·s/m"),
    "M3": Range(1e-6, 1e5, "kg", zero=True),
    "B4": Range(0.0, 1e7, "N·s/m"),
    "K4": Range(0.0, 1e12, "N/m"),
    "M5": Range(1e-6, 1e5, "kg", zero=True),
    "B5": Range(0.0, 1e7, "N·s/m"),
    "K5": Range(0.0, 1e12, "N/m"),
    "M6": Range(1e-6, 1e5, "kg", zero=True),
    "B6": Range(0.0, 1e7, "N·s/m"),
    "Ke": Range(0.0, 1e12, "N/m"),
    "Sp": Range(1e-4, 1e4, "1"),
    "Sf": Range(1e-4, 1e4, "1"),
}
"""Accepted range of every Table 1 parameter (see the module docstring)."""

GAIN_RANGES: dict[str, Range] = {
    "Kp": Range(-1e10, 1e10, "V/m"),
    "Kf": Range(-1e6, 1e6, "V/N"),
    "Kd": Range(-1e8, 1e8, "V·s/m"),
}
"""Accepted range of each gain, either side."""

CHANNEL_RANGES: dict[str, Range] = {
    "T": Range(1e-9, 1e4, "s", zero=True),
    "order": Range(1, 10, "1"),
}
"""Accepted channel time constant or delay (each direction) and Padé order."""

DESIGN_RANGES: dict[str, Range] = {
    "common_gain_margin": Range(1.0, 100.0, "1"),
    "min_damping": Range(0.0, 1.0, "1"),
    "spectral_abscissa": Range(-1e6, 1e6, "rad/s"),
    "delay_max": Range(0.0, 1.0, "s"),
    "Ke_max": Range(0.0, 1e9, "N/m"),
    "max_drag": Range(0.0, 1e8, "N·s/m"),
    "max_mass": Range(0.0, 1e6, "kg"),
    "min_force_reflection": Range(0.0, 1e3, "1"),
    "max_force_reflection": Range(0.0, 1e3, "1"),
    "force_reflection": Range(1e-3, 1e3, "1"),
    "Ts_min": Range(1e-6, 1.0, "s"),
}
"""Accepted values of the ``[design]`` entries (constraints under ``design.constraints``).

``Ke_max`` is at most 1e9 N/m, stiffer than any contact a teleoperator's slave meets (a steel
wall through a small contact patch is of order 1e7 to 1e8 N/m): the contact range is searched
up to twice ``Ke_max``, at a cost that grows without bound with the range (about 2 s to
2e9 N/m, 20 s to 2e10 N/m on the default problem). ``delay_max`` is at most 1 s (the exact
delay analyses state their own, tighter limit where a system needs it), ``common_gain_margin``
at most 100 (a factor on every gain)."""

_CHECKED: ContextVar[bool] = ContextVar("teleop_design_ranges_checked", default=True)


def ranges_checked() -> bool:
    """Whether :class:`~teleop_design.params.Params` checks its ranges here (see :func:`beyond_ranges`)."""
    return _CHECKED.get()


@contextlib.contextmanager
def beyond_ranges() -> Iterator[None]:
    """Build parameter sets outside the physical ranges within this block.

    For analyses that sweep a parameter past its range (a locus to infinity): the values are
    still checked for being finite numbers of the right sign. The user's input never is.
    """
    token = _CHECKED.set(False)
    try:
        yield
    finally:
        _CHECKED.reset(token)


@contextlib.contextmanager
def within_ranges() -> Iterator[None]:
    """Check the ranges within this block, also inside :func:`beyond_ranges` (user input)."""
    token = _CHECKED.set(True)
    try:
        yield
    finally:
        _CHECKED.reset(token)


def check_number(value: object, rng: Range, name: str, *, what: str = "") -> float:
    """``value`` as a float if it is a real number within ``rng``.

    Raises
    ------
    RequestError
        Not a number (bool, str, None, complex, ...), not finite, or outside the range; the
        message names ``name`` and the range with its unit, and ``key=name``.
    """
    label = f"{what} {name}".strip()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            import numpy as np  # numpy scalars are numbers too

            ok = isinstance(value, np.integer | np.floating) and not isinstance(value, np.bool_)
        except ImportError:  # pragma: no cover
            ok = False
        if not ok:
            raise RequestError(
                f"{label} must be a number ({rng.describe()}), got {value!r}", key=name
            )
    try:
        x = float(value)  # type: ignore[arg-type]
    except OverflowError:
        raise RequestError(
            f"{label} is outside its range ({rng.describe()}): got an integer of "
            f"{len(str(abs(int(value))))} digits", key=name,  # type: ignore[call-overload]
        ) from None
    if math.isnan(x):
        raise RequestError(f"{label} must be a number ({rng.describe()}), got nan", key=name)
    if x not in rng:
        raise RequestError(f"{label} is outside its range ({rng.describe()}), got {x:g}", key=name)
    return x
