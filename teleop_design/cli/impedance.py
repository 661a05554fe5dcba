"""``teleop-design impedance``: the free-space impedance and hybrid two-port parameters over
frequency, and Llewellyn's absolute-stability test."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from typing import Any, TextIO

import numpy as np

from ..errors import ProblemFileError, RequestError
from ..models.system import Effector
from ..problem_file import Problem
from .files import check_plot_path, save_figure
from .output import format_impedance, json_ready, pairs, print_json
from .problem import blame, load, number

__all__ = ["impedance_report", "run"]


def omega_range(problem: Problem, text: Sequence[str] | None) -> tuple[float, float] | None:
    """``--omega MIN MAX`` checked: ``0 < MIN < MAX < inf`` rad/s (``None`` when not given)."""
    if text is None:
        return None
    lo, hi = (number(t, problem.source, "--omega") for t in text)
    assert lo is not None and hi is not None
    if not (0 < lo < hi < math.inf):
        raise ProblemFileError(problem.source, "--omega",
                               f"needs 0 < MIN < MAX < inf (rad/s), got {text[0]} {text[1]}")
    return lo, hi


def impedance_report(problem: Problem, omega: tuple[float, float] | None = None,
                     points: int = 400) -> tuple[dict[str, Any], Any]:
    """The free-space impedance and hybrid parameters of ``problem`` (JSON-ready) and the
    :class:`~teleop_design.analysis.twoport.HybridResponse` they came from.

    ``omega`` is the range ``(low, high)`` in rad/s (``points`` log-spaced frequencies, the
    range of Llewellyn's test too); default the loop's own
    (:func:`~teleop_design.analysis.twoport.frequency_range`).

    Keys: ``omega`` (rad/s), ``Z`` (N/m), ``h11`` (N·s/m), ``h12`` (1), ``h21`` (1), ``h22``
    (m/(N·s)), each a list of ``[real, imag]``; ``ideal`` (the ideal values: h11 = h22 = 0,
    h12 = 1, h21 = −1); ``nyquist`` (a digital controller's ``π / Ts``, rad/s, else
    ``null``); ``llewellyn``: ``holds``, ``worst_condition`` (``"eta"``, Llewellyn's
    parameter, needing ``>= 1``; ``"product"`` where ``h12 h21`` vanishes on the whole range,
    needing ``>= 0``), ``worst_value`` and ``worst_omega`` (rad/s) where it is smallest,
    ``omega_range`` (the tested range, rad/s), ``borderline`` (``true`` where the verdict is
    borderline: the minimum within 1e-6 of its bound, or at an end of the range) and
    ``borderline_reasons`` (one sentence each).
    """
    from ..analysis.twoport import hybrid_response, llewellyn

    if isinstance(problem.system, Effector):
        raise ProblemFileError(problem.source, "system.kind", "the two-port needs a teleoperator")
    grid = None if omega is None else np.geomspace(omega[0], omega[1], points)
    try:
        resp = hybrid_response(problem.system, problem.gains, grid)
        ll = llewellyn(problem.system, problem.gains, omega_range=omega)
    except RequestError as exc:
        raise blame(problem, exc, "gains") from None
    report = {
        "title": problem.title,
        "source": problem.source,
        "omega": [float(w) for w in resp.omega],
        "Z": pairs(resp.Z), "h11": pairs(resp.h11), "h12": pairs(resp.h12),
        "h21": pairs(resp.h21), "h22": pairs(resp.h22),
        "ideal": {"h11": 0.0, "h12": 1.0, "h21": -1.0, "h22": 0.0},
        "nyquist": (None if problem.system.controller is None
                    else problem.system.controller.nyquist),
        "llewellyn": json_ready({
            "holds": bool(ll.holds),
            "worst_condition": "product" if ll.eta is None else "eta",
            "worst_value": float(ll.worst_value),
            "worst_omega": float(ll.worst_omega),
            "omega_range": [float(x) for x in ll.omega_range],
            "borderline": bool(ll.borderline),
            "borderline_reasons": list(ll.borderline),
        }),
        "units": {"omega": "rad/s", "nyquist": "rad/s", "Z": "N/m", "h11": "N·s/m", "h12": "1", "h21": "1",
                  "h22": "m/(N·s)", "llewellyn": {"worst_omega": "rad/s", "worst_value": "1",
                                                  "omega_range": "rad/s"}},
    }
    return report, resp


def run(args: argparse.Namespace, out: TextIO) -> int:
    """``teleop-design impedance``."""
    plot = check_plot_path(args.plot, args) if args.plot is not None else None
    problem = load(args.problem)
    report, resp = impedance_report(problem, omega_range(problem, args.omega))
    if plot is not None:
        from ..plots.bode import plot_impedance

        ctrl = problem.system.controller
        fig = plot_impedance(resp, nyquist=None if ctrl is None else ctrl.nyquist)
        fig.suptitle(f"{problem.title}: free-space impedance and hybrid parameters")
        save_figure(fig, plot)
        report["plot"] = str(plot)
    if args.json:
        print_json(report, out)
    else:
        out.write(format_impedance(report) + "\n")
    return 0



