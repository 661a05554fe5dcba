"""Study files (TOML): one design problem over a grid of conditions.

A study file::

    title = "Stiffness against delay and payload"   # optional
    problem = "design_default.toml"   # the design problem, relative to this file (required)
    out = "study-out"                 # output directory, relative to the working directory
                                      # (default: "<study file stem>-out")
    method = "nlp"                    # optional: overrides the problem's design.method
    points = 9                        # optional: overrides design.points (2 to 500)
    max_drag = 150.0                  # optional, N·s/m: also the stiffest design with a slew
                                      # drag of at most this (the knee is always given)
    refine = false                    # refine the front where the designs lie (default false)
    verify = true                     # verify the designs: exact roots, margins, simulations
                                      # (default true)
    [conditions]                      # the grid: every combination of these values
    delay = [0.001, 0.002, 0.005]     # s, both channels (Teleoperator.with_delay)
    Ts = [1e-3, 2e-4, 5e-5]           # s, the digital controller's sample period (the
                                      # problem's [controller], its computation delay kept
                                      # as a fraction of the period; without one, a
                                      # controller with none and a differenced velocity)
    "slave.M5" = [2.65, 5.0]          # any parameter of either side (master.*, slave.*; a
                                      # bare name sets both sides, an effector's its device)
    scenarios = ["problem", "light"]  # scenario sets: "problem" is the problem's own
                                      # [[design.scenarios]]; others are named below
    [scenario_sets]
    light = [{ name = "payload 1 kg", params.slave = { M6 = 1.0 } }]   # [] for none

The grid is the product of the ``[conditions]`` axes in the file's order (the last varies
fastest); each axis has 1 to :data:`MAX_AXIS_VALUES` different values and the grid at most
:data:`MAX_CONDITIONS` conditions. Every value is checked here, with the system it builds:
an error is a :class:`~teleop_design.errors.ProblemFileError` naming the study file and the
key (``conditions."slave.M5"[1]``); one in the problem file names that file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import ModelError, ParameterError, ProblemFileError, TeleopError
from ..params import suggest

__all__ = ["MAX_AXIS_VALUES", "MAX_CONDITIONS", "STUDY_KEYS", "Condition", "StudySpec",
           "condition_spec", "load_study", "study_from_dict"]

MAX_AXIS_VALUES = 1000
"""The most values one ``[conditions]`` axis may hold."""
MAX_CONDITIONS = 10000
"""The most conditions a study's grid may hold."""
STUDY_KEYS = ("title", "problem", "out", "method", "points", "max_drag", "refine", "verify",
              "conditions", "scenario_sets")
"""The keys of a study file's top level."""
_PROBLEM_SET = "problem"
"""The scenario set that is the problem's own ``[[design.scenarios]]``."""


