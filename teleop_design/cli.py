"""The ``teleop-design`` command: parse the command line, call the library, print the result.

Subcommands::

    teleop-design analyze PROBLEM.toml [--json]
    teleop-design locus PROBLEM.toml [--vary NAME] [--from A] [--to B] [--plot FILE] [--json]
    teleop-design impedance PROBLEM.toml [--plot FILE] [--json]
    teleop-design pareto PROBLEM.toml [--method M] [--points N] [--json] [--csv FILE] [--plot FILE]
    teleop-design design [PROBLEM.toml] [--max-drag B] [--method M] [--points N] [--json]
                         [--report DIR]
    teleop-design reproduce [--out DIR]

The numbers come from the library (:func:`~teleop_design.analysis.poles.spectrum`,
:func:`~teleop_design.analysis.path.path_along`, :func:`~teleop_design.analysis.locus.root_locus`,
``teleop_design.report.write_reproduction``); this module only parses, checks the request,
formats and prints. The reports are built by pure functions (:func:`analyze_report`,
:func:`locus_report`) returning JSON-ready dictionaries, so a new section is one more key.

Exit status: 0 on success, 2 for bad input (a missing or malformed file, an unknown key, an
invalid value or one outside its range, an impossible request), reported as one line on
stderr::

    teleop-design: error: FILE: KEY: message

where KEY is the problem-file key at fault (``params.slave.Km``, ``gains.master.Kp``,
``channel.T``) also when the analysis finds the fault. A design request that cannot be met
is bad input too: an infeasible problem or a failed method (``pareto``, ``design``; the
message names the binding constraint) and a ``--max-drag`` below every drag on the front exit
with status 2, after printing what was found (the JSON object under ``--json``). ``design``
exits with status 1 when it recommends gains that fail the independent verification (the
output lists why). 130 when interrupted (Ctrl-C, at any moment: ``teleop-design:
interrupted``). Any other exception is a bug: one line ``teleop-design: internal error: TYPE:
message`` and status 3; ``--debug`` shows its traceback. Warnings of the numerical libraries
(numpy, scipy, CasADi) are captured and not printed (``--debug`` prints them).

Output files (``--plot``, ``--csv``, ``--out``, ``--report``): an existing file is
overwritten only if teleop-design wrote it, as listed in the file :data:`MANIFEST` of its
directory, and never if it is the problem file read or a symbolic link; every name is checked
before anything is computed.
"""

from __future__ import annotations

try:  # the imports take most of a second (numpy, scipy): Ctrl-C then is an interruption
    import argparse
    import contextlib
    import errno
    import io
    import json
    import math
    import os
    import shutil
    import sys
    import tempfile
    import textwrap
    import traceback
    import warnings
    from collections.abc import Callable, Iterator, Mapping, Sequence
    from contextvars import ContextVar
    from dataclasses import dataclass, replace
    from pathlib import Path
    from typing import Any, NoReturn, TextIO

    import numpy as np

    from . import __version__
    from ._threads import single_blas_thread
    from .analysis.criteria import criteria
    from .analysis.locus import RootLocus, root_locus
    from .analysis.margins import margins
    from .analysis.path import Path as LocusPath
    from .analysis.path import path_along
    from .analysis.poles import damping, spectrum
    from .errors import ProblemFileError, RequestError, TeleopError, is_interrupt
    from .models.channel import Channel
    from .models.system import GAIN_UNITS, Effector, System
    from .params import PARAM_INFO, PRESETS, Params
    from .problem_file import Problem, load_problem, locus_end_problem, vary_problem
    from .ranges import beyond_ranges, within_ranges
except (KeyboardInterrupt, ImportError) as _exc:  # ImportError: an interrupted module init
    from .errors import interrupted_while_loading, is_interrupt

    if is_interrupt(_exc):
        interrupted_while_loading()
    raise

__all__ = [
    "CommandLineError",
    "analyze_report",
    "build_parser",
    "locus_report",
    "main",
    "write_outputs",
]

PROG = "teleop-design"
PLOT_SUFFIXES: tuple[str, ...] = (".png", ".pdf", ".svg")
"""File types ``locus --plot`` writes."""
MANIFEST = ".teleop-design-outputs"
"""File in a ``reproduce --out`` directory listing the files teleop-design wrote there."""

_EPILOG = """\
examples:
  teleop-design analyze problems/fig4a.toml
  teleop-design analyze problems/fig4a.toml --json
  teleop-design locus problems/fig4a.toml --vary Kp --to inf
  teleop-design locus problems/fig7a.toml --vary master.Kp --from 0 --to 5e4 --plot locus.png
  teleop-design locus problems/fig7a.toml --vary slave.Ke --json
  teleop-design pareto problems/design_default.toml --method grid --points 9 --plot front.png
  teleop-design design
  teleop-design design problems/design_default.toml --max-drag 120 --report design-out
  teleop-design reproduce --out reproduce-out

Units are SI: gains Kp in V/m, Kf in V/N, Kd in V·s/m; poles in rad/s.
Bad input, an infeasible design problem or an unreachable --max-drag exits with status 2 and
one line on stderr: FILE: KEY: message. design exits with 1 when its gains fail verification.
"""


class CommandLineError(TeleopError, ValueError):
    """A request that cannot be met, with the file (or directory) and key it concerns.

    Parameters
    ----------
    where
        The problem file, output file or directory concerned.
    key
        The option or problem-file key at fault (``"--vary"``, ``"locus.vary"``), or ``None``.
    message
        What is wrong.
    """

    def __init__(self, where: str, key: str | None, message: str) -> None:
        self.where = where
        self.message = message
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}", key=key)


class _UsageError(Exception):
    """An argparse error, turned into one line by :func:`main`."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _UsageError(f"{message} (see '{self.prog} --help')")


# --------------------------------------------------------------------------- reports


def _finite_or_none(x: float) -> float | None:
    """``x`` as a float, ``None`` for ±inf (JSON has no infinity)."""
    x = float(x)
    return None if math.isinf(x) else x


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


def _gain_unit(name: str) -> str:
    return GAIN_UNITS[name.rpartition(".")[2]]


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
    CommandLineError
        The loop's algebraic part is singular at these gains, or an analysis cannot be posed.
    """
    loop = problem.system.closed_loop(problem.gains)
    try:
        if loop.has_delay:
            from .analysis.delay import delay_spectrum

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
        raise _blame(problem, exc, "gains") from None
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
        "metrics": _json_ready(metrics),
        "margins": None if marg is None else _json_ready(marg),
        "units": {
            "gains": {k: _gain_unit(k) for k in loop.gains},
            "poles": "rad/s",
            "natural_frequency": "rad/s",
            "damping": "1",
            "spectral_abscissa": "rad/s",
            "metrics": METRIC_UNITS,
            "margins": MARGIN_UNITS,
            "params": {k: unit for k, (unit, _) in PARAM_INFO.items()},
        },
    }


METRIC_UNITS = {
    "intersystem_stiffness": "N/m",
    "free_space": {"stiffness": "N/m", "drag": "N·s/m", "mass": "kg"},
    "force_reflection_ratio": "1",
    "force_bandwidth": "rad/s",
    "critical_Ke": "N/m",
}
"""Units of the ``"metrics"`` object of ``analyze --json``."""
MARGIN_UNITS = {
    "spectral_abscissa": "rad/s",
    "min_damping": "1",
    "gain_margins": "1",
    "common_gain_margin": "1",
    "delay_margin": "s",
}
"""Units of the ``"margins"`` object of ``analyze --json``."""


