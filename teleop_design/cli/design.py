"""``teleop-design pareto`` and ``teleop-design design``: the Pareto front of a ``[design]``
problem, and the recommended gains on it, verified independently."""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NoReturn, TextIO

from ..errors import ProblemFileError, RequestError
from ..problem_file import Problem
from .files import (
    check_file_path,
    check_plot_path,
    refuse_foreign,
    save_figure,
    write_csv,
    write_outputs,
)
from .output import (
    MARGIN_UNITS,
    OBJECTIVE_UNITS,
    bound,
    constraint_json,
    format_pareto,
    json_ready,
    margins_json,
    pairs,
    print_json,
    progress_bar,
)
from .problem import DesignProblem, blame, design_options, load_design, positive_number

__all__ = ["EXIT_METHOD_FAILED", "MethodFailedError", "cli_workers", "design_report",
           "pareto_report", "run_design", "run_pareto"]


def _gains_json(gains: Mapping[str, float]) -> dict[str, float]:
    return {k: float(v) for k, v in gains.items()}


def _controller_json(problem: Problem, spec: Any) -> dict[str, Any] | None:
    """The controller of the JSON documents: :func:`~teleop_design.cli.analyze.controller_summary`
    of the problem's, or, where the sample period is designed, its range (``designed``:
    ``low``, ``high`` in s) with the law's other settings (the computation delay as a
    fraction of the period) instead of the file's placeholder period."""
    from .analyze import controller_summary

    c = problem.system.controller
    if c is None or spec.sample_period is None:
        return controller_summary(problem.system)
    sp = spec.sample_period
    return {
        "designed": {"low": sp.low, "high": sp.high, "Ts_min": spec.constraints.Ts_min},
        "compute_delay_fraction": c.compute_delay / c.Ts,
        "velocity": c.velocity, "velocity_cutoff": c.velocity_cutoff,
        "text": (f"sample period designed over {sp.low:.6g} to {sp.high:.6g} s, computation "
                 f"delay {c.compute_delay / c.Ts:.6g} of the period, {c.velocity} velocity"),
    }


def pareto_report(problem: Problem, spec: Any, front: Any) -> dict[str, Any]:
    """The Pareto front as a JSON-ready dictionary.

    Keys: ``title``, ``source``, ``method``, ``status`` (``ok``, ``infeasible``, ``failed``),
    ``message``, ``objectives``, ``points`` (each: ``gains`` keyed like ``"master.Kp"``,
    ``intersystem_stiffness`` N/m, ``drag`` N·s/m, ``sample_period`` s and ``sample_rate`` Hz
    (the point's own where the sample period is a design variable, the controller's under a
    fixed one, ``null`` for a continuous law), ``objectives``, ``constraints``: name ->
    :func:`~teleop_design.cli.output.constraint_json`, ``active``), ``sample_periods`` (s: the
    levels of a front over the sample period, else ``null``), ``hypervolume``
    (product of the objectives' units) against ``reference``, ``evaluations`` (model
    evaluations), ``seconds``, ``controller`` (a digital controller's rate and each command
    part's delay in samples, :func:`~teleop_design.cli.analyze.controller_summary`; where the
    sample period is designed, its range instead; ``null`` for a continuous one), ``digital`` (under a digital controller, how the designs proposed on
    the continuous counterpart fared in the sampled-data loop; else ``null``) and ``units``.
    """
    from ..synthesis.evaluate import stiffness_and_drag

    points = []
    for p in front.points:
        k_is, drag = stiffness_and_drag(spec, p)
        Ts = p.sample_period
        if Ts is None and problem.system.controller is not None and spec.sample_period is None:
            Ts = problem.system.controller.Ts
        points.append(json_ready({
            "gains": _gains_json(p.gains),
            "intersystem_stiffness": k_is,
            "drag": drag,
            "sample_period": Ts,
            "sample_rate": None if Ts is None else 1.0 / Ts,
            "objectives": {k: float(v) for k, v in p.objectives.items()},
            "constraints": {c.name: constraint_json(c) for c in p.constraints},
            "active": list(p.active),
        }))
    o1, o2 = front.objectives
    return {
        "title": problem.title,
        "source": problem.source,
        "controller": _controller_json(problem, spec),
        "sample_periods": None if spec.sample_period is None else json_ready(
            list(front.extra.get("sample_periods", ()))),
        "digital": front.extra.get("digital"),
        "method": front.method,
        "status": front.status.value,
        "message": front.message,
        "objectives": list(front.objectives),
        "points": points,
        "hypervolume": json_ready(float(front.hypervolume)),
        "reference": json_ready([float(x) for x in front.reference]),
        "evaluations": int(front.evaluations),
        "seconds": float(front.seconds),
        "units": {
            "gains": {k: spec.scenarios[0].system.gain_unit(k)
                      for k in spec.scenarios[0].system.gain_names},
            "intersystem_stiffness": "N/m",
            "drag": "N·s/m",
            "sample_period": "s",
            "sample_rate": "Hz",
            "sample_periods": "s",
            "objectives": {o: OBJECTIVE_UNITS[o] for o in front.objectives},
            "hypervolume": f"({OBJECTIVE_UNITS[o1]})·({OBJECTIVE_UNITS[o2]})",
            "reference": [OBJECTIVE_UNITS[o1], OBJECTIVE_UNITS[o2]],
            "seconds": "s",
        },
    }



