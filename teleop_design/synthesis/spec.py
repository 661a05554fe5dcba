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
    [[design.scenarios]]                 # more parameter sets that must all meet everything
    name = "payload 1 kg"
    params.slave = { M6 = 1.0 }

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
    "Variable", "Constraints", "Scenario", "DesignSpec", "OBJECTIVES", "OBJECTIVE_UNITS",
    "METHODS", "SENSE",
]

Method = Literal["grid", "nlp", "placement", "lmi"]
from .methods import METHODS  # noqa: E402  (the names alone, for the light command-line parser)

OBJECTIVES: tuple[str, ...] = ("intersystem_stiffness", "drag", "mass", "force_bandwidth")
"""Objectives a front may trade: k_is (N/m), slew drag (N·s/m), apparent mass (kg), rad/s."""
SENSE: dict[str, Literal["max", "min"]] = {
    "intersystem_stiffness": "max",
    "drag": "min",
    "mass": "min",
    "force_bandwidth": "max",
}
"""Whether each objective is maximised or minimised."""
OBJECTIVE_UNITS: dict[str, str] = {
    "intersystem_stiffness": "N/m",
    "drag": "N·s/m",
    "mass": "kg",
    "force_bandwidth": "rad/s",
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
class Constraints:
    """Optional constraints; ``None`` means not imposed. Units: rad/s, s, N/m, N·s/m, kg.

    ``min_force_reflection`` and ``max_force_reflection`` bound the static force reflection
    ratio (1): the force the slave applies to a rigid environment over the operator's force
    (:func:`~teleop_design.analysis.criteria.static_contact`), in every scenario."""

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
        scenario (``key="design.variables.<name>"``).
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

    def __post_init__(self) -> None:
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