def _json_ready(value: Any) -> Any:
    """Infinite and NaN floats become ``None`` (JSON has neither): "no limit found"."""
    if isinstance(value, Mapping):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def locus_report(problem: Problem, locus: RootLocus) -> dict[str, Any]:
    """The root locus of ``problem`` as a JSON-ready dictionary.

    Keys: ``title``, ``source``, ``vary``, ``unit``, ``range`` (``[low, high]`` actually
    covered, ``null`` for an infinite end), ``fixed_gains``, ``crossings`` (each with
    ``gain`` in ``unit``, ``omega`` in rad/s, ``null`` for a pole through infinity,
    ``direction`` ``"unstable"`` or ``"stable"`` as the value increases through ``gain``, and
    ``method``), ``stable_intervals`` (closed-open ``[low, high]``, ``null`` for an unbounded
    end), ``n_points`` (values at which the poles were computed), ``start_poles`` and
    ``zeros`` (``[real, imag]`` in rad/s; ``zeros`` is ``null`` where the path has none).
    """
    lim = locus.limits
    base = locus.vary.rpartition(".")[2]
    fixed = {
        k: float(v)
        for k, v in problem.system.closed_loop(problem.gains).gains.items()
        if not (k == locus.vary or (base in GAIN_UNITS and k.endswith("." + locus.vary)))
    }
    return {
        "title": problem.title,
        "source": problem.source,
        "vary": lim.vary,
        "unit": lim.unit,
        "range": [_finite_or_none(lim.low), _finite_or_none(lim.high)],
        "fixed_gains": fixed,
        "crossings": [
            {
                "gain": float(c.gain),
                "omega": _finite_or_none(c.omega),
                "direction": c.direction,
                "method": c.method,
            }
            for c in lim.crossings
        ],
        "stable_intervals": [[_finite_or_none(a), _finite_or_none(b)] for a, b in lim.stable_intervals],
        "n_points": int(locus.gains.size),
        "start_poles": [[float(p.real), float(p.imag)] for p in locus.start],
        "zeros": None if locus.zeros is None else [[float(z.real), float(z.imag)] for z in locus.zeros],
        "units": {
            "gain": lim.unit, "omega": "rad/s", "poles": "rad/s",
            "fixed_gains": {k: _gain_unit(k) for k in fixed},
        },
    }


# --------------------------------------------------------------------------- formatting


def _g(x: float | None, digits: int = 6) -> str:
    if x is None:
        return "inf"
    return f"{x:.{digits}g}"


def _hz(omega: float) -> str:
    return f"{omega / (2 * math.pi):.5g} Hz"


def _format_params(changed: Mapping[str, float]) -> str:
    return ", ".join(f"{k} = {_g(v)} {PARAM_INFO[k][0]}" for k, v in changed.items())


def format_analyze(report: Mapping[str, Any]) -> str:
    """The text form of :func:`analyze_report`."""
    sysd = report["system"]
    lines = [f"{report['title']}  ({report['source']})"]
    if sysd["kind"] == "effector":
        lines.append(f"system:      effector, order {sysd['order']}")
        changed = _format_params(sysd["params_changed"])
        lines.append(f"parameters:  Table 1 (paper preset){'; ' + changed if changed else ''}")
    else:
        lines.append(
            f"system:      teleoperator, master order {sysd['master_order']}, "
            f"slave order {sysd['slave_order']}"
        )
        for direction, label in (("to_slave", "master -> slave"), ("to_master", "slave -> master")):
            ch = sysd["channel"][direction]
            desc = ch["model"]
            if ch["model"] != "none":
                desc += f", T = {_g(ch['T'])} s"
                if "order" in ch:
                    desc += f", order {ch['order']}"
            lines.append(f"channel:     {label}: {desc}")
        for side in ("master", "slave"):
            changed = _format_params(sysd["params_changed"][side])
            lines.append(f"parameters:  {side}: Table 1 (paper preset){'; ' + changed if changed else ''}")
    units = report["units"]["gains"]
    lines.append(
        "gains:       " + ", ".join(f"{k} = {_g(v)} {units[k]}" for k, v in report["gains"].items())
    )
    states = ", ".join(f"{s['name']} [{s['unit']}]" for s in report["states"])
    lines.append(f"states:      {report['order']}: {states}")
    if report["algebraic"]:
        alg = ", ".join(f"{s['name']} [{s['unit']}]" for s in report["algebraic"])
        lines.append(f"algebraic:   {alg} (descriptor form)")
    if report.get("delay"):
        lines.append(f"rightmost characteristic roots of the delay system ({report['order']}):")
    else:
        lines.append(f"poles ({report['order']}):")
    lines.append(f"  {'real (rad/s)':>14}  {'imag (rad/s)':>14}  {'|s| (rad/s)':>12}  {'|s| (Hz)':>10}  {'damping':>8}")
    for (re, im), wn, z in zip(report["poles"], report["natural_frequency"], report["damping"]):
        lines.append(
            f"  {re:>14.6g}  {im:>14.6g}  {wn:>12.6g}  {wn / (2 * math.pi):>10.5g}  {z:>8.4f}"
        )
    lines.append(f"spectral abscissa: {_g(report['spectral_abscissa'])} rad/s")
    verdict = report.get("stability", "stable" if report["stable"] else "unstable")
    if verdict == "undecided":
        lines.append(f"stable:      undecided at this conditioning: {report['stability_reason']}")
    else:
        lines.append(f"stable:      {'yes' if verdict == 'stable' else 'no'}")
    m = report["metrics"]
    fs = m["free_space"]
    na = m.get("not_applicable", {})

    def crit(name: str, text: str) -> str:
        return f"not applicable: {na[name]}" if name in na else text

    lines.append("criteria:")
    lines.append("  intersystem stiffness  " + crit(
        "intersystem_stiffness", f"{_g(m['intersystem_stiffness'])} N/m"))
    lines.append("  free space             " + crit(
        "free_space",
        f"spring {_g(fs['stiffness'])} N/m, slew drag {_g(fs['drag'])} N·s/m, "
        f"apparent mass {_g(fs['mass'])} kg",
    ))
    if report["system"]["kind"] == "teleoperator":
        lines.append("  force reflection       " + crit(
            "force_reflection_ratio", f"{_g(m['force_reflection_ratio'])} (ratio at 0 Hz)"))
        bw = m["force_bandwidth"]
        lines.append("  force bandwidth        " + crit(
            "force_bandwidth", "none found" if bw is None else _g(bw) + " rad/s"))
    ke = m["critical_Ke"]
    lines.append("  critical Ke            " + crit(
        "critical_Ke", "none (no Ke destabilizes)" if ke is None else _g(ke) + " N/m"))
    mg = report["margins"]
    if mg is not None:
        lines.append("margins:")
        zeta = mg["min_damping"]
        lines.append(f"  smallest damping       {'no complex poles' if zeta is None else f'{zeta:.4f}'}")
        searched = " (searched to 4x with the exact delay)" if report.get("delay") else ""
        for k, v in mg["gain_margins"].items():
            lines.append(f"  gain margin {k:<10} {'none found' + searched if v is None else _g(v)}")
        cg = mg["common_gain_margin"]
        lines.append(f"  common gain margin     {'none found' if cg is None else _g(cg)}")
        dm = mg["delay_margin"]
        lines.append(f"  delay margin           {'none found' if dm is None else _g(dm) + ' s (extra, both ways)'}")
    return "\n".join(lines)


