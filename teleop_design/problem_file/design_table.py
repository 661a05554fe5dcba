"""The ``[design]`` table of a problem file to a :class:`~teleop_design.synthesis.spec.DesignSpec`.

The table's keys are listed in :mod:`teleop_design.synthesis.spec`, which holds the types. Every
error is a :class:`~teleop_design.errors.ProblemFileError` naming the ``design.*`` key at fault.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

from ..errors import ModelError, ParameterError, ProblemFileError, RequestError
from ..models.digital import CONTROLLER_RANGES
from ..models.system import GAINS, Effector, System, Teleoperator
from ..params import PARAM_INFO, Params, suggest
from ..ranges import DESIGN_RANGES, GAIN_RANGES
from ..synthesis.spec import (
    METHODS,
    OBJECTIVES,
    Constraints,
    DesignSpec,
    SamplePeriod,
    Scenario,
    Variable,
)

__all__ = ["parse_design"]

_Err = Callable[[str, str], ProblemFileError]

_DESIGN_KEYS = ("method", "points", "objectives", "force_reflection", "variables",
                "constraints", "scenarios")
_VAR_KEYS = ("low", "high", "scale", "tied")
_CON_KEYS = ("common_gain_margin", "min_damping", "spectral_abscissa", "delay_max", "Ke_max",
             "max_drag", "max_mass", "min_force_reflection", "max_force_reflection",
             "llewellyn", "Ts_min")


def parse_design(
    table: Mapping[str, Any],
    system: System,
    base_gains: Mapping[str, float],
    source: str = "<design>",
) -> DesignSpec:
    """Validate a ``[design]`` table against the system it designs.

    Parameters
    ----------
    table
        The ``[design]`` table as read from TOML (or a dict of the same structure).
    system
        The system designed (the problem's ``[system]`` and ``[params]``).
    base_gains
        The problem's ``[gains]``: the values of the gains that are not design variables.
    source
        Named in the errors (the problem file's path).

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
    period = _sample_period(table, system, err)
    variables = _variables(table, system, err)
    ratio = _force_reflection(table, system, variables, err)
    constraints = _constraints(table, system, err)
    scenarios = _scenarios(table, system, err)
    try:
        return DesignSpec(method, points, (objectives[0], objectives[1]), tuple(variables),
                          constraints, tuple(scenarios), dict(base_gains), ratio,
                          sample_period=period)
    except RequestError as exc:  # a check across tables (a force gain without a sensor)
        raise err(exc.key or "design", str(exc)) from None


def _sample_period(table: Mapping[str, Any], system: System, err: _Err) -> SamplePeriod | None:
    """``design.variables.Ts``: the digital controller's sample period as a design variable
    (``low``, ``high`` in s, log scale), ``None`` where it is not one."""
    vt = table.get("variables", {})
    if not isinstance(vt, dict) or "Ts" not in vt:
        return None
    key = "design.variables.Ts"
    spec = vt["Ts"]
    if getattr(system, "controller", None) is None:
        raise err(key, "is the digital controller's sample period: add a [controller] table "
                       "(Ts, compute_delay: the computation delay is kept the same fraction "
                       "of the period)")
    if not isinstance(spec, dict):
        raise err(key, "must be a table such as { low = 1e-4, high = 2e-3 } (s)")
    if "tied" in spec:
        raise err(f"{key}.tied", "the sample period is not a gain: there is nothing to tie")
    _keys(spec, ("low", "high", "scale"), key, err)
    scale = spec.get("scale", "log")
    if scale != "log":
        raise err(f"{key}.scale", f"the sample period is searched on a log scale: give "
                                  f"'log' or leave it out, got {scale!r}")
    low, high = _num(spec, "low", key, err), _num(spec, "high", key, err)
    rng = CONTROLLER_RANGES["Ts"]
    for which, x in (("low", low), ("high", high)):
        if x not in rng:
            raise err(f"{key}.{which}", f"is outside its range ({rng.describe()}), got {x:g}")
    if not low < high:
        raise err(key, f"needs low < high, got low = {low:g} s, high = {high:g} s")
    return SamplePeriod(low, high)


def _variables(table: Mapping[str, Any], system: System, err: _Err) -> list[Variable]:
    """``[design.variables]``: each a gain (or a tied pair) with its bounds and scale (the
    sample period ``Ts`` is read by :func:`_sample_period`)."""
    is_tele = isinstance(system, Teleoperator)
    gain_names = system.gain_names
    variables: list[Variable] = []
    vt = table.get("variables", {})
    if not isinstance(vt, dict) or not vt:
        raise err("design.variables", "must be a table naming at least one gain to design")
    if set(vt) == {"Ts"}:
        raise err("design.variables", "must name at least one gain to design besides the "
                                      "sample period Ts")
    for name, spec in vt.items():
        if name == "Ts":
            continue
        key = f"design.variables.{name}"
        if not isinstance(spec, dict):
            raise err(key, "must be a table such as { low = 1e3, high = 3e4, scale = \"log\" }")
        _keys(spec, _VAR_KEYS, key, err)
        tied = spec.get("tied", False)
        if not isinstance(tied, bool):
            raise err(f"{key}.tied", f"must be true or false, got {tied!r}")
        side, _, base = name.rpartition(".")
        if name in gain_names:
            targets: tuple[str, ...] = (name,)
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
    return variables


def _force_reflection(table: Mapping[str, Any], system: System, variables: list[Variable],
                      err: _Err) -> float | None:
    """``design.force_reflection``: slave.Kp tied to master.Kp by a ratio (or ``None``)."""
    if "force_reflection" not in table:
        return None
    if not isinstance(system, Teleoperator):
        raise err("design.force_reflection", "applies to a teleoperator")
    ratio = _num(table, "force_reflection", "design", err)
    if ratio not in DESIGN_RANGES["force_reflection"]:
        raise err("design.force_reflection", f"is outside its range "
                  f"({DESIGN_RANGES['force_reflection'].describe()}), got {ratio:g}")
    if any("slave.Kp" in v.targets for v in variables):
        raise err("design.force_reflection",
                  "ties slave.Kp to master.Kp, so slave.Kp cannot also be a variable")
    return ratio


def _constraints(table: Mapping[str, Any], system: System, err: _Err) -> Constraints:
    """``[design.constraints]``, each within its range and applicable to the system."""
    is_tele = isinstance(system, Teleoperator)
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
    return Constraints(**values)


def _scenarios(table: Mapping[str, Any], system: System, err: _Err) -> list[Scenario]:
    """The nominal system, then each ``[[design.scenarios]]`` (the parameters it overrides)."""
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
    return scenarios


def _scenario_system(system: System, params: Any, key: str, err: _Err) -> System:
    """The system of one scenario: its ``params`` over the problem's (Table 1 names on a
    Table 1 side; only the contact load ``Ke``, ``B6``, ``M6`` on a state-space side)."""
    if not isinstance(params, dict):
        raise err(f"{key}.params", "must be a table of device parameters")
    try:
        if isinstance(system, Effector):
            dev = system.device
            names = dev.parameter_names
            _device_keys(params, names, f"{key}.params", "the device", dev.kind, err)
            values = {k: _num(params, k, f"{key}.params", err) for k in params}
            try:
                if isinstance(system.params, Params):
                    return replace(system, params=system.params.replace(values))
                return system.with_parameters(values)
            except (ParameterError, ModelError) as exc:
                at = f"{key}.params.{exc.key}" if exc.key in params else f"{key}.params"
                raise err(at, str(exc)) from None
        allowed = (*PARAM_INFO, "master", "slave")
        _keys(params, allowed, f"{key}.params", err)
        shared = {k: _num(params, k, f"{key}.params", err) for k in params if k in PARAM_INFO}
        sides: dict[str, Any] = {}
        for side in ("master", "slave"):
            dev = system.device(side)
            _device_keys(shared, dev.parameter_names, f"{key}.params", f"the {side}", dev.kind,
                         err)
            over = params.get(side, {})
            if not isinstance(over, dict):
                raise err(f"{key}.params.{side}", "must be a table of device parameters")
            _device_keys(over, dev.parameter_names, f"{key}.params.{side}", f"the {side}",
                         dev.kind, err)
            vals = {**shared, **{k: _num(over, k, f"{key}.params.{side}", err) for k in over}}
            try:
                if isinstance(getattr(system, side), Params):
                    sides[side] = system.side_params(side).replace(vals)
                else:
                    sides[side] = dev.with_parameters(vals)
            except (ParameterError, ModelError) as exc:
                at = (f"{key}.params.{side}.{exc.key}" if exc.key in over else
                      f"{key}.params.{exc.key}" if exc.key in shared else f"{key}.params")
                raise err(at, str(exc)) from None
        return replace(system, **sides)
    except (ParameterError, ModelError) as exc:
        raise err(f"{key}.params", str(exc)) from None


def _device_keys(table: Mapping[str, Any], names: tuple[str, ...], prefix: str, who: str,
                 kind: str, err: _Err) -> None:
    """Refuse a name that is no parameter of the device (a Table 1 name on a state-space
    side says so)."""
    for k in table:
        if k in names:
            continue
        if k in PARAM_INFO:
            raise err(f"{prefix}.{k}", f"{who} is a {kind} device; its parameters are "
                                       f"{', '.join(names)}")
        raise err(f"{prefix}.{k}", f"unknown key{suggest(k, names)} (allowed: {', '.join(names)})")


def _keys(table: Mapping[str, Any], allowed: tuple[str, ...], prefix: str, err: _Err) -> None:
    for k in table:
        if k not in allowed:
            raise err(f"{prefix}.{k}", f"unknown key{suggest(k, allowed)} (allowed: {', '.join(allowed)})")


def _num(table: Mapping[str, Any], key: str, prefix: str, err: _Err) -> float:
    if key not in table:
        raise err(f"{prefix}.{key}", "is missing")
    v = table[key]
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10**300:
        raise err(f"{prefix}.{key}", f"is outside its range: an integer of {len(str(abs(v)))} digits")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise err(f"{prefix}.{key}", f"must be a finite number, got {v!r}")
    return float(v)
