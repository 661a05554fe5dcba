"""The problem a command reads, its options checked, and errors named by their file key."""

from __future__ import annotations

import argparse
import math
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ProblemFileError, TeleopError
from ..problem_file import Problem, load_problem
from ..ranges import within_ranges

__all__ = ["DEFAULT_DESIGN", "DesignProblem", "blame", "default_design_path", "design_options",
           "inputs", "load", "load_design", "loaded", "number", "positive_number"]

from .names import DEFAULT_DESIGN  # noqa: E402  (defined where --help reads it)

_OPTION_RANGES = {"--max-drag": "max_drag"}
"""Options that set a ``[design]`` quantity: their range is that entry's (ranges.py)."""

_ARGUMENT_OPTIONS = {"workers": "--workers", "max_drag": "--max-drag", "points": "--points",
                     "method": "--method", "omega": "--omega"}
"""The option that sets a library function's keyword argument (an error's ``key``)."""

_LOADED: ContextVar[Problem | None] = ContextVar("teleop_design_cli_problem", default=None)
"""The problem the running command loaded: an error's ``key`` is mapped to its file key."""


def default_design_path() -> Path:
    """The packaged default design problem (the paper's teleoperator under 2 ms of delay)."""
    return Path(__file__).resolve().parent.parent / "problems" / DEFAULT_DESIGN


def inputs(args: argparse.Namespace | None) -> list[Path]:
    """The files the command reads (never overwritten)."""
    if args is None:
        return []
    problem = getattr(args, "problem", None)
    if problem is None and getattr(args, "command", None) == "design":
        return [default_design_path()]
    return [Path(problem)] if isinstance(problem, str) else []


def number(text: str | None, source: str, key: str) -> float | None:
    """``text`` as a float (``None`` stays ``None``); a :class:`ProblemFileError` naming
    ``key`` if it is not a number."""
    if text is None:
        return None
    try:
        x = float(text)
    except ValueError:
        raise ProblemFileError(source, key, f"must be a number (or 'inf'), got {text!r}") from None
    if math.isnan(x):
        raise ProblemFileError(source, key, f"must be a number, got {text!r}")
    return x


def positive_number(text: str | None, source: str, key: str, unit: str) -> float | None:
    """:func:`number`, positive and finite, within the range of the ``[design]`` entry the
    option sets (``--max-drag``: ``max_drag``)."""
    from ..ranges import DESIGN_RANGES

    x = number(text, source, key)
    if x is not None and not (math.isfinite(x) and x > 0):
        raise ProblemFileError(source, key, f"must be a positive number ({unit}), got {text!r}")
    rng = DESIGN_RANGES.get(_OPTION_RANGES.get(key, ""))
    if x is not None and rng is not None and x not in rng:
        raise ProblemFileError(source, key, f"is outside its range ({rng.describe()}), got {text}")
    return x


def load(path: str | Path) -> Problem:
    """:func:`load_problem`, remembered so that an error from the analyses names the file key.

    The file's values are checked against their ranges here; the analyses that follow may
    sweep a parameter beyond them (a locus to infinity), see :func:`teleop_design.cli.main`.
    """
    with within_ranges():
        problem = load_problem(path)
    _LOADED.set(problem)
    return problem


def loaded() -> ContextVar[Problem | None]:
    """The context variable holding the problem the running command loaded."""
    return _LOADED


def blame(problem: Problem, exc: TeleopError, fallback: str | None) -> ProblemFileError:
    """``exc`` as a :class:`ProblemFileError` naming the problem-file key it concerns.

    The library names the input at fault by its dotted name (``exc.key``: ``"slave.Km"``,
    ``"master.Kp"``, ``"channel.T"``); this is the key of the file that set it
    (``params.slave.Km``, ``gains.master.Kp``), the option that set a keyword argument
    (``"workers"`` is ``--workers``), else ``fallback``.
    """
    name = getattr(exc, "key", None)
    key = _ARGUMENT_OPTIONS.get(name or "") or problem.file_key(name) or fallback
    msg = exc.message if isinstance(exc, ProblemFileError) else str(exc)
    return ProblemFileError(problem.source, key, msg)


@dataclass(frozen=True)
class DesignProblem:
    """A problem file with its parsed ``[design]`` table; ``default`` when none was named."""

    problem: Problem
    spec: Any  # DesignSpec
    default: bool


def load_design(path: str | None) -> DesignProblem:
    """The design problem in ``path`` (the packaged default when ``None``)."""
    from ..problem_file import parse_design

    default = path is None
    problem = load(default_design_path() if default else path)  # type: ignore[arg-type]
    if problem.design is None:
        raise ProblemFileError(
            problem.source, "design",
            "the file has no [design] table (variables, constraints, ...); see "
            f"{default_design_path()} for one",
        )
    spec = parse_design(problem.design, problem.system, problem.gains, problem.source)
    return DesignProblem(problem, spec, default)


def design_options(dp: DesignProblem, args: argparse.Namespace) -> tuple[str, int, int]:
    """``(method, points, workers)``: the options, else the file's ``design.method`` and
    ``design.points``, and 1 worker. ``workers`` is checked by the library (``--workers``)."""
    src = dp.problem.source
    method = dp.spec.method if args.method is None else args.method
    points = dp.spec.points if args.points is None else args.points
    if not 2 <= points <= 500:
        raise ProblemFileError(src, "--points", f"must be from 2 to 500 (a front has two ends), "
                                                f"got {points}")
    workers = 1 if getattr(args, "workers", None) is None else args.workers
    return method, points, workers