def format_locus(report: Mapping[str, Any]) -> str:
    """The text form of :func:`locus_report`."""
    unit = report["unit"]
    vary = report["vary"]
    low, high = report["range"]
    lines = [f"{report['title']}  ({report['source']})"]
    lo = "(-inf" if low is None else f"[{_g(low)}"
    hi = "inf)" if high is None else f"{_g(high)}]"
    lines.append(f"root locus of {vary} ({unit}) over {lo}, {hi} {unit}: {report['n_points']} values")
    units = report["units"]["fixed_gains"]
    if report["fixed_gains"]:
        lines.append(
            "fixed gains: "
            + ", ".join(f"{k} = {_g(v)} {units[k]}" for k, v in report["fixed_gains"].items())
        )
    if report["crossings"]:
        lines.append("imaginary-axis crossings:")
        for c in report["crossings"]:
            w = c["omega"]
            where = "omega = inf (a pole through infinity)" if w is None else (
                f"omega = {_g(w, 8)} rad/s ({_hz(w)})"
            )
            lines.append(
                f"  {vary} = {_g(c['gain'], 10)} {unit}  {where}  becomes {c['direction']}"
                f"  [{c['method']}]"
            )
    else:
        lines.append("imaginary-axis crossings: none in the range")
    if report["stable_intervals"]:
        lines.append(f"stable for {vary} in:")
        for a, b in report["stable_intervals"]:
            lo = "(-inf" if a is None else f"[{_g(a, 10)}"
            # closed at the end of the range, open at a crossing
            hi = "inf)" if b is None else f"{_g(b, 10)}{']' if b == high else ')'}"
            lines.append(f"  {lo}, {hi} {unit}")
    else:
        lines.append(f"stable for {vary} in: nowhere in the range")
    if report.get("plot"):
        lines.append(f"plot written: {report['plot']}")
    return "\n".join(lines)


def _print_json(report: Mapping[str, Any], out: TextIO) -> None:
    out.write(json.dumps(report, allow_nan=False, ensure_ascii=False) + "\n")


# --------------------------------------------------------------------------- requests


@dataclass(frozen=True)
class _LocusRequest:
    vary: str
    vary_key: str
    low: float
    low_key: str
    high: float
    high_key: str


def _number(text: str | None, source: str, key: str) -> float | None:
    if text is None:
        return None
    try:
        x = float(text)
    except ValueError:
        raise CommandLineError(source, key, f"must be a number (or 'inf'), got {text!r}") from None
    if math.isnan(x):
        raise CommandLineError(source, key, f"must be a number, got {text!r}")
    return x


def _locus_request(problem: Problem, args: argparse.Namespace) -> _LocusRequest:
    src = problem.source
    low = _number(args.low, src, "--from")
    high = _number(args.high, src, "--to")
    file = problem.locus
    if args.vary is None and file is None:
        raise CommandLineError(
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
            raise CommandLineError(src, key, bad)
    if not low < high:
        # blame what the command line set: --to if given, else --from, else the file
        key = "--to" if args.high is not None else low_key
        raise CommandLineError(src, key, f"the range needs from < to, got from = {low}, to = {high}")
    return _LocusRequest(vary, vary_key, low, low_key, high, high_key)


def _check_plot_path(text: str, args: argparse.Namespace | None = None, key: str = "--plot") -> Path:
    path = Path(text)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise CommandLineError(
            text, key,
            f"cannot write a {path.suffix or 'suffix-less'} file; use one of {', '.join(PLOT_SUFFIXES)}",
        )
    return _check_file_path(text, key, args)


def _inputs(args: argparse.Namespace | None) -> list[Path]:
    """The files the command reads (never overwritten)."""
    if args is None:
        return []
    problem = getattr(args, "problem", None)
    if problem is None and getattr(args, "command", None) == "design":
        return [default_design_path()]
    return [Path(problem)] if isinstance(problem, str) else []


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def _check_output(path: Path, key: str, inputs: Sequence[Path] = (), ours: set[str] | None = None) -> None:
    """Refuse to write ``path`` if that would overwrite an input or a file not teleop-design's.

    A file is teleop-design's when the :data:`MANIFEST` of its directory lists it (``ours``,
    read from there when ``None``); a symbolic link (dangling or not) never is.
    """
    for p in inputs:
        if _same_file(path, p):
            raise CommandLineError(
                str(path), key, "is the problem file this command reads; not overwriting it"
            )
    if not os.path.lexists(path):
        return
    if path.is_symlink():
        raise CommandLineError(
            str(path), key, f"exists and is a symbolic link; not replacing it (choose another {key})"
        )
    if path.is_dir():
        raise CommandLineError(str(path), key, "is a directory")
    if ours is None:
        ours = _read_manifest(path.parent, key)
    if path.name not in ours:
        raise CommandLineError(
            str(path), key,
            f"exists and was not written by teleop-design; not overwriting it (move it or "
            f"choose another {key})",
        )


def _check_file_path(text: str, key: str, args: argparse.Namespace | None = None) -> Path:
    path = Path(text)
    if not path.parent.is_dir():
        raise CommandLineError(text, key, f"directory {str(path.parent)!r} does not exist")
    if path.is_dir():
        raise CommandLineError(text, key, "is a directory")
    _check_output(path, key, _inputs(args))
    return path


def _record_output(path: Path) -> None:
    """List ``path`` in the :data:`MANIFEST` of its directory: teleop-design wrote it."""
    try:
        _write_manifest(path.parent, _read_manifest(path.parent) | {path.name})
    except (OSError, CommandLineError):  # the output is written; only its record is lost
        pass


def _path_for(problem: Problem, req: _LocusRequest) -> LocusPath:
    problem_with_vary = vary_problem(problem.system, req.vary)
    if problem_with_vary:
        raise CommandLineError(problem.source, req.vary_key, problem_with_vary)
    try:
        path = path_along(problem.system, problem.gains, req.vary)
    except RequestError as exc:
        raise _blame(problem, exc, req.vary_key) from None
    if path.lower >= 0 and req.low < 0:
        raise CommandLineError(
            problem.source, req.low_key,
            f"{req.vary} is a physical parameter ({path.unit}) and cannot be negative, "
            f"got from = {req.low}",
        )
    if req.high <= path.lower:
        raise CommandLineError(
            problem.source, req.high_key,
            f"must exceed the smallest value {req.vary} can take, {path.lower:g} {path.unit}",
        )
    return path


def _delay_locus(problem: Problem, req: _LocusRequest) -> RootLocus:
    """The locus under an exact delay: rightmost roots along a gain or an affine parameter."""
    from .analysis.delay import delay_locus
    from .analysis.path import parameter_loop

    problem_with_vary = vary_problem(problem.system, req.vary)
    if problem_with_vary:
        raise CommandLineError(problem.source, req.vary_key, problem_with_vary)
    if not math.isfinite(req.high) or not math.isfinite(req.low):
        raise CommandLineError(
            problem.source, req.high_key,
            "with an exact delay the crossings go on without bound as the value grows: "
            "give a finite range (--from, --to)",
        )
    side, _, base = req.vary.rpartition(".")
    loop = problem.system.closed_loop(problem.gains)
    try:
        if base in GAIN_UNITS:
            names: str | list[str] = req.vary
            if not side and not isinstance(problem.system, Effector):
                names = [f"master.{base}", f"slave.{base}"]
        else:
            if req.low < 0:
                raise CommandLineError(
                    problem.source, req.low_key, f"{req.vary} is a physical parameter and cannot be negative"
                )
            loop = parameter_loop(problem.system, problem.gains, req.vary)
            names = req.vary
        d = delay_locus(loop, names, req.low, req.high)
    except RequestError as exc:
        raise _blame(problem, exc, req.vary_key) from None
    unit = GAIN_UNITS.get(base) or PARAM_INFO[base][0]
    limits = d.limits if d.limits.unit else replace(d.limits, unit=unit)
    return RootLocus(req.vary, unit, d.gains, d.roots, d.roots[0].copy(), None, limits)


def _save_plot(locus: RootLocus, path: Path, title: str) -> None:
    from .plots.locus import save_locus_plot  # matplotlib only when a plot is asked for

    try:
        save_locus_plot(locus, path, title=title)
        _record_output(path)
    except OSError as exc:
        raise CommandLineError(
            str(path), "--plot", f"cannot be written ({exc.strerror or exc})"
        ) from None


# --------------------------------------------------------------------------- outputs


def _read_manifest(out_dir: Path, key: str = "--out") -> set[str]:
    path = out_dir / MANIFEST
    if not os.path.lexists(path):
        return set()
    try:
        if path.is_symlink() or not path.is_file():
            raise OSError(0, "not a regular file")
        with path.open("rb") as fh:
            data = fh.read(1 << 20)
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not UTF-8 text"
        raise CommandLineError(
            str(path), key, f"cannot be read ({why}); it lists the files teleop-design wrote here"
        ) from None
    return {line for line in text.splitlines() if line and not line.startswith("#")}


def _write_manifest(out_dir: Path, names: set[str]) -> None:
    """Write the :data:`MANIFEST` atomically (a symbolic link there is replaced, not followed)."""
    fd, tmp = tempfile.mkstemp(prefix=".teleop-design-", dir=out_dir)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write("# files written here by teleop-design (overwritten on its next run here)\n")
            fh.write("".join(f"{name}\n" for name in sorted(names)))
        os.replace(tmp, out_dir / MANIFEST)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _check_out_dir(out_dir: Path, key: str = "--out") -> None:
    if os.path.lexists(out_dir) and not out_dir.is_dir():
        what = "a dangling symbolic link" if out_dir.is_symlink() else "not a directory"
        raise CommandLineError(str(out_dir), key, f"exists and is {what}")


def write_outputs(
    out_dir: Path, writer: Callable[[Path], Sequence[Path]], *, key: str = "--out"
) -> list[Path]:
    """Run ``writer`` on a fresh directory and move what it wrote into ``out_dir``.

    ``out_dir`` is created if needed. Files there that teleop-design did not write (those
    not listed in its :data:`MANIFEST`) are never deleted or overwritten: if ``writer``
    produces a file of the same name the move is refused and nothing is changed. Files that
    an earlier run wrote are overwritten. Nothing else in ``out_dir`` is touched.

    Parameters
    ----------
    out_dir
        Where the outputs go.
    writer
        Writes its files into the directory it is given and returns their paths.
    key
        The option named in error messages (``"--out"``, ``"--report"``).

    Returns
    -------
    list of Path
        The files now in ``out_dir``, in the order ``writer`` returned them.

    Raises
    ------
    CommandLineError
        ``out_dir`` is not a directory, cannot be created, or holds a file of the same name
        as an output that teleop-design did not write.
    """
    _check_out_dir(out_dir, key)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".teleop-design-", dir=out_dir))
    except OSError as exc:
        raise CommandLineError(str(out_dir), key, f"cannot be written ({exc.strerror})") from None
    try:
        written = [Path(p).resolve().relative_to(stage.resolve()) for p in writer(stage)]
        ours = _read_manifest(out_dir, key)
        for rel in written:
            listed = {(out_dir / rel).name} if rel.as_posix() in ours else set()
            _check_output(out_dir / rel, key, ours=listed)
        for rel in written:
            (out_dir / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / rel, out_dir / rel)
        _write_manifest(out_dir, ours | {rel.as_posix() for rel in written})
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return [out_dir / rel for rel in written]


