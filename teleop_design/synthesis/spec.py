"""The design problem: variables, objectives and constraints (the ``[design]`` table).

::

    [design]
    method = "nlp"                       # grid | nlp | placement | lmi
    points = 25                          # points on the Pareto front
    objectives = ["intersystem_stiffness", "drag"]
    force_reflection = 1.0               # optional: slave.Kp = ratio · master.Kp
    [design.variables]
    Kp = { low = 1e3, high = 2e4, scale = "log", tied = true }
    "master.Kf" = { low = 0.0, high = 0.05 }
    [design.constraints]
    common_gain_margin = 1.5             # all gains may grow 1.5× and stay stable
    min_damping = 0.02                   # smallest damping ratio of the complex poles
    spectral_abscissa = -2.0             # rad/s: every pole left of −2
    delay_max = 0.005                    # s: stable for every extra delay in [0, 5 ms]
    Ke_max = 1e5                         # N/m: stable in contact with any Ke in [0, 1e5]
    max_drag = 80.0                      # N·s/m
    max_mass = 10.0                      # kg
    min_force_reflection = 0.5           # static force on a rigid wall / operator force
    max_force_reflection = 2.0           # (1): the range the operator feels
    llewellyn = false                    # absolute stability of the two-port
    Ts_min = 1e-4                        # s: the shortest sample period the computer runs
    [[design.scenarios]]                 # more parameter sets that must all meet everything
    name = "payload 1 kg"
    params.slave = { M6 = 1.0 }

Under a ``[controller]`` the sample period may be a variable too, traded against the stiffness
(``docs/digital.md``)::

    objectives = ["intersystem_stiffness", "sample_rate"]
    [design.variables]
    Ts = { low = 1e-4, high = 2e-3 }     # s, log scale
    Kp = { low = 200.0, high = 2e4, scale = "log", tied = true }

Gains not named as variables keep their value from ``[gains]``. This module holds the types;
:func:`teleop_design.problem_file.parse_design` reads the table into a :class:`DesignSpec`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..errors import RequestError
from ..models.device import Device
from ..models.system import Effector, System, Teleoperator
from ..params import suggest

__all__ = [
    "Variable", "SamplePeriod", "Constraints", "Scenario", "DesignSpec", "OBJECTIVES",
    "OBJECTIVE_UNITS", "METHODS", "SENSE", "RATE_OBJECTIVES",
]

Method = Literal["grid", "nlp", "placement", "lmi"]
from .methods import METHODS  # noqa: E402  (the names alone, for the light command-line parser)

OBJECTIVES: tuple[str, ...] = ("intersystem_stiffness", "drag", "mass", "force_bandwidth",
                               "sample_rate")
"""Objectives a front may trade: k_is (N/m), slew drag (N·s/m), apparent mass (kg), force
bandwidth (rad/s), and the digital controller's sample rate ``1/Ts`` (Hz; only with the sample
period as a design variable, :class:`SamplePeriod`)."""
RATE_OBJECTIVES: tuple[str, str] = ("intersystem_stiffness", "sample_rate")
"""The objectives of a front over the sample period: the stiffest design at each rate."""
SENSE: dict[str, Literal["max", "min"]] = {
    "intersystem_stiffness": "max",
    "drag": "min",
    "mass": "min",
    "force_bandwidth": "max",
    "sample_rate": "min",
}
"""Whether each objective is maximised or minimised."""
OBJECTIVE_UNITS: dict[str, str] = {
    "intersystem_stiffness": "N/m",
    "drag": "N·s/m",
    "mass": "kg",
    "force_bandwidth": "rad/s",
    "sample_rate": "Hz",
}


@dataclass(frozen=True)
class Variable:
    """One design variable: a gain (or a tied pair) within bounds.

    ``targets`` are the gains it sets (two when tied); ``scale`` says whether the optimizer
    and the grid work on the value or its logarithm.
    """

    name: str
    targets: tuple[str, ...]
    low: float
    high: float
    scale: Literal["log", "linear"] = "linear"


@dataclass(frozen=True)
class SamplePeriod:
    """The digital controller's sample period as a design variable: ``low`` to ``high``, s,
    searched on a log scale (``[design.variables] Ts = { low = ..., high = ... }``).

    The front then trades the intersystem stiffness against the sample rate ``1/Ts``
    (:data:`RATE_OBJECTIVES`): each point is the stiffest design at its period
    (:mod:`~teleop_design.synthesis.rate`). The controller's computation delay stays the same
    fraction of the period."""

    low: float
    high: float


@dataclass(frozen=True)
class Constraints:
    """Optional constraints; ``None`` means not imposed. Units: rad/s, s, N/m, N·s/m, kg.

    ``min_force_reflection`` and ``max_force_reflection`` bound the static force reflection
    ratio (1): the force the slave applies to a rigid environment over the operator's force
    (:func:`~teleop_design.analysis.criteria.static_contact`), in every scenario.

    ``Ts_min`` (s) is the shortest sample period the controller's computer can run: it needs a
    digital controller, whose fixed ``Ts`` must meet it, or bounds the sample period where that
    is a design variable (:class:`SamplePeriod`)."""

    common_gain_margin: float | None = None
    min_damping: float | None = None
    spectral_abscissa: float | None = None
    delay_max: float | None = None
    Ke_max: float | None = None
    max_drag: float | None = None
    max_mass: float | None = None
    min_force_reflection: float | None = None
    max_force_reflection: float | None = None
    llewellyn: bool = False
    Ts_min: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A parameter set the design must also satisfy (the nominal system is always one)."""

    name: str
    system: System