def _binding_key(spec: Any, front: Any) -> str:
    """The problem-file key of the constraint an infeasible front names, else ``design``."""
    from dataclasses import fields

    name = str(front.extra.get("binding", "")) if front.extra else ""
    known = {f.name for f in fields(spec.constraints)}
    if name in known:
        return f"design.constraints.{name}"
    for k in sorted(known, key=len, reverse=True):
        if k in (front.message or ""):
            return f"design.constraints.{k}"
    return "design"


from .names import EXIT_METHOD_FAILED  # noqa: E402  (defined where cli.main reads it)


class MethodFailedError(ProblemFileError):
    """The design method failed (front status ``failed``): exit :data:`EXIT_METHOD_FAILED`."""

    exit_status = EXIT_METHOD_FAILED


def _front_failure(dp: DesignProblem, front: Any, args: argparse.Namespace) -> NoReturn:
    """Raise the error of a front that is not OK: a :class:`ProblemFileError` (exit 2) for an
    infeasible problem (the request cannot be met), naming the binding constraint, or a
    :class:`MethodFailedError` (exit :data:`EXIT_METHOD_FAILED`) when the method failed."""
    if front.status.value == "infeasible":
        raise ProblemFileError(dp.problem.source, _binding_key(dp.spec, front),
                               f"infeasible: {front.message or 'no design meets every constraint'}")
    msg = front.message or f"the {front.method} method failed"
    if "method failed" not in msg:
        msg = f"the {front.method} method failed: {msg}"
    key = "--method" if getattr(args, "method", None) else "design.method"
    raise MethodFailedError(dp.problem.source, key, msg)


def cli_workers(args: argparse.Namespace, fallback: int) -> int:
    """``--workers``, else the cores available
    (:func:`~teleop_design.synthesis.study.available_cores`); ``fallback`` is what
    :func:`~teleop_design.cli.problem.design_options` gave (1 without the option)."""
    from ..synthesis.study import available_cores

    return available_cores() if getattr(args, "workers", None) is None else fallback


def run_pareto(args: argparse.Namespace, out: TextIO) -> int:
    """``teleop-design pareto``."""
    from ..synthesis.front import pareto_front

    plot = check_plot_path(args.plot, args) if args.plot is not None else None
    csv_path = check_file_path(args.csv, "--csv", args) if args.csv is not None else None
    dp = load_design(args.problem)
    method, points, workers = design_options(dp, args)
    workers = cli_workers(args, workers)
    bar = progress_bar(args, f"pareto ({method})")
    try:
        front = pareto_front(dp.spec, method=method, points=points, progress=bar, workers=workers)
    except RequestError as exc:
        raise blame(dp.problem, exc, "design") from None
    finally:
        if bar is not None:
            bar.close()
    report = pareto_report(dp.problem, dp.spec, front)
    if csv_path is not None:
        write_csv(report, csv_path)
        report["csv"] = str(csv_path)
    if plot is not None:
        from ..plots.front import plot_front

        save_figure(plot_front(front, title=dp.problem.title), plot, dpi=110)
        report["plot"] = str(plot)
    if args.json:
        print_json(report, out)
    else:
        out.write(format_pareto(report) + "\n")
    if front.status.value != "ok":
        _front_failure(dp, front, args)
    return 0


def _default_note(dp: DesignProblem) -> list[str]:
    from ..synthesis.report import describe_problem

    if not dp.default:
        return []
    return [
        "No problem file given: designing the default problem named above, with these "
        "defaults:",
        *[f"  {x}" for x in describe_problem(dp.spec)],
        f"  method {dp.spec.method}, {dp.spec.points} front points",
        "Copy that file and edit it to design another problem: teleop-design design PROBLEM.toml",
    ]