# --------------------------------------------------------------------------- commands


def _cmd_analyze(args: argparse.Namespace, out: TextIO) -> int:
    problem = _load(args.problem)
    report = analyze_report(problem)
    if args.json:
        _print_json(report, out)
    else:
        out.write(format_analyze(report) + "\n")
    return 0


def _cmd_locus(args: argparse.Namespace, out: TextIO) -> int:
    plot = _check_plot_path(args.plot, args) if args.plot is not None else None
    problem = _load(args.problem)
    req = _locus_request(problem, args)
    if problem.system.closed_loop(problem.gains).has_delay:
        locus = _delay_locus(problem, req)
    else:
        path = _path_for(problem, req)
        try:
            locus = root_locus(path, req.low, req.high)
        except RequestError as exc:
            raise _blame(problem, exc, req.vary_key) from None
    report = locus_report(problem, locus)
    if plot is not None:
        _save_plot(locus, plot, f"{problem.title}: root locus of {locus.vary}")
        report["plot"] = str(plot)
    if args.json:
        _print_json(report, out)
    else:
        out.write(format_locus(report) + "\n")
    return 0


def impedance_report(problem: Problem, omega: Sequence[float] | None = None) -> tuple[dict[str, Any], Any]:
    """The free-space impedance and hybrid parameters of ``problem`` (JSON-ready) and the
    :class:`~teleop_design.analysis.twoport.HybridResponse` they came from.

    Keys: ``omega`` (rad/s), ``Z`` (N/m), ``h11`` (N·s/m), ``h12`` (1), ``h21`` (1), ``h22``
    (m/(N·s)), each a list of ``[real, imag]``; ``ideal`` (the ideal values: h11 = h22 = 0,
    h12 = 1, h21 = −1); ``llewellyn`` (``holds``, ``worst_omega`` rad/s, ``worst_value``).
    """
    from .analysis.twoport import hybrid_response, llewellyn

    if isinstance(problem.system, Effector):
        raise CommandLineError(problem.source, "system.kind", "the two-port needs a teleoperator")
    try:
        resp = hybrid_response(problem.system, problem.gains, omega)
        ll = llewellyn(problem.system, problem.gains)
    except RequestError as exc:
        raise _blame(problem, exc, "gains") from None

    def pairs(x: np.ndarray) -> list[list[float]]:
        return [[float(v.real), float(v.imag)] for v in x]

    report = {
        "title": problem.title,
        "source": problem.source,
        "omega": [float(w) for w in resp.omega],
        "Z": pairs(resp.Z), "h11": pairs(resp.h11), "h12": pairs(resp.h12),
        "h21": pairs(resp.h21), "h22": pairs(resp.h22),
        "ideal": {"h11": 0.0, "h12": 1.0, "h21": -1.0, "h22": 0.0},
        "llewellyn": _json_ready({
            "holds": bool(ll.holds),
            "worst_omega": float(ll.worst_omega),
            "worst_value": float(ll.worst_value),
        }),
        "units": {"omega": "rad/s", "Z": "N/m", "h11": "N·s/m", "h12": "1", "h21": "1",
                  "h22": "m/(N·s)"},
    }
    return report, resp


def format_impedance(report: Mapping[str, Any]) -> str:
    """The text form of :func:`impedance_report`: one row a decade."""
    lines = [f"{report['title']}  ({report['source']})"]
    lines.append(
        f"  {'omega (rad/s)':>13}  {'|Z| (N/m)':>11}  {'|h11| (N·s/m)':>13}  {'|h12|':>8}  "
        f"{'|h21|':>8}  {'|h22| (m/(N·s))':>15}"
    )
    omega = np.asarray(report["omega"])
    decades = np.unique(np.clip(np.searchsorted(omega, 10.0 ** np.arange(-3, 7)), 0, omega.size - 1))
    for i in decades:
        mag = {k: abs(complex(*report[k][i])) for k in ("Z", "h11", "h12", "h21", "h22")}
        lines.append(
            f"  {omega[i]:>13.4g}  {mag['Z']:>11.4g}  {mag['h11']:>13.4g}  {mag['h12']:>8.4g}  "
            f"{mag['h21']:>8.4g}  {mag['h22']:>15.4g}"
        )
    ll = report["llewellyn"]
    verdict = "holds" if ll["holds"] else "fails"
    lines.append(
        f"Llewellyn absolute stability: {verdict} (smallest eta {_g(ll['worst_value'])} at "
        f"{_g(ll['worst_omega'])} rad/s; needs >= 1)"
    )
    if report.get("plot"):
        lines.append(f"plot written: {report['plot']}")
    return "\n".join(lines)


def _cmd_impedance(args: argparse.Namespace, out: TextIO) -> int:
    plot = _check_plot_path(args.plot, args) if args.plot is not None else None
    problem = _load(args.problem)
    report, resp = impedance_report(problem)
    if plot is not None:
        from .plots.bode import plot_impedance

        fig = plot_impedance(resp)
        fig.suptitle(f"{problem.title}: free-space impedance and hybrid parameters")
        try:
            fig.savefig(plot)
            _record_output(plot)
        except OSError as exc:
            raise CommandLineError(str(plot), "--plot", f"cannot be written ({exc.strerror or exc})") from None
        report["plot"] = str(plot)
    if args.json:
        _print_json(report, out)
    else:
        out.write(format_impedance(report) + "\n")
    return 0


