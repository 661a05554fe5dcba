"""``teleop-design analyze``: the closed loop at the file's gains (model, poles, stability,
criteria, margins)."""

from __future__ import annotations

import argparse
from typing import Any, TextIO

import numpy as np

from ..analysis.criteria import criteria
from ..analysis.margins import margins
from ..analysis.poles import damping, spectrum
from ..errors import RequestError
from ..models.channel import Channel
from ..models.system import Effector, System
from ..params import PARAM_INFO, PRESETS, Params
from ..problem_file import Problem
from .output import MARGIN_UNITS, METRIC_UNITS, format_analyze, gain_unit, json_ready, print_json
from .problem import blame, load

__all__ = ["analyze_report", "run", "system_summary"]


def _channel_summary(ch: Channel) -> dict[str, Any]:
    out: dict[str, Any] = {"model": ch.model, "T": ch.T}
    if ch.model == "pade":
        out["order"] = ch.order
    if ch.extra_delay:
        out["extra_delay"] = ch.extra_delay
    return out


def _param_changes(params: Params) -> dict[str, float]:
    """The parameters that differ from Table 1 (the ``paper`` preset)."""
    ref = PRESETS["paper"].as_dict()
    return {k: v for k, v in params.as_dict().items() if v != ref[k]}


def system_summary(system: System) -> dict[str, Any]:
    """The structure of ``system`` as a JSON-ready dictionary.

    Keys: ``kind``; ``order`` (effector) or ``master_order``, ``slave_order`` and
    ``channel`` (teleoperator, each direction's ``model``, ``T`` in s and Padé ``order``);
    ``params`` (every Table 1 value, per side for a teleoperator) and ``params_changed``
    (those differing from the ``paper`` preset).
    """
    if isinstance(system, Effector):
        return {
            "kind": "effector",
            "order": system.order,
            "params": system.params.as_dict(),
            "params_changed": _param_changes(system.params),
        }
    return {
        "kind": "teleoperator",
        "master_order": system.master_order,
        "slave_order": system.slave_order,
        "channel": {
            "to_slave": _channel_summary(system.to_slave),
            "to_master": _channel_summary(system.to_master),
        },
        "params": {"master": system.master.as_dict(), "slave": system.slave.as_dict()},
        "params_changed": {
            "master": _param_changes(system.master),
            "slave": _param_changes(system.slave),
        },
    }


def analyze_report(problem: Problem) -> dict[str, Any]:
    """The closed loop of ``problem`` at its gains: model, poles and stability.

    Returns a JSON-ready dictionary with ``title``, ``source``, ``system`` (see
    :func:`system_summary`), ``states`` (name and unit of each differential state),
    ``algebraic`` (variables of a descriptor loop), ``gains`` (every gain, missing ones 0),
    ``order`` (number of finite poles), ``poles`` (``[real, imag]`` in rad/s),
    ``natural_frequency`` (``|s|``, rad/s), ``damping`` (``−Re s / |s|``), ``stable``,
    ``stability`` (``"stable"``, ``"unstable"`` or ``"undecided"`` where a pole lies within
    its error bound of the axis, or the delay roots did not converge; ``stable`` is then
    false) and ``stability_reason`` (why undecided, else ``null``), ``spectral_abscissa``
    (rad/s), ``condition`` (largest eigenvalue condition number),
    ``metrics`` (:func:`teleop_design.analysis.criteria.criteria`; a criterion that is not
    applicable is ``null`` with its reason in ``metrics.not_applicable``), ``margins``
    (:func:`teleop_design.analysis.margins.margins`; ``null`` when every gain is zero) and
    ``units``. With an exact delay (``delay: true``) the poles are the ``order`` rightmost
    characteristic roots of the delay system and the spectral abscissa is that system's.
    Infinite values (no limit found) are ``null``.

    Raises
    ------
    ProblemFileError
        The loop's algebraic part is singular at these gains, or an analysis cannot be posed.
    """
    loop = problem.system.closed_loop(problem.gains)
    try:
        if loop.has_delay:
            from ..analysis.delay import delay_spectrum

            roots = delay_spectrum(loop, count=loop.n_dynamic)
            poles, sa, cond = roots.roots, roots.spectral_abscissa, None
            stable = bool(sa < 0 and roots.converged)
            stability, reason = ("stable" if stable else "unstable"), None
            if not roots.converged:
                stability = "undecided"
                reason = (f"the characteristic roots did not converge with {roots.n_nodes} "
                          "collocation nodes")
        else:
            spec = spectrum(loop)
            poles, sa, cond, stable = spec.poles, spec.spectral_abscissa, spec.condition, spec.stable
            stability, reason = spec.stability, spec.reason
        metrics = criteria(problem.system, problem.gains).as_dict()
        marg = margins(problem.system, problem.gains).as_dict() if any(loop.gains.values()) else None
    except RequestError as exc:
        raise blame(problem, exc, "gains") from None
    n = loop.n_dynamic
    return {
        "title": problem.title,
        "source": problem.source,
        "system": system_summary(problem.system),
        "states": [{"name": s.name, "unit": s.unit} for s in loop.states[:n]],
        "algebraic": [{"name": s.name, "unit": s.unit} for s in loop.states[n:]],
        "gains": {k: float(v) for k, v in loop.gains.items()},
        "order": n,
        "delay": bool(loop.has_delay),
        "stable": bool(stable),
        "stability": stability,
        "stability_reason": reason,
        "spectral_abscissa": float(sa),
        "poles": [[float(p.real), float(p.imag)] for p in poles],
        "natural_frequency": [float(x) for x in np.abs(poles)],
        "damping": [float(z) for z in damping(poles)],
        "condition": None if cond is None else float(cond),
        "metrics": json_ready(metrics),
        "margins": None if marg is None else json_ready(marg),
        "units": {
            "gains": {k: gain_unit(k) for k in loop.gains},
            "poles": "rad/s",
            "natural_frequency": "rad/s",
            "damping": "1",
            "spectral_abscissa": "rad/s",
            "metrics": METRIC_UNITS,
            "margins": MARGIN_UNITS,
            "params": {k: unit for k, (unit, _) in PARAM_INFO.items()},
        },
    }


def run(args: argparse.Namespace, out: TextIO) -> int:
    problem = load(args.problem)
    report = analyze_report(problem)
    if args.json:
        print_json(report, out)
    else:
        out.write(format_analyze(report) + "\n")
    return 0



