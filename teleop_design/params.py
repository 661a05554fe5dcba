"""Table 1 of the paper as a typed, validated parameter set.

All values are SI: N, m, s, kg, A, V, Ω, H, rad. The paper's Table 1 misprints the motor
torque constant as 51.9×10³ N·m/A; the value meant, and used here, is 51.9×10⁻³ N·m/A
(``docs/model.md``, section 1).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

from .errors import ParameterError
from .ranges import PARAM_RANGES, ranges_checked

__all__ = ["Params", "PARAM_INFO", "PARAM_RANGES", "POSITIVE", "PRESETS", "preset", "suggest"]


@dataclass(frozen=True)
class Params:
    """Physical parameters of one effector (Table 1), SI units.

    Use :func:`preset` for the paper's values and :meth:`replace` to override some.
    Construction validates every value: a finite number within its physical range,
    :data:`PARAM_RANGES` (for example Km from 1e-5 to 1e4 N·m/A, a mass 0 or from 1e-6 to
    1e5 kg; the table is in :mod:`teleop_design.ranges`), with ``R``, ``G``, ``Km``, ``Sp``
    and ``Sf`` positive. Whether a zero mass or inductance leaves the equations proper is
    checked when a model is built, where the structure is known.

    Raises
    ------
    ParameterError
        A value that is not a number, not finite, negative, zero where it must be positive,
        or outside its range; ``key`` is the parameter's name.
    """

    Km: float = 51.9e-3
    """Motor torque constant, N·m/A (also the back-EMF constant, V·s/rad)."""
    R: float = 0.955
    """Winding resistance, Ω."""
    Jm: float = 38.1e-6
    """Rotor inertia, kg·m²."""
    Bm: float = 17e-6
    """Motor viscous friction, N·m·s/rad."""
    L: float = 0.188e-3
    """Winding inductance, H (0 removes the current state)."""
    tau_amp: float = 0.0
    """Amplifier time constant, s (> 0 adds a first-order lag)."""
    G: float = 108.7
    """Reducer ratio, rad of motor per m of output travel."""
    B3: float = 3.46
    """Drive damping, N·s/m. The drive is rigid in Table 1, so this damper carries no force."""
    M3: float = 0.0
    """Drive mass, kg."""
    B4: float = 3.464
    """Structure damping, N·s/m."""
    K4: float = 2.83e5
    """Structure stiffness, N/m."""
    M5: float = 2.65
    """Load mass, kg."""
    B5: float = 17.32
    """Load damping to ground, N·s/m."""
    K5: float = 113.2
    """Load stiffness to ground, N/m."""
    M6: float = 0.0
    """Touch-load (contacted object) mass, kg."""
    B6: float = 0.0
    """Touch-load damping, N·s/m."""
    Ke: float = 0.0
    """Touch-load (environment) stiffness, N/m."""
    Sp: float = 1.0
    """Position (and velocity) sensor gain, dimensionless."""
    Sf: float = 1.0
    """Force sensor gain, dimensionless."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            rng = PARAM_RANGES[f.name]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(
                    f"parameter {f.name} must be a number ({rng.describe()}), got {value!r}",
                    key=f.name,
                )
            try:
                value = float(value)
            except OverflowError:  # an integer beyond float64
                raise ParameterError(
                    f"parameter {f.name} is outside its range ({rng.describe()}): got an "
                    f"integer of {len(str(abs(int(value))))} digits", key=f.name,
                ) from None
            object.__setattr__(self, f.name, value)
            if not math.isfinite(value):
                raise ParameterError(
                    f"parameter {f.name} must be finite ({rng.describe()}), got {value!r}",
                    key=f.name,
                )
            if value < 0:
                raise ParameterError(
                    f"parameter {f.name} must be non-negative, got {value!r} "
                    f"({PARAM_INFO[f.name][1]}, {rng.describe()})", key=f.name,
                )
        for name in POSITIVE:
            if getattr(self, name) == 0:
                raise ParameterError(
                    f"parameter {name} must be positive, got 0 ({PARAM_INFO[name][1]}): "
                    "the equations are improper without it", key=name,
                )
        if ranges_checked():
            for f in fields(self):
                value = getattr(self, f.name)
                rng = PARAM_RANGES[f.name]
                if value not in rng:
                    raise ParameterError(
                        f"parameter {f.name} = {value:g}{_unit(PARAM_INFO[f.name][0])} is outside "
                        f"its range ({rng.describe()}; {PARAM_INFO[f.name][1]})", key=f.name,
                    )

    def replace(self, overrides: Mapping[str, float] | None = None, **kwargs: float) -> Params:
        """Return a copy with some values overridden.

        Parameters
        ----------
        overrides
            Mapping of Table 1 names to values.
        **kwargs
            More overrides by keyword.

        Raises
        ------
        ParameterError
            An unknown name (with the closest known name suggested) or an invalid value.
        """
        if overrides is not None and not isinstance(overrides, Mapping):
            raise ParameterError(
                "overrides must be a mapping of Table 1 names to values, got "
                f"{type(overrides).__name__}", key="overrides",
            )
        changes = dict(overrides or {})
        changes.update(kwargs)
        for name in changes:
            if name not in PARAM_INFO:
                raise ParameterError(
                    f"unknown parameter {name!r}{suggest(str(name), PARAM_INFO)}", key=str(name)
                )
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        """The values as a plain ``{name: value}`` dictionary."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # Derived quantities reflected to the output (linear) side.
    @property
    def drive_mass(self) -> float:
        """``Md = Jm·G² + M3``, kg."""
        return self.Jm * self.G**2 + self.M3

    @property
    def drive_damping(self) -> float:
        """``Bd = Bm·G²``, N·s/m."""
        return self.Bm * self.G**2

    @property
    def force_constant(self) -> float:
        """``Km·G``: force per ampere (N/A), equal to the back-EMF per velocity (V·s/m)."""
        return self.Km * self.G


def _unit(unit: str) -> str:
    return "" if unit == "1" else f" {unit}"


POSITIVE: tuple[str, ...] = ("Km", "R", "G", "Sp", "Sf")
"""Parameters that must be strictly positive."""

PARAM_INFO: dict[str, tuple[str, str]] = {
    "Km": ("N·m/A", "motor torque constant"),
    "R": ("Ω", "winding resistance"),
    "Jm": ("kg·m²", "rotor inertia"),
    "Bm": ("N·m·s/rad", "motor viscous friction"),
    "L": ("H", "winding inductance"),
    "tau_amp": ("s", "amplifier time constant"),
    "G": ("rad/m", "reducer ratio"),
    "B3": ("N·s/m", "drive damping (carries no force: rigid drive)"),
    "M3": ("kg", "drive mass"),
    "B4": ("N·s/m", "structure damping"),
    "K4": ("N/m", "structure stiffness"),
    "M5": ("kg", "load mass"),
    "B5": ("N·s/m", "load damping"),
    "K5": ("N/m", "load stiffness"),
    "M6": ("kg", "touch-load mass"),
    "B6": ("N·s/m", "touch-load damping"),
    "Ke": ("N/m", "environment stiffness"),
    "Sp": ("1", "position sensor gain"),
    "Sf": ("1", "force sensor gain"),
}
"""Unit and meaning of every parameter, keyed by its Table 1 name."""

PRESETS: dict[str, Params] = {"paper": Params()}
"""Named parameter sets. ``"paper"`` is Table 1 (with Km = 51.9e-3 N·m/A)."""


def preset(name: str = "paper") -> Params:
    """Return a named parameter set.

    Parameters
    ----------
    name
        A key of :data:`PRESETS`.

    Raises
    ------
    ParameterError
        The name is not a string or not a known preset (``key="preset"``).
    """
    known = ", ".join(sorted(PRESETS))
    if not isinstance(name, str):
        raise ParameterError(
            f"preset must be the name of a parameter set (known: {known}), got {name!r}",
            key="preset",
        )
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(
            f"unknown preset {name!r}{suggest(name, PRESETS)} (known: {known})", key="preset"
        ) from None


def suggest(name: str, choices: Mapping[str, object] | list[str] | tuple[str, ...]) -> str:
    """A ``"; did you mean 'X'?"`` suffix for the closest of ``choices``, or ``""``."""
    lowered = {c.lower(): c for c in choices}
    if name.lower() in lowered:
        close = [lowered[name.lower()]]
    else:
        # Table 1 names are short: one wrong letter in a two-letter name scores 0.5.
        cutoff = 0.5 if len(name) <= 3 else 0.6
        close = difflib.get_close_matches(name, list(choices), n=1, cutoff=cutoff)
    return f"; did you mean {close[0]!r}?" if close else ""