def _cmd_reproduce(args: argparse.Namespace, out: TextIO) -> int:
    out_dir = Path(args.out)
    _check_out_dir(out_dir)  # before the (slow) import of the report machinery
    from .report import reproduction_files, write_reproduction

    _refuse_foreign(out_dir, reproduction_files(), "--out")  # before computing (~20 s)

    written = write_outputs(out_dir, write_reproduction)
    for p in written:
        out.write(f"{p}\n")
    out.write(f"{len(written)} files written to {args.out}\n")
    return 0


# --------------------------------------------------------------------------- design commands


DEFAULT_DESIGN = "design_default.toml"
"""The problem ``teleop-design design`` designs without a file (in ``teleop_design/problems``)."""
OBJECTIVE_JSON_UNITS = {
    "intersystem_stiffness": "N/m", "drag": "N·s/m", "mass": "kg", "force_bandwidth": "rad/s",
}


def default_design_path() -> Path:
    """The packaged default design problem (the paper's teleoperator under 2 ms of delay)."""
    return Path(__file__).resolve().parent / "problems" / DEFAULT_DESIGN


@dataclass(frozen=True)
class _DesignProblem:
    problem: Problem
    spec: Any  # DesignSpec
    default: bool


def _load_design(path: str | None) -> _DesignProblem:
    from .design.spec import parse_design

    default = path is None
    problem = _load(default_design_path() if default else path)  # type: ignore[arg-type]
    if problem.design is None:
        raise CommandLineError(
            problem.source, "design",
            "the file has no [design] table (variables, constraints, ...); see "
            f"{default_design_path()} for one",
        )
    spec = parse_design(problem.design, problem.system, problem.gains, problem.source)
    return _DesignProblem(problem, spec, default)


def _design_options(dp: _DesignProblem, args: argparse.Namespace) -> tuple[str, int]:
    src = dp.problem.source
    method = dp.spec.method if args.method is None else args.method
    points = dp.spec.points if args.points is None else args.points
    if not 2 <= points <= 500:
        raise CommandLineError(src, "--points", f"must be from 2 to 500 (a front has two ends), "
                                                f"got {points}")
    return method, points


_OPTION_RANGES = {"--max-drag": "max_drag"}
"""Options that set a ``[design]`` quantity: their range is that entry's (ranges.py)."""


def _positive_number(text: str | None, source: str, key: str, unit: str) -> float | None:
    from .ranges import DESIGN_RANGES

    x = _number(text, source, key)
    if x is not None and not (math.isfinite(x) and x > 0):
        raise CommandLineError(source, key, f"must be a positive number ({unit}), got {text!r}")
    rng = DESIGN_RANGES.get(_OPTION_RANGES.get(key, ""))
    if x is not None and rng is not None and x not in rng:
        raise CommandLineError(source, key, f"is outside its range ({rng.describe()}), got {text}")
    return x


class _ProgressBar:
    """A one-line progress bar on a terminal stream, called as ``bar(fraction)`` (0 to 1),
    the :data:`teleop_design.design.base.Progress` protocol of every design method."""

    def __init__(self, stream: TextIO, label: str, width: int = 30) -> None:
        import time

        self.stream, self.label, self.width = stream, label, width
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, fraction: float) -> None:
        import time

        frac = min(max(float(fraction), 0.0), 1.0)
        n = int(round(frac * self.width))
        secs = time.perf_counter() - self.start
        self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (self.width - n)}] "
                          f"{100 * frac:3.0f}%  {secs:5.1f} s")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def _progress(args: argparse.Namespace, label: str) -> _ProgressBar | None:
    """A progress bar on stderr, or ``None`` under ``--json`` or when stderr is not a terminal."""
    err = getattr(args, "stderr", None) or sys.stderr  # the terminal, not the capture of main()
    if args.json or not (hasattr(err, "isatty") and err.isatty()):
        return None
    return _ProgressBar(err, label)


def _constraint_json(c: Any) -> dict[str, Any]:
    return _json_ready({
        "value": float(c.value), "limit": float(c.limit), "sense": c.sense,
        "satisfied": bool(c.satisfied), "active": bool(c.active), "unit": c.unit,
        "scenario": c.scenario,
    })


def _gains_json(gains: Mapping[str, float]) -> dict[str, float]:
    return {k: float(v) for k, v in gains.items()}


def pareto_report(problem: Problem, spec: Any, front: Any) -> dict[str, Any]:
    """The Pareto front as a JSON-ready dictionary.

    Keys: ``title``, ``source``, ``method``, ``status`` (``ok``, ``infeasible``, ``failed``),
    ``message``, ``objectives``, ``points`` (each: ``gains`` keyed like ``"master.Kp"``,
    ``intersystem_stiffness`` N/m, ``drag`` N·s/m, ``objectives``, ``constraints``: name ->
    ``{value, limit, sense, satisfied, active, unit, scenario}``, ``active``), ``hypervolume``
    (product of the objectives' units) against ``reference``, ``evaluations`` (model
    evaluations), ``seconds`` and ``units``. Unbounded values (no limit found) are ``null``.
    """
    from .design.evaluate import objectives

    nominal = spec.scenarios[0].system
    points = []
    for p in front.points:
        obj = dict(p.objectives)
        missing = tuple(n for n in ("intersystem_stiffness", "drag") if n not in obj)
        if missing:
            obj.update(objectives(nominal, p.gains, missing))
        points.append(_json_ready({
            "gains": _gains_json(p.gains),
            "intersystem_stiffness": float(obj["intersystem_stiffness"]),
            "drag": float(obj["drag"]),
            "objectives": {k: float(v) for k, v in p.objectives.items()},
            "constraints": {c.name: _constraint_json(c) for c in p.constraints},
            "active": list(p.active),
        }))
    o1, o2 = front.objectives
    return {
        "title": problem.title,
        "source": problem.source,
        "method": front.method,
        "status": front.status.value,
        "message": front.message,
        "objectives": list(front.objectives),
        "points": points,
        "hypervolume": _json_ready(float(front.hypervolume)),
        "reference": _json_ready([float(x) for x in front.reference]),
        "evaluations": int(front.evaluations),
        "seconds": float(front.seconds),
        "units": {
            "gains": {k: _gain_unit(k) for k in spec.scenarios[0].system.gain_names},
            "intersystem_stiffness": "N/m",
            "drag": "N·s/m",
            "objectives": {o: OBJECTIVE_JSON_UNITS[o] for o in front.objectives},
            "hypervolume": f"({OBJECTIVE_JSON_UNITS[o1]})·({OBJECTIVE_JSON_UNITS[o2]})",
            "reference": [OBJECTIVE_JSON_UNITS[o1], OBJECTIVE_JSON_UNITS[o2]],
            "seconds": "s",
        },
    }


def format_pareto(report: Mapping[str, Any]) -> str:
    """The text form of :func:`pareto_report`: one row per front point."""
    lines = [f"{report['title']}  ({report['source']})"]
    u = report["units"]
    lines.append(
        f"front: method {report['method']}, status {report['status']}, "
        f"{len(report['points'])} points, {report['evaluations']} model evaluations, "
        f"{report['seconds']:.3g} s, hypervolume {_g(report['hypervolume'])} {u['hypervolume']}"
    )
    if report["message"]:
        lines.append(f"  {report['message']}")
    if report["points"]:
        names = list(report["points"][0]["gains"])
        head = [f"{n} ({_gain_unit(n)})" for n in names] + ["k_is (N/m)", "drag (N·s/m)", "active"]
        lines.append("  " + "  ".join(f"{h:>16}" for h in head))
        for p in report["points"]:
            cells = [f"{_g(p['gains'][n], 6):>16}" for n in names]
            cells += [f"{_g(p['intersystem_stiffness'], 6):>16}", f"{_g(p['drag'], 6):>16}"]
            cells.append(f"{', '.join(p['active']) or '-':>16}")
            lines.append("  " + "  ".join(cells))
    for key in ("csv", "plot"):
        if report.get(key):
            lines.append(f"{key} written: {report[key]}")
    return "\n".join(lines)


