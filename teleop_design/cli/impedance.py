"""``teleop-design impedance``: the free-space impedance and hybrid two-port parameters over
frequency, and Llewellyn's absolute-stability test."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any, TextIO

import numpy as np

from ..errors import ProblemFileError, RequestError
from ..models.system import Effector
from ..problem_file import Problem
from .output import check_plot_path, format_impedance, json_ready, print_json, record_output
from .problem import blame, load

__all__ = ["impedance_report", "run"]


def impedance_report(problem: Problem, omega: Sequence[float] | None = None) -> tuple[dict[str, Any], Any]:
    """The free-space impedance and hybrid parameters of ``problem`` (JSON-ready) and the
    :class:`~teleop_design.analysis.twoport.HybridResponse` they came from.

    Keys: ``omega`` (rad/s), ``Z`` (N/m), ``h11`` (N·s/m), ``h12`` (1), ``h21`` (1), ``h22``
    (m/(N·s)), each a list of ``[real, imag]``; ``ideal`` (the ideal values: h11 = h22 = 0,
    h12 = 1, h21 = −1); ``llewellyn`` (``holds``, ``worst_omega`` rad/s, ``worst_value``).
    """
    from ..analysis.twoport import hybrid_response, llewellyn

    if isinstance(problem.system, Effector):
        raise ProblemFileError(problem.source, "system.kind", "the two-port needs a teleoperator")
    try:
        resp = hybrid_response(problem.system, problem.gains, omega)
        ll = llewellyn(problem.system, problem.gains)
    except RequestError as exc:
        raise blame(problem, exc, "gains") from None

    def pairs(x: np.ndarray) -> list[list[float]]:
        return [[float(v.real), float(v.imag)] for v in x]

    report = {
        "title": problem.title,
        "source": problem.source,
        "omega": [float(w) for w in resp.omega],
        "Z": pairs(resp.Z), "h11": pairs(resp.h11), "h12": pairs(resp.h12),
        "h21": pairs(resp.h21), "h22": pairs(resp.h22),
        "ideal": {"h11": 0.0, "h12": 1.0, "h21": -1.0, "h22": 0.0},
        "llewellyn": json_ready({
            "holds": bool(ll.holds),
            "worst_omega": float(ll.worst_omega),
            "worst_value": float(ll.worst_value),
        }),
        "units": {"omega": "rad/s", "Z": "N/m", "h11": "N·s/m", "h12": "1", "h21": "1",
                  "h22": "m/(N·s)"},
    }
    return report, resp



def run(args: argparse.Namespace, out: TextIO) -> int:
    plot = check_plot_path(args.plot, args) if args.plot is not None else None
    problem = load(args.problem)
    report, resp = impedance_report(problem)
    if plot is not None:
        from ..plots.bode import plot_impedance

        fig = plot_impedance(resp)
        fig.suptitle(f"{problem.title}: free-space impedance and hybrid parameters")
        try:
            fig.savefig(plot)
            record_output(plot)
        except OSError as exc:
            raise ProblemFileError(str(plot), "--plot", f"cannot be written ({exc.strerror or exc})") from None
        report["plot"] = str(plot)
    if args.json:
        print_json(report, out)
    else:
        out.write(format_impedance(report) + "\n")
    return 0



