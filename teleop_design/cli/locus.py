"""``teleop-design locus``: the root locus along one gain or parameter, with its exact
stability limits (under an exact delay: the rightmost characteristic roots)."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from ..analysis.locus import RootLocus, root_locus
from ..analysis.path import Path as LocusPath
from ..analysis.path import path_along
from ..analysis.summaries import delay_root_locus
from ..errors import ProblemFileError, RequestError
from ..models.system import GAIN_UNITS, Effector
from ..problem_file import Problem, locus_end_problem, vary_problem
from .files import check_plot_path, record_output
from .output import finite_or_none, format_locus, json_ready, pairs, print_json
from .problem import blame, load, number

__all__ = ["locus_report", "run"]


def locus_report(problem: Problem, locus: RootLocus) -> dict[str, Any]:
    """The root locus of ``problem`` as a JSON-ready dictionary.

    Keys: ``title``, ``source``, ``vary``, ``tied`` (the gains ``vary`` sets together, equal:
    ``["master.Kp", "slave.Kp"]`` for a bare ``Kp`` of a teleoperator; else ``null``),
    ``sample_period`` (a digital controller's ``Ts`` in s, its crossings those of the unit
    circle; ``null`` for a continuous one),
    ``unit``, ``range`` (``[low, high]`` actually
    covered, ``null`` for an infinite end), ``fixed_gains``, ``crossings`` (each with
    ``gain`` in ``unit``, ``omega`` in rad/s, ``null`` for a pole through infinity,
    ``direction`` ``"unstable"`` or ``"stable"`` as the value increases through ``gain``, and
    ``method``), ``stable_intervals`` (closed-open ``[low, high]``, ``null`` for an unbounded
    end), ``n_points`` (values at which the poles were computed), ``start_poles`` and
    ``zeros`` (``[real, imag]`` in rad/s; ``zeros`` is ``null`` where the path has none),
    ``values`` (the ``n_points`` values of ``vary``, increasing, in ``unit``) and ``branches``
    (one list per branch of ``[real, imag]`` in rad/s, one pair per value, continuous in the
    value: ``branches[j][k]`` is pole ``j`` at ``values[k]``; ``null`` where a pole is at
    infinity). Under an exact delay the branches are the rightmost characteristic roots.
    """
    lim = locus.limits
    base = locus.vary.rpartition(".")[2]
    fixed = {
        k: float(v)
        for k, v in problem.system.closed_loop(problem.gains).gains.items()
        if not (k == locus.vary or (base in GAIN_UNITS and k.endswith("." + locus.vary)))
    }
    # a gain's unit is its device's command unit per m, N, m/s (the loop does not carry it)
    unit = problem.system.gain_unit(locus.vary) if base in GAIN_UNITS else lim.unit
    tied = None
    if base in GAIN_UNITS and "." not in locus.vary and not isinstance(problem.system, Effector):
        tied = [f"master.{base}", f"slave.{base}"]
    return {
        "title": problem.title,
        "source": problem.source,
        "vary": lim.vary,
        "tied": tied,
        "sample_period": (None if problem.system.controller is None
                          else problem.system.controller.Ts),
        "unit": unit,
        "range": [finite_or_none(lim.low), finite_or_none(lim.high)],
        "fixed_gains": fixed,
        "crossings": [
            {
                "gain": float(c.gain),
                "omega": finite_or_none(c.omega),
                "direction": c.direction,
                "method": c.method,
            }
            for c in lim.crossings
        ],
        "stable_intervals": [[finite_or_none(a), finite_or_none(b)] for a, b in lim.stable_intervals],
        "n_points": int(locus.gains.size),
        "start_poles": pairs(locus.start),
        "zeros": None if locus.zeros is None else pairs(locus.zeros),
        "values": json_ready([float(x) for x in locus.gains]),
        "branches": json_ready([pairs(locus.poles[:, j]) for j in range(locus.poles.shape[1])]),
        "units": {
            "gain": unit, "values": unit, "omega": "rad/s", "poles": "rad/s",
            "branches": "rad/s",
            "fixed_gains": {k: problem.system.gain_unit(k) for k in fixed},
        },
    }



@dataclass(frozen=True)
class _LocusRequest:
    vary: str
    vary_key: str
    low: float
    low_key: str
    high: float
    high_key: str



def _locus_request(problem: Problem, args: argparse.Namespace) -> _LocusRequest:
    src = problem.source
    low = number(args.low, src, "--from")
    high = number(args.high, src, "--to")
    file = problem.locus
    if args.vary is None and file is None:
        raise ProblemFileError(
            src, "--vary", "name what varies (the file has no [locus] table with 'vary')"
        )
    vary, vary_key = (args.vary, "--vary") if args.vary is not None else (file.vary, "locus.vary")
    use_file = file is not None and file.vary == vary
    if low is not None:
        low_key = "--from"
    elif use_file:
        low, low_key = file.low, "locus.from"
    else:
        low, low_key = 0.0, "--from"
    if high is not None:
        high_key = "--to"
    elif use_file:
        high, high_key = file.high, "locus.to"
    else:
        high, high_key = math.inf, "--to"
    for x, key in ((low, low_key), (high, high_key)):
        bad = locus_end_problem(vary, x)
        if bad:
            raise ProblemFileError(src, key, bad)
    if not low < high:
        # blame what the command line set: --to if given, else --from, else the file
        key = "--to" if args.high is not None else low_key
        raise ProblemFileError(src, key, f"the range needs from < to, got from = {low}, to = {high}")
    return _LocusRequest(vary, vary_key, low, low_key, high, high_key)



def _path_for(problem: Problem, req: _LocusRequest) -> LocusPath:
    problem_with_vary = vary_problem(problem.system, req.vary)
    if problem_with_vary:
        raise ProblemFileError(problem.source, req.vary_key, problem_with_vary)
    try:
        path = path_along(problem.system, problem.gains, req.vary)
    except RequestError as exc:
        raise blame(problem, exc, req.vary_key) from None
    if path.lower >= 0 and req.low < 0:
        raise ProblemFileError(
            problem.source, req.low_key,
            f"{req.vary} is a physical parameter ({path.unit}) and cannot be negative, "
            f"got from = {req.low}",
        )
    if req.high <= path.lower:
        raise ProblemFileError(
            problem.source, req.high_key,
            f"must exceed the smallest value {req.vary} can take, {path.lower:g} {path.unit}",
        )
    return path


def _delay_locus(problem: Problem, req: _LocusRequest) -> RootLocus:
    """The locus under an exact delay: rightmost roots along a gain or an affine parameter."""
    problem_with_vary = vary_problem(problem.system, req.vary)
    if problem_with_vary:
        raise ProblemFileError(problem.source, req.vary_key, problem_with_vary)
    if not math.isfinite(req.high) or not math.isfinite(req.low):
        raise ProblemFileError(
            problem.source, req.high_key,
            "with an exact delay the crossings go on without bound as the value grows: "
            "give a finite range (--from, --to)",
        )
    base = req.vary.rpartition(".")[2]
    if base not in GAIN_UNITS and req.low < 0:
        raise ProblemFileError(
            problem.source, req.low_key, f"{req.vary} is a physical parameter and cannot be negative"
        )
    try:
        return delay_root_locus(problem.system, problem.gains, req.vary, req.low, req.high)
    except RequestError as exc:
        raise blame(problem, exc, req.vary_key) from None


def _save_plot(locus: RootLocus, path: Path, title: str) -> None:
    from ..plots.locus import save_locus_plot  # matplotlib only when a plot is asked for

    try:
        save_locus_plot(locus, path, title=title)
        record_output(path)
    except OSError as exc:
        raise ProblemFileError(
            str(path), "--plot", f"cannot be written ({exc.strerror or exc})"
        ) from None



def run(args: argparse.Namespace, out: TextIO) -> int:
    plot = check_plot_path(args.plot, args) if args.plot is not None else None
    problem = load(args.problem)
    req = _locus_request(problem, args)
    if not problem.system.digital and problem.system.closed_loop(problem.gains).has_delay:
        locus = _delay_locus(problem, req)
    else:
        path = _path_for(problem, req)
        try:
            locus = root_locus(path, req.low, req.high)
        except RequestError as exc:
            raise blame(problem, exc, req.vary_key) from None
    report = locus_report(problem, locus)
    if plot is not None:
        _save_plot(locus, plot, f"{problem.title}: root locus of {locus.vary}")
        report["plot"] = str(plot)
    if args.json:
        print_json(report, out)
    else:
        out.write(format_locus(report) + "\n")
    return 0