def _write_csv(report: Mapping[str, Any], path: Path) -> None:
    import csv

    pts = report["points"]
    gains = list(pts[0]["gains"]) if pts else []
    cons = list(pts[0]["constraints"]) if pts else []
    units = {c: pts[0]["constraints"][c]["unit"] for c in cons} if pts else {}
    header = [f"{g} ({_gain_unit(g)})" for g in gains]
    header += ["intersystem_stiffness (N/m)", "drag (N·s/m)"]
    header += [f"{c} ({units[c]})" if units[c] else c for c in cons]
    header += ["active"]
    try:
        with path.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for p in pts:
                row = [repr(p["gains"][g]) for g in gains]
                row += [repr(p["intersystem_stiffness"]), repr(p["drag"])]
                row += ["inf" if p["constraints"][c]["value"] is None else repr(p["constraints"][c]["value"])
                        for c in cons]
                row.append(";".join(p["active"]))
                w.writerow(row)
        _record_output(path)
    except OSError as exc:
        raise CommandLineError(str(path), "--csv", f"cannot be written ({exc.strerror or exc})") from None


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


EXIT_METHOD_FAILED = 4
"""Exit status of ``pareto`` and ``design`` when the design method failed (front status
``failed``): the problem may have feasible designs that another method finds. 2 is kept for
bad input and for requests that cannot be met (an infeasible problem)."""


class MethodFailedError(CommandLineError):
    """The design method failed (front status ``failed``): exit :data:`EXIT_METHOD_FAILED`."""

    exit_status = EXIT_METHOD_FAILED


def _front_failure(dp: _DesignProblem, front: Any, args: argparse.Namespace) -> NoReturn:
    """Raise the error of a front that is not OK: a :class:`CommandLineError` (exit 2) for an
    infeasible problem (the request cannot be met), naming the binding constraint, or a
    :class:`MethodFailedError` (exit :data:`EXIT_METHOD_FAILED`) when the method failed."""
    if front.status.value == "infeasible":
        raise CommandLineError(dp.problem.source, _binding_key(dp.spec, front),
                               f"infeasible: {front.message or 'no design meets every constraint'}")
    msg = front.message or f"the {front.method} method failed"
    if "method failed" not in msg:
        msg = f"the {front.method} method failed: {msg}"
    key = "--method" if getattr(args, "method", None) else "design.method"
    raise MethodFailedError(dp.problem.source, key, msg)


def _cmd_pareto(args: argparse.Namespace, out: TextIO) -> int:
    from .design.front import pareto_front

    plot = _check_plot_path(args.plot, args) if args.plot is not None else None
    csv_path = _check_file_path(args.csv, "--csv", args) if args.csv is not None else None
    dp = _load_design(args.problem)
    method, points = _design_options(dp, args)
    bar = _progress(args, f"pareto ({method})")
    try:
        front = pareto_front(dp.spec, method=method, points=points, progress=bar)
    except RequestError as exc:
        raise _blame(dp.problem, exc, "design") from None
    finally:
        if bar is not None:
            bar.close()
    report = pareto_report(dp.problem, dp.spec, front)
    if csv_path is not None:
        _write_csv(report, csv_path)
        report["csv"] = str(csv_path)
    if plot is not None:
        from .plots.front import plot_front

        fig = plot_front(front, title=dp.problem.title)
        try:
            fig.savefig(plot, dpi=110)
            _record_output(plot)
        except OSError as exc:
            raise CommandLineError(str(plot), "--plot", f"cannot be written ({exc.strerror or exc})") from None
        report["plot"] = str(plot)
    if args.json:
        _print_json(report, out)
    else:
        out.write(format_pareto(report) + "\n")
    if front.status.value != "ok":
        _front_failure(dp, front, args)
    return 0


def _default_note(dp: _DesignProblem) -> list[str]:
    from .design.report import describe_problem

    if not dp.default:
        return []
    return [
        f"No problem file given: designing the default problem, \"{dp.problem.title}\" "
        f"({dp.problem.source}), with these defaults:",
        *[f"  {x}" for x in describe_problem(dp.spec)],
        f"  method {dp.spec.method}, {dp.spec.points} front points",
        "Copy that file and edit it to design another problem: teleop-design design PROBLEM.toml",
    ]