def design_report(dp: DesignProblem, result: Any) -> dict[str, Any]:
    """The design as a JSON-ready dictionary.

    Keys: ``title``, ``source``, ``default_problem`` (and ``defaults``, the lines describing
    it), ``gains`` (``null`` without a recommendation), ``sample_period`` (s) and
    ``sample_rate`` (Hz) the digital controller runs the design at (the recommended point's
    where the sample period is designed; ``null`` for a continuous law), ``intersystem_stiffness`` (N/m),
    ``drag`` (N·s/m), ``mass`` (kg), ``free_stiffness`` (N/m), ``force_reflection_ratio``,
    ``verified`` (true only when every constraint held in the independent check and both
    simulations stayed bounded and settled), ``issues``, ``recommendation`` (``status``,
    ``message``, ``index``, ``max_drag``, ``smallest_drag``, ``rejected``: the points that
    failed verification before it, each ``{index, issues}``), ``constraints`` (as in
    :func:`pareto_report`), ``margins``, ``contact_range``, ``roots`` (``[real, imag]``,
    rad/s), ``simulations`` (``slew``, ``wall``), ``front`` (:func:`pareto_report`) and
    ``units``.
    """
    rec, v = result.recommendation, result.verification
    Ts = None if v is None else _design_period(dp, result)
    out: dict[str, Any] = {
        "title": dp.problem.title,
        "source": dp.problem.source,
        "default_problem": dp.default,
    }
    if dp.default:
        out["defaults"] = _default_note(dp)
    out.update({
        "gains": None if v is None else _gains_json(v.gains),
        "sample_period": Ts,
        "sample_rate": None if Ts is None else 1.0 / Ts,
        "intersystem_stiffness": None if v is None else json_ready(float(v.intersystem_stiffness)),
        "drag": None if v is None else json_ready(float(v.drag)),
        "mass": None if v is None else json_ready(float(v.mass)),
        "free_stiffness": None if v is None else json_ready(float(v.free_stiffness)),
        "force_reflection_ratio": None if v is None or v.force_reflection_ratio is None
        else json_ready(float(v.force_reflection_ratio)),
        "verified": bool(result.verified),
        "issues": [] if v is None else list(v.issues),
        "recommendation": json_ready({
            "status": rec.status.value, "message": rec.message, "index": rec.index,
            "max_drag": rec.max_drag, "smallest_drag": rec.smallest_drag,
            "knee_prominence": rec.knee_prominence, "knee": rec.knee,
            "rejected": [{"index": i, "issues": list(why)} for i, why in rec.rejected],
        }),
    })
    if v is not None:
        m = v.margins
        cr = v.contact
        out["constraints"] = {c.name: constraint_json(c) for c in v.evaluation.constraints}
        out["margins"] = None if m is None else margins_json(m)
        out["contact_range"] = json_ready({
            "vary": cr.vary, "stable_intervals": [list(iv) for iv in cr.stable_intervals],
            "critical_Ke": bound(math.inf if cr.critical_Ke is None else cr.critical_Ke,
                                 cr.searched_to),
            "searched_to": cr.searched_to,
        })
        out["roots"] = pairs(v.roots)
        out["spectral_abscissa"] = float(v.spectral_abscissa)
        out["simulations"] = json_ready({"slew": _slew_json(v.slew), "wall": _wall_json(v.wall)})
    out["front"] = pareto_report(dp.problem, dp.spec, result.front)
    out["units"] = {
        "gains": {k: dp.spec.scenarios[0].system.gain_unit(k)
                  for k in dp.spec.scenarios[0].system.gain_names},
        "intersystem_stiffness": "N/m", "drag": "N·s/m", "mass": "kg", "free_stiffness": "N/m",
        "sample_period": "s", "sample_rate": "Hz", "force_reflection_ratio": "1", "roots": "rad/s", "spectral_abscissa": "rad/s",
        "margins": MARGIN_UNITS, "contact_range": "N/m",
        "recommendation": {"max_drag": "N·s/m", "smallest_drag": "N·s/m", "knee_prominence": "1"},
        "simulations": {
            "slew": {"speed": "m/s", "ramp": "s", "cruise": "s", "hold": "s",
                     "hand_stiffness": "N/m", "hand_damping": "N·s/m", "peak_force": "N",
                     "cruise_speed": "m/s", "cruise_force": "N", "spring_force": "N",
                     "drag_measured": "N·s/m", "drag_predicted": "N·s/m", "drag_error": "1",
                     "tracking_error": "m"},
            "wall": {"gap": "m", "stiffness": "N/m", "damping": "N·s/m", "forces": "N",
                     "hold": "s", "contact_time": "s", "strike_speed": "m/s", "peak_force": "N",
                     "settling_time": "s", "steady_wall_force": "N", "ratios": "1"},
        },
    }
    return out


