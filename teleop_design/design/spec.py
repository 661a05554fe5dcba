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

Gains not named as variables keep their value from ``[gains]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from ..errors import ProblemFileError, RequestError
from ..models.system import GAINS, Effector, System, Teleoperator
from ..params import PARAM_INFO, suggest
from ..ranges import DESIGN_RANGES, GAIN_RANGES

__all__ = [
    "Variable", "Constraints", "Scenario", "DesignSpec", "parse_design", "OBJECTIVES",
    "METHODS", "SENSE",
]

Method = Literal["grid", "nlp", "placement", "lmi"]
METHODS: tuple[str, ...] = ("grid", "nlp", "placement", "lmi")
"""Design methods: batch grid, CasADi/IPOPT, pole placement, H∞-like LMI iteration."""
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


_DESIGN_KEYS = ("method", "points", "objectives", "force_reflection", "variables",
                "constraints", "scenarios")
_VAR_KEYS = ("low", "high", "scale", "tied")
_CON_KEYS = ("common_gain_margin", "min_damping", "spectral_abscissa", "delay_max", "Ke_max",
             "max_drag", "max_mass", "min_force_reflection", "max_force_reflection",
             "llewellyn")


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
    """A parsed design problem."""

    method: Method
    points: int
    objectives: tuple[str, str]
    variables: tuple[Variable, ...]
    constraints: Constraints
    scenarios: tuple[Scenario, ...]
    base_gains: Mapping[str, float]
    force_reflection: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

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


def parse_design(
    table: Mapping[str, Any],
    system: System,
    base_gains: Mapping[str, float],
    source: str = "<design>",
) -> DesignSpec:
    """Validate a ``[design]`` table against the system it designs.

    Raises
    ------
    ProblemFileError
        Naming the ``design.*`` key at fault.
    """

    def err(key: str, msg: str) -> ProblemFileError:
        return ProblemFileError(source, key, msg)

    _keys(table, _DESIGN_KEYS, "design", err)
    method = table.get("method", "nlp")
    if method not in METHODS:
        raise err("design.method", f"must be one of {', '.join(METHODS)}, got {method!r}"
                  + (suggest(method, METHODS) if isinstance(method, str) else ""))
    points = table.get("points", 25)
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= 500:
        raise err("design.points", f"must be an integer from 2 to 500, got {points!r}")
    objectives = table.get("objectives", ["intersystem_stiffness", "drag"])
    if (
        not isinstance(objectives, list)
        or len(objectives) != 2
        or any(o not in OBJECTIVES for o in objectives)
        or objectives[0] == objectives[1]
    ):
        raise err("design.objectives",
                  f"must be two different names of {', '.join(OBJECTIVES)}, got {objectives!r}")

    is_tele = isinstance(system, Teleoperator)
    gain_names = system.gain_names
    variables = []
    vt = table.get("variables", {})
    if not isinstance(vt, dict) or not vt:
        raise err("design.variables", "must be a table naming at least one gain to design")
    for name, spec in vt.items():
        key = f"design.variables.{name}"
        if not isinstance(spec, dict):
            raise err(key, "must be a table such as { low = 1e3, high = 3e4, scale = \"log\" }")
        _keys(spec, _VAR_KEYS, key, err)
        tied = spec.get("tied", False)
        if not isinstance(tied, bool):
            raise err(f"{key}.tied", f"must be true or false, got {tied!r}")
        side, _, base = name.rpartition(".")
        if name in gain_names:
            targets = (name,)
            if tied and is_tele:
                targets = (f"master.{base}", f"slave.{base}")
        elif is_tele and not side and base in GAINS:
            targets = (f"master.{base}", f"slave.{base}")  # an unprefixed gain is tied
        else:
            raise err(key, f"is not a gain of this {'teleoperator' if is_tele else 'effector'}"
                      f"{suggest(name, gain_names)} (gains: {', '.join(gain_names)})")
        low, high = _num(spec, "low", key, err), _num(spec, "high", key, err)
        scale = spec.get("scale", "linear")
        if scale not in ("log", "linear"):
            raise err(f"{key}.scale", f"must be 'log' or 'linear', got {scale!r}")
        for which, x in (("low", low), ("high", high)):
            if x not in GAIN_RANGES[base]:
                raise err(f"{key}.{which}",
                          f"is outside its range ({GAIN_RANGES[base].describe()}), got {x:g}")
        if not low < high:
            raise err(key, f"needs low < high, got low = {low}, high = {high}")
        if scale == "log" and low <= 0:
            raise err(f"{key}.low", f"must be positive on a log scale, got {low}")
        for v in variables:
            clash = set(v.targets) & set(targets)
            if clash:
                raise err(key, f"sets {', '.join(sorted(clash))}, already set by {v.name!r}")
        variables.append(Variable(name, targets, low, high, scale))

    ratio = None
    if "force_reflection" in table:
        if not is_tele:
            raise err("design.force_reflection", "applies to a teleoperator")
        ratio = _num(table, "force_reflection", "design", err)
        if ratio not in DESIGN_RANGES["force_reflection"]:
            raise err("design.force_reflection", f"is outside its range "
                      f"({DESIGN_RANGES['force_reflection'].describe()}), got {ratio:g}")
        if any("slave.Kp" in v.targets for v in variables):
            raise err("design.force_reflection",
                      "ties slave.Kp to master.Kp, so slave.Kp cannot also be a variable")

    ct = table.get("constraints", {})
    if not isinstance(ct, dict):
        raise err("design.constraints", "must be a table")
    _keys(ct, _CON_KEYS, "design.constraints", err)
    values: dict[str, Any] = {}
    for k in _CON_KEYS:
        if k not in ct:
            continue
        if k == "llewellyn":
            if not isinstance(ct[k], bool):
                raise err("design.constraints.llewellyn", f"must be true or false, got {ct[k]!r}")
            values[k] = ct[k]
            continue
        x = _num(ct, k, "design.constraints", err)
        if x not in DESIGN_RANGES[k]:
            raise err(f"design.constraints.{k}",
                      f"is outside its range ({DESIGN_RANGES[k].describe()}), got {x:g}")
        values[k] = x
    fr_keys = ("min_force_reflection", "max_force_reflection")
    if any(k in values for k in fr_keys) and not is_tele:
        k = next(k for k in fr_keys if k in values)
        raise err(f"design.constraints.{k}", "applies to a teleoperator (force reflection is "
                                             "the slave's force over the operator's)")
    lo_fr, hi_fr = values.get(fr_keys[0]), values.get(fr_keys[1])
    if lo_fr is not None and hi_fr is not None and not lo_fr <= hi_fr:
        raise err("design.constraints.max_force_reflection",
                  f"must be at least min_force_reflection ({lo_fr:g}), got {hi_fr:g}")
    if values.get("delay_max") and not is_tele:
        raise err("design.constraints.delay_max", "applies to a teleoperator (an effector has no channel)")
    constraints = Constraints(**values)

    scenarios = [Scenario("nominal", system)]
    st = table.get("scenarios", [])
    if not isinstance(st, list):
        raise err("design.scenarios", "must be an array of tables ([[design.scenarios]])")
    for i, sc in enumerate(st):
        key = f"design.scenarios[{i}]"
        if not isinstance(sc, dict):
            raise err(key, "must be a table")
        _keys(sc, ("name", "params"), key, err)
        name = sc.get("name", f"scenario {i + 1}")
        if not isinstance(name, str):
            raise err(f"{key}.name", f"must be a string, got {name!r}")
        scenarios.append(Scenario(name, _scenario_system(system, sc.get("params", {}), key, err)))

    return DesignSpec(method, points, (objectives[0], objectives[1]), tuple(variables),
                      constraints, tuple(scenarios), dict(base_gains), ratio)