def design_report(dp: _DesignProblem, result: Any) -> dict[str, Any]:
    """The design as a JSON-ready dictionary.

    Keys: ``title``, ``source``, ``default_problem`` (and ``defaults``, the lines describing
    it), ``gains`` (``null`` without a recommendation), ``intersystem_stiffness`` (N/m),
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
    out: dict[str, Any] = {
        "title": dp.problem.title,
        "source": dp.problem.source,
        "default_problem": dp.default,
    }
    if dp.default:
        out["defaults"] = _default_note(dp)
    out.update({
        "gains": None if v is None else _gains_json(v.gains),
        "intersystem_stiffness": None if v is None else _json_ready(float(v.intersystem_stiffness)),
        "drag": None if v is None else _json_ready(float(v.drag)),
        "mass": None if v is None else _json_ready(float(v.mass)),
        "free_stiffness": None if v is None else _json_ready(float(v.free_stiffness)),
        "force_reflection_ratio": None if v is None or v.force_reflection_ratio is None
        else _json_ready(float(v.force_reflection_ratio)),
        "verified": bool(result.verified),
        "issues": [] if v is None else list(v.issues),
        "recommendation": _json_ready({
            "status": rec.status.value, "message": rec.message, "index": rec.index,
            "max_drag": rec.max_drag, "smallest_drag": rec.smallest_drag,
            "rejected": [{"index": i, "issues": list(why)} for i, why in rec.rejected],
        }),
    })
    if v is not None:
        m = v.margins
        cr = v.contact
        out["constraints"] = {c.name: _constraint_json(c) for c in v.evaluation.constraints}
        out["margins"] = None if m is None else _json_ready({**m.as_dict(), "delay_omega": m.delay_omega})
        out["contact_range"] = _json_ready({
            "vary": cr.vary, "stable_intervals": [list(iv) for iv in cr.stable_intervals],
            "critical_Ke": cr.critical_Ke, "searched_to": cr.searched_to,
        })
        out["roots"] = [[float(r.real), float(r.imag)] for r in v.roots]
        out["spectral_abscissa"] = float(v.spectral_abscissa)
        out["simulations"] = _json_ready({"slew": _slew_json(v.slew), "wall": _wall_json(v.wall)})
    out["front"] = pareto_report(dp.problem, dp.spec, result.front)
    out["units"] = {
        "gains": {k: _gain_unit(k) for k in dp.spec.scenarios[0].system.gain_names},
        "intersystem_stiffness": "N/m", "drag": "N·s/m", "mass": "kg", "free_stiffness": "N/m",
        "force_reflection_ratio": "1", "roots": "rad/s", "spectral_abscissa": "rad/s",
        "margins": MARGIN_UNITS, "contact_range": "N/m",
        "recommendation": {"max_drag": "N·s/m", "smallest_drag": "N·s/m"},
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


def _refuse_foreign(out_dir: Path, names: Sequence[str], key: str) -> None:
    """Fail early (before computing) if writing ``names`` into ``out_dir`` would overwrite a
    file teleop-design did not write, or replace a symbolic link."""
    _check_out_dir(out_dir, key)
    if not out_dir.is_dir():
        return
    ours = _read_manifest(out_dir, key)
    for n in names:
        _check_output(out_dir / n, key, ours={Path(n).name} if n in ours else set())


def _design_report_names(spec: Any) -> tuple[str, ...]:
    """Every file ``design --report`` may write (see ``write_design_report``)."""
    from .design.report import REPORT_NAME

    loci = tuple(
        "locus_" + "".join(ch if ch.isalnum() else "_" for ch in v.name) + ".png"
        for v in spec.variables
    )
    return (REPORT_NAME, "front.png", "impedance.png", "slew.png", "wall.png", *loci)


def _cmd_design(args: argparse.Namespace, out: TextIO) -> int:
    from .design.front import pareto_front
    from .design.recommend import DesignResult, nearest_verified, recommend, verify
    from .design.report import REPORT_NAME, format_design, write_design_report

    dp = _load_design(args.problem)
    src = dp.problem.source
    max_drag = _positive_number(args.max_drag, src, "--max-drag", "N·s/m")
    method, points = _design_options(dp, args)
    report_dir = Path(args.report) if args.report is not None else None
    if report_dir is not None:
        _refuse_foreign(report_dir, _design_report_names(dp.spec), "--report")
    bar = _progress(args, f"design ({method})")
    try:
        front = pareto_front(dp.spec, method=method, points=points, progress=bar)
    except RequestError as exc:
        raise _blame(dp.problem, exc, "design") from None
    finally:
        if bar is not None:
            bar.close()
    rec = recommend(front, dp.spec, max_drag=max_drag)
    if bar is not None and rec.point is not None:
        bar.stream.write("verifying the recommendation (exact roots, margins, simulations) ...\n")
    ver = None
    if rec.point is not None:
        ver = verify(dp.spec, rec.point.gains)
        if not ver.verified and bar is not None:
            bar.stream.write("the recommendation failed its verification; verifying the nearest "
                             "front points ...\n")
        rec, ver = nearest_verified(front, dp.spec, rec, ver)
    result = DesignResult(front, rec, ver)
    note = _default_note(dp)
    report = design_report(dp, result)
    if report_dir is not None:
        written = write_outputs(
            report_dir,
            lambda stage: write_design_report(result, dp.spec, stage, title=dp.problem.title,
                                              source=src, note=note),
            key="--report",
        )
        report["report"] = [str(p) for p in written]
    if args.json:
        _print_json(report, out)
    else:
        text = format_design(result, dp.spec, title=dp.problem.title, source=src, note=note)
        if report_dir is not None:
            text += f"\nreport written: {report_dir / REPORT_NAME} ({len(report['report'])} files)"
        out.write(text + "\n")
    if front.status.value != "ok":
        _front_failure(dp, front, args)
    if rec.point is None:
        raise CommandLineError(src, "--max-drag", rec.message)
    return 0 if result.verified else 1


def _wrap(text: str) -> str:
    return textwrap.fill(text, 88)


def _design_arguments(p: argparse.ArgumentParser) -> None:
    from .design.spec import METHODS

    p.add_argument("--method", choices=METHODS,
                   help="design method (default: the file's design.method)")
    p.add_argument("--points", type=_int_arg, metavar="N",
                   help="points on the front, 2 to 500 (default: the file's design.points)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _int_arg(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``teleop-design`` (errors raise instead of exiting)."""
    parser = _Parser(
        prog=PROG,
        description=_wrap(
            "Design and analyse the controller (Kp, Kf, Kd) of a force-reflecting "
            "teleoperator from a problem file (TOML)."
        ),
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument(
        "--debug", action="store_true",
        help="on an error, print the traceback, and print the numerical libraries' warnings",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add = sub.add_parser

    def add_parser(name: str, **kw: Any) -> argparse.ArgumentParser:
        p = _add(name, **kw)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="as teleop-design --debug")
        return p

    sub.add_parser = add_parser  # type: ignore[method-assign]

    p = sub.add_parser(
        "analyze",
        help="the closed loop at the file's gains: model, poles, stability",
        description=_wrap(
            "Print the closed-loop model of PROBLEM.toml at its gains (missing gains "
            "are 0), its poles in rad/s with damping ratios, its spectral abscissa and whether "
            "it is stable."
        ),
        epilog="example:\n  teleop-design analyze problems/fig4a.toml --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", help="problem file")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=_cmd_analyze)

    p = sub.add_parser(
        "locus",
        help="root locus along one gain or parameter, with exact stability limits",
        description=_wrap(
            "Follow the closed-loop poles of PROBLEM.toml as one gain or Table 1 "
            "parameter varies (the others fixed as in the file), and report every "
            "imaginary-axis crossing exactly, with its frequency and direction, and the stable "
            "intervals. Without --vary, the file's [locus] table says what varies and over "
            "which range; its range also applies when --vary names the same quantity. "
            "--from and --to override it."
        ),
        epilog="examples:\n"
        "  teleop-design locus problems/fig4a.toml --vary Kp --from 0 --to inf\n"
        "  teleop-design locus problems/fig7a.toml --vary master.Kp --plot fig7.png\n"
        "  teleop-design locus problems/fig7a.toml --vary slave.Ke --json\n"
        "  teleop-design locus problems/fig4a.toml --vary Kp --from=-1e4   (negative: use '=')",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", help="problem file")
    p.add_argument(
        "--vary", metavar="NAME",
        help="what varies: a gain (Kp, Kf, Kd for an effector; master.Kp, slave.Kf, ... for a "
        "teleoperator, where Kp ties both sides) or a Table 1 parameter (K4, M5, slave.Ke, ...)",
    )
    p.add_argument("--from", dest="low", metavar="A", help="start of the range (default 0)")
    p.add_argument("--to", dest="high", metavar="B", help="end of the range, or 'inf' (default inf)")
    p.add_argument(
        "--plot", metavar="FILE",
        help=f"also draw the locus to FILE ({', '.join(PLOT_SUFFIXES)}; an existing file only if teleop-design wrote it)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=_cmd_locus)

    p = sub.add_parser(
        "impedance",
        help="free-space impedance and hybrid two-port parameters over frequency",
        description=_wrap(
            "Compute the operator's free-space dynamic stiffness Z = F_h/x_h and Hannaford's "
            "hybrid parameters h11 (input impedance), h12 (force reflection), h21 (motion "
            "tracking) and h22 (output admittance) of the teleoperator in PROBLEM.toml over "
            "frequency, exact delays included, and Llewellyn's absolute-stability test; "
            "--plot draws their Bode plots beside the ideal values."
        ),
        epilog="example:\n  teleop-design impedance problems/design_default.toml --plot impedance.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", help="problem file (a teleoperator)")
    p.add_argument(
        "--plot", metavar="FILE",
        help=f"draw the Bode plots to FILE ({', '.join(PLOT_SUFFIXES)}; an existing file only if teleop-design wrote it)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=_cmd_impedance)

    p = sub.add_parser(
        "pareto",
        help="the Pareto front of stiffness against slew drag of a [design] problem",
        description=_wrap(
            "Compute the Pareto front of the [design] problem in PROBLEM.toml: the "
            "non-dominated designs trading intersystem stiffness (N/m) against slew drag "
            "(N·s/m), each meeting every constraint of the problem in every scenario "
            "(re-evaluated exactly), with the constraint values and which are active, and the "
            "front's hypervolume. A progress bar is drawn on stderr when it is a terminal "
            "(never under --json). Exit status: 0 a front was found; 2 bad input, or an "
            "infeasible problem (the request cannot be met; the binding constraint is named); "
            "3 an internal error; 4 the method failed (none of the designs it proposed is "
            "feasible, which says nothing about the problem: try --method grid)."
        ),
        epilog="examples:\n"
        "  teleop-design pareto problems/design_default.toml\n"
        "  teleop-design pareto problems/design_default.toml --method grid --points 9 "
        "--csv front.csv --plot front.png\n"
        "  teleop-design pareto problems/design_default.toml --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", help="problem file with a [design] table")
    _design_arguments(p)
    p.add_argument("--csv", metavar="FILE", help="also write the front as CSV (an existing file only if teleop-design wrote it)")
    p.add_argument(
        "--plot", metavar="FILE",
        help=f"also draw the front to FILE ({', '.join(PLOT_SUFFIXES)}; an existing file only if teleop-design wrote it)",
    )
    p.set_defaults(func=_cmd_pareto)

    p = sub.add_parser(
        "design",
        help="recommended gains on the Pareto front, verified independently",
        description=_wrap(
            "Design the controller: compute the Pareto front of PROBLEM.toml's [design] "
            "problem, recommend its knee (the point nearest the ideal corner where the front "
            "has no knee; or, with --max-drag, the stiffest design whose slew drag is at most "
            "B N·s/m), and verify the recommendation independently of the "
            "optimizer: exact-delay roots, every constraint, margins, contact range, and two "
            "simulations (the operator slewing the master; the slave striking a stiff wall). "
            "Where the recommendation fails that verification, the nearest front point that "
            "passes is recommended instead, and the reason the first was rejected is given. "
            "Without PROBLEM.toml the paper's teleoperator under 2 ms of channel delay is "
            "designed, and its defaults are printed. --report DIR writes a Markdown report "
            "with figures; files in DIR that teleop-design did not write are never "
            "overwritten. Exit status: 0 verified; 1 recommended but not verified (the "
            "issues are listed); 2 bad input, an infeasible problem (the request cannot be "
            "met; the binding constraint is named) or a --max-drag no design on the front "
            "meets; 3 an internal error; 4 the method failed (none of the designs it proposed "
            "is feasible, which says nothing about the problem: try --method grid)."
        ),
        epilog="examples:\n"
        "  teleop-design design\n"
        "  teleop-design design problems/design_default.toml --max-drag 120\n"
        "  teleop-design design problems/design_default.toml --report design-out --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("problem", metavar="PROBLEM.toml", nargs="?", default=None,
                   help=f"problem file with a [design] table (default: the packaged {DEFAULT_DESIGN})")
    p.add_argument("--max-drag", metavar="B",
                   help="recommend the stiffest design with slew drag <= B N·s/m (default: the knee)")
    _design_arguments(p)
    p.add_argument("--report", metavar="DIR",
                   help="write report.md and its figures (PNG) to DIR (created if needed)")
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser(
        "reproduce",
        help="write the paper's figures and a report comparing its numbers",
        description=_wrap(
            "Write Figures 4, 5, 7, 8 and 9 of the paper (parts A and B, PNG) and a "
            "Markdown report setting each of the paper's numbers beside the computed one. DIR is "
            f"created if needed. Files in DIR that teleop-design did not write are never deleted "
            f"or overwritten (the run stops instead); its own earlier outputs, listed in "
            f"DIR/{MANIFEST}, are overwritten."
        ),
        epilog="example:\n  teleop-design reproduce --out reproduce-out",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", metavar="DIR", default="reproduce-out",
                   help="output directory (default: reproduce-out)")
    p.set_defaults(func=_cmd_reproduce)
    return parser


def _one_line(text: str) -> str:
    return " ".join(text.split())


_LOADED: ContextVar[Problem | None] = ContextVar("teleop_design_cli_problem", default=None)
"""The problem the running command loaded: an error's ``key`` is mapped to its file key."""


def _load(path: str | Path) -> Problem:
    """:func:`load_problem`, remembered so that an error from the analyses names the file key.

    The file's values are checked against their ranges here; the analyses that follow may
    sweep a parameter beyond them (a locus to infinity), see :func:`main`.
    """
    with within_ranges():
        problem = load_problem(path)
    _LOADED.set(problem)
    return problem


def _blame(problem: Problem, exc: TeleopError, fallback: str | None) -> CommandLineError:
    """``exc`` as a :class:`CommandLineError` naming the problem-file key it concerns.

    The library names the input at fault by its dotted name (``exc.key``: ``"slave.Km"``,
    ``"master.Kp"``, ``"channel.T"``); this is the key of the file that set it
    (``params.slave.Km``, ``gains.master.Kp``), else ``fallback``.
    """
    key = problem.file_key(getattr(exc, "key", None)) or fallback
    msg = exc.message if isinstance(exc, (CommandLineError, ProblemFileError)) else str(exc)
    return CommandLineError(problem.source, key, msg)


def _error_line(exc: TeleopError) -> str:
    """The one line a :class:`TeleopError` is reported as."""
    problem = _LOADED.get()
    if problem is not None and not isinstance(exc, (CommandLineError, ProblemFileError)):
        exc = _blame(problem, exc, None)
    return f"{PROG}: error: {_one_line(str(exc))}"


@contextlib.contextmanager
def _quiet(debug: bool) -> Iterator[list[str]]:
    """Capture the warnings and the stray stderr output (CasADi's) of a command.

    Yields the list the captured text goes to; under ``debug`` it is printed on stderr at the
    end (before any error), otherwise dropped.
    """
    captured: list[str] = []
    stream, buffer = sys.stderr, io.StringIO()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sys.stderr = buffer
        try:
            yield captured
        finally:
            sys.stderr = stream
            captured.extend(f"{w.category.__name__}: {w.message}" for w in caught)
            captured.extend(line for line in buffer.getvalue().splitlines() if line.strip())
            LAST_CAPTURED[:] = captured
            if debug:
                for line in captured:
                    stream.write(f"{PROG}: captured: {line}\n")


LAST_CAPTURED: list[str] = []
"""The warnings and stray library output the last :func:`main` captured (for tests)."""


def _wants_debug(argv: Sequence[str]) -> bool:
    args = list(argv)
    if "--" in args:
        args = args[: args.index("--")]
    return "--debug" in args


def _internal_error(exc: BaseException, debug: bool) -> int:
    """Report a bug in one line (the traceback under ``--debug``); exit status 3."""
    text = _one_line(str(exc))
    text = text if len(text) <= 300 else text[:297] + "..."
    if debug:
        traceback.print_exception(exc)
    hint = "" if debug else " (run with --debug for the traceback)"
    print(f"{PROG}: internal error: {type(exc).__name__}: {text}{hint}", file=sys.stderr)
    return 3


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``teleop-design`` with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    0 on success (and for ``--help``/``--version``), 1 when ``design`` recommends gains that
    fail verification, 2 for bad input (one line on stderr), 3 for an internal error (one
    line; the traceback with ``--debug``), 130 when interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = _wants_debug(argv)
    stderr = sys.stderr
    token = _LOADED.set(None)
    LAST_CAPTURED.clear()
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version
            return exc.code if isinstance(exc.code, int) else 0
        args.stderr = stderr
        # every value from the user is checked as it is loaded (_load); what the analyses
        # build from it (a locus along a parameter to infinity) may leave the ranges
        with _quiet(debug), beyond_ranges(), single_blas_thread():
            status = int(args.func(args, sys.stdout))
            sys.stdout.flush()  # a full disk or a closed pipe shows here, not at exit
            return status
    except _UsageError as exc:
        print(f"{PROG}: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except TeleopError as exc:
        if debug:
            traceback.print_exc()
        print(_error_line(exc), file=sys.stderr)
        return int(getattr(exc, "exit_status", 2))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (``| head``): not an error of ours
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG):
            return _internal_error(exc, debug)
        # the output could not be written (a full disk, a quota): the user's to mend; what is
        # left in the buffer goes nowhere, so that the exit does not fail on it again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        print(f"{PROG}: error: cannot write the output: {exc.strerror}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line, never status 1 (that is "not verified")
        if is_interrupt(exc):  # a module loaded late (CasADi) whose initialisation Ctrl-C cut
            print(f"{PROG}: interrupted", file=sys.stderr)
            return 130
        return _internal_error(exc, debug)
    finally:
        _LOADED.reset(token)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