@dataclass(frozen=True)
class DesignSpec:
    """A parsed design problem.

    Raises
    ------
    RequestError
        A variable setting ``Kf`` on a side whose device has no force sensor, in any
        scenario (``key="design.variables.<name>"``); a ``sample_period`` without a digital
        controller or with objectives other than :data:`RATE_OBJECTIVES`
        (``design.variables.Ts``), the objective ``sample_rate`` without it
        (``design.objectives``); a ``Ts_min`` without a digital controller, above its fixed
        ``Ts`` or above the sample period's ``high`` (``design.constraints.Ts_min``).
    """

    method: Method
    points: int
    objectives: tuple[str, str]
    variables: tuple[Variable, ...]
    constraints: Constraints
    scenarios: tuple[Scenario, ...]
    base_gains: Mapping[str, float]
    force_reflection: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    sample_period: SamplePeriod | None = None

    def __post_init__(self) -> None:
        self._check_period()
        for var in self.variables:
            for target in var.targets:
                side, _, base = target.rpartition(".")
                if base != "Kf":
                    continue
                for sc in self.scenarios:
                    device = _device(sc.system, side)
                    if device is not None and not device.has_force_sensor:
                        where = f"the {side} device" if side else "the device"
                        raise RequestError(
                            f"design variable {var.name} sets {target}, a force gain, and "
                            f"{where} has no force sensor (declare its force port, or leave "
                            f"{target} out of the design)", key=f"design.variables.{var.name}")

    def _check_period(self) -> None:
        """The sample period's variable, the ``sample_rate`` objective and ``Ts_min``."""
        controllers = [getattr(sc.system, "controller", None) for sc in self.scenarios]
        digital = all(c is not None for c in controllers) and bool(controllers)
        sp, ts_min = self.sample_period, self.constraints.Ts_min
        if sp is not None:
            if not digital:
                raise RequestError(
                    "the sample period is a design variable of a digital controller: add a "
                    "[controller] table (its compute_delay is kept the same fraction of Ts)",
                    key="design.variables.Ts")
            if set(self.objectives) != set(RATE_OBJECTIVES):
                raise RequestError(
                    "the sample period as a design variable trades the stiffness against the "
                    "sample rate: use objectives = [\"intersystem_stiffness\", "
                    f"\"sample_rate\"], got {list(self.objectives)}", key="design.variables.Ts")
            if not (0 < sp.low < sp.high and math.isfinite(sp.high)):
                raise RequestError(f"the sample period needs 0 < low < high, got low = "
                                   f"{sp.low:g} s, high = {sp.high:g} s",
                                   key="design.variables.Ts")
        elif "sample_rate" in self.objectives:
            raise RequestError(
                "the objective sample_rate needs the sample period as a design variable "
                "([design.variables] Ts = { low = ..., high = ... }, s)", key="design.objectives")
        if ts_min is None:
            return
        if not digital:
            raise RequestError(
                "Ts_min bounds a digital controller's sample period, and this system has no "
                "[controller]", key="design.constraints.Ts_min")
        if sp is not None:
            if ts_min > sp.high:
                raise RequestError(
                    f"cannot be met: Ts_min = {ts_min:g} s is longer than the longest sample "
                    f"period designed, design.variables.Ts.high = {sp.high:g} s",
                    key="design.constraints.Ts_min")
            return
        Ts = min(float(c.Ts) for c in controllers)  # type: ignore[union-attr]
        if Ts < ts_min:
            raise RequestError(
                f"cannot be met: the controller runs at Ts = {Ts:g} s, shorter than the "
                f"shortest sample period the computer can run, Ts_min = {ts_min:g} s (lengthen "
                "controller.Ts, or make Ts a design variable)", key="design.constraints.Ts_min")

    def gains(self, values: Mapping[str, float] | list[float] | tuple[float, ...]) -> dict[str, float]:
        """Full gain dictionary from variable values (by name, or in variable order).

        Parameters
        ----------
        values
            One finite value per design variable, keyed by the variable's name (``"Kp"``,
            ``"master.Kf"``, as in ``[design.variables]``) or in variable order; units
            V/m, V/N, V·s/m.

        Raises
        ------
        RequestError
            An unknown or missing variable name (the nearest known one suggested), a
            sequence of the wrong length, or a value that is not a finite number.
        """
        names = [v.name for v in self.variables]
        if isinstance(values, Mapping):
            for k in values:
                if k not in names:
                    raise RequestError(
                        f"{k!r} is not a design variable{suggest(str(k), names)} (variables: "
                        f"{', '.join(names)})", key=f"design.variables.{k}")
            missing = [n for n in names if n not in values]
            if missing:
                raise RequestError(f"the values miss the design variables {', '.join(missing)}",
                                   key=f"design.variables.{missing[0]}")
        else:
            if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
                raise RequestError(f"values must be a mapping or a sequence of numbers, got "
                                   f"{type(values).__name__}", key="values")
            if len(values) != len(names):
                raise RequestError(f"values needs {len(names)} numbers (one per design variable: "
                                   f"{', '.join(names)}), got {len(values)}", key="values")
            values = dict(zip(names, values))
        g = dict(self.base_gains)
        for var in self.variables:
            x = values[var.name]
            if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(float(x)):
                raise RequestError(f"the value of {var.name} must be a finite number, got {x!r}",
                                   key=f"design.variables.{var.name}")
            for t in var.targets:
                g[t] = float(x)
        if self.force_reflection is not None:
            g["slave.Kp"] = self.force_reflection * g.get("master.Kp", 0.0)
        return g


def _device(system: object, side: str) -> Device | None:
    """The device of ``side`` (``""``: an effector's), ``None`` where there is none."""
    if isinstance(system, Effector):
        return system.device if not side else None
    if isinstance(system, Teleoperator) and side in ("master", "slave"):
        return system.device(side)
    return None