def _scenario_system(system: System, params: Any, key: str, err: Any) -> System:
    if not isinstance(params, dict):
        raise err(f"{key}.params", "must be a table of Table 1 parameters")
    from ..errors import ModelError, ParameterError

    try:
        if isinstance(system, Effector):
            _keys(params, tuple(PARAM_INFO), f"{key}.params", err)
            return replace(system, params=system.params.replace({k: _num(params, k, f"{key}.params", err) for k in params}))
        allowed = (*PARAM_INFO, "master", "slave")
        _keys(params, allowed, f"{key}.params", err)
        shared = {k: _num(params, k, f"{key}.params", err) for k in params if k in PARAM_INFO}
        sides = {}
        for side in ("master", "slave"):
            over = params.get(side, {})
            if not isinstance(over, dict):
                raise err(f"{key}.params.{side}", "must be a table of Table 1 parameters")
            _keys(over, tuple(PARAM_INFO), f"{key}.params.{side}", err)
            vals = {**shared, **{k: _num(over, k, f"{key}.params.{side}", err) for k in over}}
            sides[side] = system.side_params(side).replace(vals)
        return replace(system, **sides)
    except (ParameterError, ModelError) as exc:
        raise err(f"{key}.params", str(exc)) from None


def _keys(table: Mapping[str, Any], allowed: tuple[str, ...], prefix: str, err: Any) -> None:
    for k in table:
        if k not in allowed:
            raise err(f"{prefix}.{k}", f"unknown key{suggest(k, allowed)} (allowed: {', '.join(allowed)})")


def _num(table: Mapping[str, Any], key: str, prefix: str, err: Any) -> float:
    if key not in table:
        raise err(f"{prefix}.{key}", "is missing")
    v = table[key]
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10**300:
        raise err(f"{prefix}.{key}", f"is outside its range: an integer of {len(str(abs(v)))} digits")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise err(f"{prefix}.{key}", f"must be a finite number, got {v!r}")
    return float(v)