def _design_period(dp: DesignProblem, result: Any) -> float | None:
    """The sample period the recommended design runs at, s (``None``: a continuous law)."""
    if result.sample_period is not None:
        return float(result.sample_period)
    c = dp.problem.system.controller
    return None if c is None else float(c.Ts)


def _slew_json(s: Any) -> dict[str, Any] | None:
    if s is None:
        return None
    st = s.settings
    return {
        "speed": st.speed, "ramp": st.ramp, "cruise": st.cruise, "hold": st.hold,
        "hand_stiffness": st.hand_stiffness, "hand_damping": st.hand_damping,
        "peak_force": s.peak_force, "cruise_speed": s.cruise_speed, "cruise_force": s.cruise_force,
        "spring_force": s.spring_force, "drag_measured": s.drag_measured,
        "drag_predicted": s.drag_predicted, "drag_error": s.drag_error,
        "peak_tracking_error": s.peak_tracking_error,
        "cruise_tracking_error": s.cruise_tracking_error,
        "final_tracking_error": s.final_tracking_error,
        "bounded": s.bounded, "settled": s.settled,
    }


def _wall_json(w: Any) -> dict[str, Any] | None:
    if w is None:
        return None
    st = w.settings
    return {
        "gap": st.gap, "stiffness": st.stiffness, "damping": st.damping,
        "forces": list(st.forces), "hold": st.hold, "contact": w.contact,
        "contact_time": w.contact_time, "strike_speed": w.strike_speed,
        "peak_force": w.peak_force, "bounces": w.bounces, "settling_time": w.settling_time,
        "steady_wall_force": list(w.steady_wall_force), "steady_ratio": w.steady_ratio,
        "incremental_ratio": w.incremental_ratio, "predicted_ratio": w.predicted_ratio,
        "ratio_error": w.ratio_error, "in_contact_range": w.in_contact_range,
        "bounded": w.bounded, "settled": w.settled, "pressed": list(w.pressed),
    }



_STAGES = {  # design()'s stages, as the progress lines say them
    "refine": "refining the front near the knee ...",
    "verify": "verifying the recommendation (exact roots, margins, simulations) ...",
    "nearest": "the first choice failed its verification: verifying its neighbours ...",
}


def run_design(args: argparse.Namespace, out: TextIO) -> int:
    """``teleop-design design``: :func:`teleop_design.synthesis.api.design`, reported."""
    from ..synthesis.api import design
    from ..synthesis.figures import report_data
    from ..synthesis.report import REPORT_NAME, format_design, report_files, write_design_report

    dp = load_design(args.problem)
    src = dp.problem.source
    max_drag = positive_number(args.max_drag, src, "--max-drag", "N·s/m")
    method, points, workers = design_options(dp, args)
    workers = cli_workers(args, workers)
    report_dir = Path(args.report) if args.report is not None else None
    if report_dir is not None:
        refuse_foreign(report_dir, report_files(dp.spec), "--report")
    bar = progress_bar(args, f"design ({method})")

    def stage(name: str) -> None:
        if bar is not None and name in _STAGES:
            bar.stage(_STAGES[name])

    try:
        result = design(dp.spec, method=method, points=points, max_drag=max_drag, progress=bar,
                        workers=workers, on_stage=stage)
    except RequestError as exc:
        raise blame(dp.problem, exc, "design") from None
    finally:
        if bar is not None:
            bar.close()
    front, rec = result.front, result.recommendation
    note = _default_note(dp)
    report = design_report(dp, result)
    if report_dir is not None:
        data = report_data(result, result.verified_spec or dp.spec)
        written = write_outputs(
            report_dir,
            lambda where: write_design_report(result, dp.spec, where, title=dp.problem.title,
                                              source=src, note=note, data=data),
            key="--report",
        )
        report["report"] = [str(p) for p in written]
    if args.json:
        print_json(report, out)
    else:
        text = format_design(result, dp.spec, title=dp.problem.title, source=src, note=note)
        if report_dir is not None:
            text += f"\nreport written: {report_dir / REPORT_NAME} ({len(report['report'])} files)"
        out.write(text + "\n")
    if front.status.value != "ok":
        _front_failure(dp, front, args)
    if rec.point is None:
        raise ProblemFileError(src, "--max-drag", rec.message)
    return 0 if result.verified else 1