@dataclass(frozen=True)
class Condition:
    """One point of a study's grid: its index in grid order and the value of each axis
    (``(("delay", 0.002), ("slave.M5", 5.0))``)."""

    index: int
    values: tuple[tuple[str, Any], ...]

    @property
    def key(self) -> str:
        """A name for the condition that depends on its values only (not on its index): the
        file its result is kept in."""
        text = json.dumps([[k, v] for k, v in self.values], separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def as_dict(self) -> dict[str, Any]:
        """``{axis: value}``."""
        return dict(self.values)


@dataclass(frozen=True)
class StudySpec:
    """A parsed study: the problem, the grid of conditions and the design settings.

    ``problem`` is the loaded :class:`~teleop_design.problem_file.Problem`;
    ``problem_digest`` identifies its content (SHA-256 of the file's bytes). ``axes`` are the
    ``[conditions]`` in order; ``scenario_sets`` the ``[scenario_sets]`` tables.
    """

    source: str
    title: str
    problem: Any  # Problem
    problem_digest: str
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    scenario_sets: Mapping[str, tuple[Mapping[str, Any], ...]] = field(default_factory=dict)
    method: str | None = None
    points: int | None = None
    max_drag: float | None = None
    refine: bool = False
    verify: bool = True
    out: Path | None = None

    @property
    def conditions(self) -> tuple[Condition, ...]:
        """Every condition of the grid, in grid order (the last axis fastest)."""
        import itertools

        names = [n for n, _ in self.axes]
        combos = itertools.product(*(vals for _, vals in self.axes))
        return tuple(Condition(i, tuple(zip(names, c))) for i, c in enumerate(combos))

    def settings(self) -> dict[str, Any]:
        """The design settings every condition shares (part of :meth:`fingerprint`)."""
        return {"method": self.method, "points": self.points, "max_drag": self.max_drag,
                "refine": self.refine, "verify": self.verify}

    def fingerprint(self) -> str:
        """What makes two runs the same study: the problem's content, the settings and the
        scenario sets (not the grid: a study may grow new conditions and keep its old)."""
        doc = {"problem": self.problem_digest, "settings": self.settings(),
               "scenario_sets": self.scenario_sets}
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_study(path: str | os.PathLike[str]) -> StudySpec:
    """Read and check a study file and the problem it names.

    Raises
    ------
    ProblemFileError
        Naming the study file and its key (or the problem file and its key).
    """
    src = str(path)
    p = Path(path)
    try:
        if not p.is_file():
            raise ProblemFileError(src, None, "is not a file" if p.exists() else "does not exist")
        data = p.read_bytes()
    except OSError as exc:
        raise ProblemFileError(src, None, f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > (1 << 20):
        raise ProblemFileError(src, None, "is larger than 1 MiB; a study file is a few lines")
    try:
        table = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ProblemFileError(src, None, "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(src, None, f"is not valid TOML: {exc}") from None
    return study_from_dict(table, src, base=p.resolve().parent, stem=p.stem)


def study_from_dict(table: Mapping[str, Any], source: str = "<dict>", *,
                    base: Path | None = None, stem: str = "study") -> StudySpec:
    """A study from a dict with the structure of the TOML; ``problem`` relative to ``base``
    (default: the working directory), ``out`` to the working directory. ``problem`` may also be a loaded
    :class:`~teleop_design.problem_file.Problem`.

    Raises
    ------
    ProblemFileError
        Naming ``source`` and the key at fault.
    """
    from . import Problem, load_problem

    def err(key: str | None, msg: str) -> ProblemFileError:
        return ProblemFileError(source, key, msg)

    if not isinstance(table, Mapping):
        raise err(None, f"must be a table, got {type(table).__name__}")
    for k in table:
        if k not in STUDY_KEYS:
            raise err(str(k), f"is not a study key{suggest(str(k), STUDY_KEYS)} (keys: "
                      f"{', '.join(STUDY_KEYS)})")
    base = Path.cwd() if base is None else base
    title = table.get("title", stem)
    if not isinstance(title, str):
        raise err("title", f"must be a string, got {title!r}")
    if "problem" not in table:
        raise err("problem", "is missing: name the design problem file (relative to the "
                  "study file), e.g. problem = \"design_default.toml\"")
    prob = table["problem"]
    if isinstance(prob, Problem):
        problem, digest = prob, _digest(repr(prob).encode())
    elif isinstance(prob, str) and prob:
        ppath = base / prob
        if not ppath.is_file():
            raise err("problem", f"{str(ppath)!r} does not exist or is not a file")
        from ..ranges import within_ranges

        with within_ranges():
            problem = load_problem(ppath)
        digest = _digest(ppath.read_bytes())
    else:
        raise err("problem", f"must be the path of a problem file, got {prob!r}")
    if problem.design is None:
        raise err("problem", f"{problem.source} has no [design] table")
    designed = problem.design.get("variables", {})
    if isinstance(designed, Mapping) and "Ts" in designed:
        raise err("problem", f"{problem.source} designs the sample period (design.variables.Ts): "
                  "a study maps one design per condition; sweep the period with [conditions] "
                  "Ts = [...] and a problem at a fixed [controller] Ts, or design it with "
                  "teleop-design design")
    method = table.get("method")
    if method is not None:
        from ..synthesis.spec import METHODS

        if method not in METHODS:
            raise err("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    points = table.get("points")
    if points is not None and (isinstance(points, bool) or not isinstance(points, int)
                               or not 2 <= points <= 500):
        raise err("points", f"must be an integer from 2 to 500 (a front has two ends), "
                  f"got {points!r}")
    max_drag = table.get("max_drag")
    if max_drag is not None:
        from ..ranges import DESIGN_RANGES

        rng = DESIGN_RANGES["max_drag"]
        if isinstance(max_drag, bool) or not isinstance(max_drag, (int, float)) \
                or not math.isfinite(max_drag) or max_drag <= 0 or max_drag not in rng:
            raise err("max_drag", f"must be a positive number of N·s/m ({rng.describe()}), "
                      f"got {max_drag!r}")
        max_drag = float(max_drag)
    flags = {}
    for k, default in (("refine", False), ("verify", True)):
        v = table.get(k, default)
        if not isinstance(v, bool):
            raise err(k, f"must be true or false, got {v!r}")
        flags[k] = v
    out = table.get("out")
    if out is not None and (not isinstance(out, str) or not out):
        raise err("out", f"must be a directory path, got {out!r}")
    out_dir = Path(out if out is not None else f"{stem}-out")

    sets = table.get("scenario_sets", {})
    if not isinstance(sets, Mapping):
        raise err("scenario_sets", "must be a table: name = [scenario tables]")
    scenario_sets: dict[str, tuple[Mapping[str, Any], ...]] = {}
    for name, val in sets.items():
        if name == _PROBLEM_SET:
            raise err(f"scenario_sets.{name}", f"{_PROBLEM_SET!r} is the problem's own "
                      "scenarios; give this set another name")
        if not isinstance(val, list) or not all(isinstance(s, Mapping) for s in val):
            raise err(f"scenario_sets.{name}", "must be an array of scenario tables "
                      "(as [[design.scenarios]]: name, params), [] for none")
        scenario_sets[str(name)] = tuple(val)

    ct = table.get("conditions")
    if not isinstance(ct, Mapping) or not ct:
        raise err("conditions", "must be a table of at least one axis (delay = [...], "
                  "\"slave.M5\" = [...], scenarios = [...])")
    axes: list[tuple[str, tuple[Any, ...]]] = []
    total = 1
    for name, vals in ct.items():
        key = f"conditions.{_quoted(name)}"
        if not isinstance(vals, list) or not vals:
            raise err(key, "must be a non-empty array of values")
        if len(vals) > MAX_AXIS_VALUES:
            raise err(key, f"has {len(vals)} values; at most {MAX_AXIS_VALUES}")
        if name == "scenarios":
            for i, v in enumerate(vals):
                if v != _PROBLEM_SET and v not in scenario_sets:
                    known = [_PROBLEM_SET, *scenario_sets]
                    raise err(f"{key}[{i}]", f"names no scenario set{suggest(str(v), known)} "
                              f"(known: {', '.join(known)}; define it under [scenario_sets])")
            clean: tuple[Any, ...] = tuple(vals)
        else:
            for i, v in enumerate(vals):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise err(f"{key}[{i}]", f"must be a finite number, got {v!r}")
            clean = tuple(float(v) for v in vals)
        if len(set(clean)) != len(clean):
            raise err(key, "repeats a value (each condition is computed once)")
        total *= len(clean)
        if total > MAX_CONDITIONS:
            raise err("conditions", f"the grid has more than {MAX_CONDITIONS} conditions")
        axes.append((str(name), clean))

    spec = StudySpec(source, title, problem, digest, tuple(axes), scenario_sets, method,
                     points, max_drag, flags["refine"], flags["verify"], out_dir)
    # every value checked with the system it builds, axis by axis (each alone on the
    # problem: the product adds no new value), the design table parsed with each scenario set
    for name, vals in spec.axes:
        for i, v in enumerate(vals):
            try:
                condition_spec(spec, Condition(0, ((name, v),)))
            except TeleopError as exc:
                msg = exc.message if isinstance(exc, ProblemFileError) else str(exc)
                where = f"conditions.{_quoted(name)}[{i}]"
                if isinstance(exc, ProblemFileError) and name == "scenarios":
                    where = f"scenario_sets.{v}: {exc.key}" if exc.key else f"scenario_sets.{v}"
                raise err(where, msg) from None
    return spec


def condition_spec(spec: StudySpec, condition: Condition) -> Any:
    """The design problem (:class:`~teleop_design.synthesis.spec.DesignSpec`) of one condition.

    The condition changes the problem's system through its verbs: ``Ts`` is the digital
    controller's sample period (:meth:`~teleop_design.models.system.Teleoperator.with_controller`),
    ``delay`` is
    :meth:`~teleop_design.models.system.Teleoperator.with_delay`, a parameter
    :meth:`~teleop_design.models.system.Teleoperator.with_parameters` (a bare name on both
    sides); the problem's ``[design]`` table is then parsed on that system, so that its
    scenarios vary the condition's system; ``scenarios`` replaces them with the named set.

    Raises
    ------
    ModelError, ParameterError
        A value the system refuses (``key`` names it).
    ProblemFileError
        A scenario set that does not parse.
    """
    from ..models.system import Teleoperator
    from . import parse_design

    problem = spec.problem
    system = problem.system
    table = dict(problem.design)
    for name, value in condition.values:
        if name == "Ts":
            system = system.with_controller(_with_period(system.controller, value))
        elif name == "delay":
            if not isinstance(system, Teleoperator):
                raise ModelError("an effector has no channel: a delay condition needs a "
                                 "teleoperator", key="delay")
            if not 0 <= value <= 1e4:
                raise ModelError(f"a delay is 0 to 1e4 s, got {value!r}", key="delay")
            system = system.with_delay(value)
        elif name == "scenarios":
            if value != _PROBLEM_SET:
                table["scenarios"] = [dict(s) for s in spec.scenario_sets[value]]
        else:
            system = _with_parameter(system, name, value)
    design = parse_design(table, system, problem.gains, problem.source)
    over = {k: v for k, v in (("method", spec.method), ("points", spec.points)) if v is not None}
    return replace(design, **over) if over else design


def _with_period(controller: Any, Ts: float) -> Any:
    """``controller`` at sample period ``Ts`` (its computation delay the same fraction of the
    period), or a plain one (no computation delay, differenced velocity) for ``None``."""
    from ..models.digital import DigitalController

    try:
        if controller is None:
            return DigitalController(Ts)
        return controller.at_period(Ts)
    except TeleopError as exc:
        raise ModelError(str(exc), key="Ts") from None


def _with_parameter(system: Any, name: str, value: float) -> Any:
    from ..models.system import Teleoperator

    side, _, base = name.rpartition(".")
    if isinstance(system, Teleoperator):
        if side and side not in ("master", "slave"):
            raise ParameterError(f"{name!r}: a teleoperator's sides are master and slave",
                                 key=name)
        sides = (side,) if side else ("master", "slave")
        for s in sides:
            known = system.device(s).parameter_names
            if base not in known:
                raise ParameterError(f"{base!r} is not a parameter of the {s}"
                                     f"{suggest(base, known)}", key=name)
            system = system.with_parameters(s, {base: float(value)})
        return system
    if side:
        raise ParameterError(f"{name!r}: an effector's parameters have no side", key=name)
    known = system.device.parameter_names
    if base not in known:
        raise ParameterError(f"{base!r} is not a parameter of the device{suggest(base, known)}",
                             key=name)
    return system.with_parameters({base: float(value)})


def _quoted(name: str) -> str:
    return f'"{name}"' if "." in name else name


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()

