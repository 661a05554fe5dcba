"""The command's outputs: numbers and tables as text, JSON and CSV (the files themselves are
written by :mod:`teleop_design.cli.files`); progress on stderr.

JSON documents carry :data:`SCHEMA_VERSION` first. A value that may be unbounded is a
:func:`bound`, ``{"value", "searched_to"}``; the spectral abscissa is the rightmost root's
real part (negative: stable) wherever it appears. Names are the library's, one per quantity,
in text, JSON and CSV alike; units sit beside them (the JSON ``units`` object, a second header
row in tables and CSV).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any, TextIO

import numpy as np

from ..models.system import GAIN_UNITS
from ..params import PARAM_INFO

SCHEMA_VERSION = 2
"""The version of the JSON documents' layout (``"schema_version"``, the first key of each);
raised when a key is renamed or its meaning changes. Version 1 was the unversioned layout."""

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
    "delay_omega": "rad/s",
}
"""Units of the ``"margins"`` object of ``analyze --json``."""
OBJECTIVE_UNITS = {
    "intersystem_stiffness": "N/m", "drag": "N·s/m", "mass": "kg", "force_bandwidth": "rad/s",
    "sample_rate": "Hz",
}
"""Units of the design objectives."""



def finite_or_none(x: float) -> float | None:
    """``x`` as a float, ``None`` for ±inf (JSON has no infinity)."""
    x = float(x)
    return None if math.isinf(x) else x



def gain_unit(name: str, system: Any = None) -> str:
    """The unit of gain ``name``: ``system.gain_unit(name)`` (the command's unit per metre,
    newton or metre per second, ``"A/m"`` for a current command) where the system is given,
    else Table 1's (``"V/m"``)."""
    if system is not None:
        return str(system.gain_unit(name))
    return GAIN_UNITS[name.rpartition(".")[2]]


def device_text(device: Mapping[str, Any]) -> str:
    """One side's device in words, from its ``describe()`` (``"Table 1, order 5"``, ``"state
    space, 2 states, command u (A), velocity differentiated, no force sensor"``)."""
    if device.get("model") != "statespace":
        return f"Table 1, order {device.get('order')}"
    ports = device["ports"]
    n = device["states"]
    cmd = ports["command"]
    force = f"force sensor {ports['force']}" if device["force_sensor"] else "no force sensor"
    return (f"state space, {n} state{'' if n == 1 else 's'}, command {cmd} "
            f"({device['units'][cmd]}), velocity {device['velocity']}, {force}")



def json_ready(value: Any) -> Any:
    """Infinite and NaN floats become ``None`` (JSON has neither): "no limit found"."""
    if isinstance(value, Mapping):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value



def pairs(values: Any) -> list[list[float]]:
    """Complex numbers as JSON ``[real, imag]`` pairs."""
    return [[float(v.real), float(v.imag)] for v in np.asarray(values, dtype=complex).ravel()]


def bound(value: float | None, searched_to: float | None = None) -> dict[str, Any] | None:
    """A value that may be unbounded, as JSON.

    ``{"value": v, "searched_to": s}``: ``v`` the value (finite), or ``null`` where none was
    found; ``s`` how far the search went (in the value's unit), ``null`` where it was exact.
    So ``{"value": null, "searched_to": null}`` is unbounded (infinite: there is no limit),
    and ``{"value": null, "searched_to": 4.0}`` is "none found up to 4". ``value`` ``None``
    (not defined: an unstable loop has no margin) is JSON ``null`` itself.
    """
    if value is None:
        return None
    v = float(value)
    s = None if searched_to is None or not math.isfinite(searched_to) else float(searched_to)
    return {"value": v if math.isfinite(v) else None, "searched_to": s}


def margins_json(m: Any) -> dict[str, Any]:
    """The ``"margins"`` object of ``analyze --json`` and ``design --json`` from a
    :class:`~teleop_design.analysis.margins.Margins`: each margin a :func:`bound` (the gain
    margins and the common one as ratios, searched to ``searched_to`` times the nominal gains
    with an exact delay; the delay margin in s, ``null`` for an effector)."""
    def ratio(gm: Any) -> dict[str, Any] | None:
        return None if gm is None else bound(gm.upper_ratio, gm.searched_ratio)

    delay = None
    if m.delay_applicable:
        delay = bound(math.inf if m.delay_margin is None else m.delay_margin)
    return {
        "spectral_abscissa": float(m.spectral_abscissa),
        "min_damping": None if m.min_damping is None else float(m.min_damping),
        "gain_margins": {k: ratio(v) for k, v in m.gain_margins.items()},
        "common_gain_margin": ratio(m.common),
        "delay_margin": delay,
        "delay_omega": None if m.delay_omega is None else float(m.delay_omega),
    }


def constraint_json(c: Any) -> dict[str, Any]:
    """One :class:`~teleop_design.synthesis.result.ConstraintValue` as JSON.

    ``{quantity, value, searched_to, limit, sense, satisfied, active, unit, scenario}``:
    ``value`` in ``unit`` (``null`` where unbounded or none was found, ``searched_to`` telling
    which, as in :func:`bound`). ``stable`` is reported as what the text shows, the spectral
    abscissa (the rightmost root's real part, rad/s: ``quantity`` ``"spectral_abscissa"``,
    ``sense`` ``"<"``, limit 0), the sign convention of every ``spectral_abscissa`` in the
    documents; the library's ``ConstraintValue`` holds the decay rate ``−abscissa >= 0``.
    """
    value, limit, sense, quantity = float(c.value), float(c.limit), c.sense, c.name
    if c.name == "stable":
        value, limit, sense, quantity = -value, 0.0 - limit, "<", "spectral_abscissa"
    b = bound(value, c.searched_to)
    return {
        "quantity": quantity, "value": b["value"], "searched_to": b["searched_to"],  # type: ignore[index]
        "limit": limit, "sense": sense, "satisfied": bool(c.satisfied),
        "active": bool(c.active), "unit": c.unit, "scenario": c.scenario,
    }


def bound_text(b: Mapping[str, Any] | None, unit: str = "", times: bool = False) -> str:
    """The text form of a :func:`bound`: the value, "unbounded", or "none found up to S"."""
    if b is None:
        return "not defined (unstable)"
    sep = "" if not unit or unit.startswith("×") else " "
    if b["value"] is not None:
        return f"{num(b['value'])}{sep}{unit}"
    if b["searched_to"] is None:
        return "unbounded"
    to = f"{num(b['searched_to'])}×" if times else f"{num(b['searched_to'])}{sep}{unit}"
    return f"none found up to {to} (searched)"


def num(x: float | None, digits: int = 6) -> str:
    if x is None:
        return "inf"
    return f"{x:.{digits}g}"


def hz(omega: float) -> str:
    return f"{omega / (2 * math.pi):.5g} Hz"



def _criteria_lines(report: Mapping[str, Any]) -> list[str]:
    """The criteria and margins of :func:`format_analyze`."""
    lines: list[str] = []
    m = report["metrics"]
    fs = m["free_space"]
    na = m.get("not_applicable", {})

    def crit(name: str, text: str) -> str:
        return f"not applicable: {na[name]}" if name in na else text

    lines.append("criteria:")
    lines.append("  intersystem stiffness  " + crit(
        "intersystem_stiffness", f"{num(m['intersystem_stiffness'])} N/m"))
    lines.append("  free space             " + crit(
        "free_space",
        f"spring {num(fs['stiffness'])} N/m, slew drag {num(fs['drag'])} N·s/m, "
        f"apparent mass {num(fs['mass'])} kg",
    ))
    if report["system"]["kind"] == "teleoperator":
        lines.append("  force reflection       " + crit(
            "force_reflection_ratio", f"{num(m['force_reflection_ratio'])} (ratio at 0 Hz)"))
        bw = m["force_bandwidth"]
        lines.append("  force bandwidth        " + crit(
            "force_bandwidth", "none found" if bw is None else num(bw) + " rad/s"))
    ke, ke_top = m["critical_Ke"]["value"], m["critical_Ke"]["searched_to"]
    none = ("none (no Ke destabilizes)" if ke_top is None
            else f"none found up to {num(ke_top)} N/m (searched)")
    lines.append("  critical Ke            " + crit(
        "critical_Ke", none if ke is None else num(ke) + " N/m"))
    mg = report["margins"]
    if mg is not None:
        lines.append("margins:")
        zeta = mg["min_damping"]
        lines.append(f"  smallest damping       {'no complex poles' if zeta is None else f'{zeta:.4f}'}")
        for k, v in mg["gain_margins"].items():
            lines.append(f"  gain margin {k:<10} {bound_text(v, times=True)}")
        lines.append(f"  common gain margin     {bound_text(mg['common_gain_margin'], times=True)}")
        dm = mg["delay_margin"]
        if dm is None:
            text = "not applicable (no channel)"
        elif dm["value"] is None:
            text = "unbounded: no extra delay destabilizes"
        else:
            text = num(dm["value"]) + " s (extra, both ways)"
        lines.append(f"  delay margin           {text}")
    return lines


def _side_lines(label: str, sysd: Mapping[str, Any], device: Mapping[str, Any] | None,
                changed: Mapping[str, float]) -> list[str]:
    """The parameter (Table 1) or device (state space) line of one side."""
    text = ", ".join(f"{k} = {num(v)} {PARAM_INFO[k][0]}" for k, v in changed.items())
    if device is not None and device.get("model") == "statespace":
        load = text or "none"
        return [f"device:      {label}{device_text(device)}; contact load {load}"]
    return [f"parameters:  {label}Table 1 (paper preset){'; ' + text if text else ''}"]


def format_analyze(report: Mapping[str, Any]) -> str:
    """The text form of :func:`analyze_report`."""
    sysd = report["system"]
    lines = [f"{report['title']}  ({report['source']})"]
    if sysd["kind"] == "effector":
        device = sysd.get("device")
        if device is not None and device.get("model") == "statespace":
            lines.append("system:      effector, state space")
        else:
            lines.append(f"system:      effector, order {sysd['order']}")
        lines += _side_lines("", sysd, device, sysd["params_changed"])
    else:
        devices = sysd.get("devices", {})

        def model(side: str) -> str:
            if devices.get(side, {}).get("model") == "statespace":
                return f"{side} state space"
            return f"{side} order {sysd[side + '_order']}"

        lines.append(f"system:      teleoperator, {model('master')}, {model('slave')}")
        for direction, label in (("to_slave", "master -> slave"), ("to_master", "slave -> master")):
            ch = sysd["channel"][direction]
            desc = ch["model"]
            if ch["model"] != "none":
                desc += f", T = {num(ch['T'])} s"
                if "order" in ch:
                    desc += f", order {ch['order']}"
            lines.append(f"channel:     {label}: {desc}")
        for side in ("master", "slave"):
            lines += _side_lines(f"{side}: ", sysd, devices.get(side),
                                 sysd["params_changed"][side])
    ctrl = sysd.get("controller")
    if ctrl is not None:
        lines.append(f"controller:  digital, {ctrl['text']}")
    units = report["units"]["gains"]
    lines.append(
        "gains:       " + ", ".join(f"{k} = {num(v)} {units[k]}" for k, v in report["gains"].items())
    )
    states = ", ".join(f"{s['name']} [{s['unit']}]" if s['unit'] else s['name'] for s in report["states"])
    lines.append(f"states:      {report['order']}: {states}")
    if report["algebraic"]:
        alg = ", ".join(f"{s['name']} [{s['unit']}]" for s in report["algebraic"])
        lines.append(f"algebraic:   {alg} (descriptor form)")
    if report.get("memory"):
        lines.append(f"controller memory: {len(report['memory'])} states (past samples and "
                     "commands)")
    if ctrl is not None:
        lines.append(f"rightmost poles of the sampled-data loop ({report['order']}, "
                     "z mapped to s = ln z / Ts):")
    elif report.get("delay"):
        lines.append(f"rightmost characteristic roots of the delay system ({report['order']}):")
    else:
        lines.append(f"poles ({report['order']}):")
    lines.append(f"  {'real (rad/s)':>14}  {'imag (rad/s)':>14}  {'|s| (rad/s)':>12}  {'|s| (Hz)':>10}  {'damping':>8}")
    for (re, im), wn, z in zip(report["poles"], report["natural_frequency"], report["damping"]):
        lines.append(
            f"  {re:>14.6g}  {im:>14.6g}  {wn:>12.6g}  {wn / (2 * math.pi):>10.5g}  {z:>8.4f}"
        )
    lines.append(f"spectral abscissa: {num(report['spectral_abscissa'])} rad/s")
    if report.get("spectral_radius") is not None:
        lines.append(f"spectral radius:   {report['spectral_radius']:.9g} (|z|, below 1 is "
                     "stable)")
    verdict = report.get("stability", "stable" if report["stable"] else "unstable")
    if verdict == "undecided":
        lines.append(f"stable:      undecided at this conditioning: {report['stability_reason']}")
    else:
        lines.append(f"stable:      {'yes' if verdict == 'stable' else 'no'}")
    lines += [f"note: {n}" for n in report.get("notes", [])]
    lines += _criteria_lines(report)
    return "\n".join(lines)


def format_locus(report: Mapping[str, Any]) -> str:
    """The text form of :func:`locus_report`."""
    unit = report["unit"]
    vary = report["vary"]
    low, high = report["range"]
    lines = [f"{report['title']}  ({report['source']})"]
    lo = "(-inf" if low is None else f"[{num(low)}"
    hi = "inf)" if high is None else f"{num(high)}]"
    tied = report.get("tied")
    what = f"{vary} ({unit}; tied: {' = '.join(tied)})" if tied else f"{vary} ({unit})"
    lines.append(f"root locus of {what} over {lo}, {hi} {unit}: {report['n_points']} values")
    units = report["units"]["fixed_gains"]
    if report["fixed_gains"]:
        lines.append(
            "fixed gains: "
            + ", ".join(f"{k} = {num(v)} {units[k]}" for k, v in report["fixed_gains"].items())
        )
    axis = "imaginary-axis"
    if report.get("sample_period") is not None:
        axis = "unit-circle"
        lines.append(f"sampled-data loop at Ts = {num(report['sample_period'])} s: poles z "
                     "mapped to s = ln z / Ts; a crossing of the unit circle at z = e^(jθ) "
                     "is at omega = θ / Ts")
    if report["crossings"]:
        lines.append(f"{axis} crossings:")
        for c in report["crossings"]:
            w = c["omega"]
            where = "omega = inf (a pole through infinity)" if w is None else (
                f"omega = {num(w, 8)} rad/s ({hz(w)})"
            )
            lines.append(
                f"  {vary} = {num(c['gain'], 10)} {unit}  {where}  becomes {c['direction']}"
                f"  [{c['method']}]"
            )
    else:
        lines.append(f"{axis} crossings: none in the range")
    if report["stable_intervals"]:
        lines.append(f"stable for {vary} in:")
        for a, b in report["stable_intervals"]:
            lo = "(-inf" if a is None else f"[{num(a, 10)}"
            # closed at the end of the range, open at a crossing
            hi = "inf)" if b is None else f"{num(b, 10)}{']' if b == high else ')'}"
            lines.append(f"  {lo}, {hi} {unit}")
    else:
        lines.append(f"stable for {vary} in: nowhere in the range")
    if report.get("plot"):
        lines.append(f"plot written: {report['plot']}")
    return "\n".join(lines)


def print_json(report: Mapping[str, Any], out: TextIO) -> None:
    """Write ``report`` as one JSON document (one line), ``schema_version`` first."""
    doc = {"schema_version": SCHEMA_VERSION, **report}
    out.write(json.dumps(doc, allow_nan=False, ensure_ascii=False) + "\n")



def format_impedance(report: Mapping[str, Any]) -> str:
    """The text form of :func:`impedance_report`: one row a decade."""
    lines = [f"{report['title']}  ({report['source']})"]
    if report.get("nyquist") is not None:
        lines.append(f"digital controller: Nyquist frequency π/Ts = {num(report['nyquist'])} "
                     "rad/s (the response is the fundamental: what the operator feels on "
                     "average)")
    lines.append(
        f"  {'omega (rad/s)':>13}  {'|Z| (N/m)':>11}  {'|h11| (N·s/m)':>13}  {'|h12|':>8}  "
        f"{'|h21|':>8}  {'|h22| (m/(N·s))':>15}"
    )
    omega = np.asarray(report["omega"])
    marks = 10.0 ** np.arange(np.floor(np.log10(omega[0])), np.ceil(np.log10(omega[-1])) + 1)
    decades = np.unique(np.clip(np.searchsorted(omega, marks), 0, omega.size - 1))
    for i in decades:
        mag = {k: abs(complex(*report[k][i])) for k in ("Z", "h11", "h12", "h21", "h22")}
        lines.append(
            f"  {omega[i]:>13.4g}  {mag['Z']:>11.4g}  {mag['h11']:>13.4g}  {mag['h12']:>8.4g}  "
            f"{mag['h21']:>8.4g}  {mag['h22']:>15.4g}"
        )
    ll = report["llewellyn"]
    verdict = "holds" if ll["holds"] else "fails"
    if ll["borderline"]:
        verdict += ", borderline"
    what, need = (("smallest eta", ">= 1") if ll["worst_condition"] == "eta"
                  else ("smallest product condition", ">= 0"))
    lo, hi = ll["omega_range"]
    lines.append(
        f"Llewellyn absolute stability over [{num(lo, 4)}, {num(hi, 4)}] rad/s: {verdict} "
        f"({what} {num(ll['worst_value'], 10)} at {num(ll['worst_omega'])} rad/s; needs {need})"
    )
    lines += [f"  borderline: {why}" for why in ll["borderline_reasons"]]
    if report.get("plot"):
        lines.append(f"plot written: {report['plot']}")
    return "\n".join(lines)



LINES_AFTER_S = 3.0
"""Off a terminal, progress lines are written only once a run has lasted this long (s)."""


class ProgressBar:
    """Progress on stderr, called as ``bar(fraction)`` (0 to 1): the
    :data:`teleop_design.synthesis.base.Progress` protocol of every design method.

    On a terminal, a one-line bar redrawn in place. Elsewhere (a log file, a pipe), one line
    per quarter of the work and one when it is done, once the run has lasted
    :data:`LINES_AFTER_S` (a short run writes nothing). ``done`` is what the line at 100 %
    says comes next (``"verifying the recommendation ..."``).
    """

    def __init__(self, stream: TextIO, label: str, *, tty: bool = True, width: int = 30,
                 done: str = "") -> None:
        import time

        self.stream, self.label, self.width, self.tty, self.done = stream, label, width, tty, done
        self.start = time.perf_counter()
        self.shown = False
        self._quarter = -1

    def _seconds(self) -> float:
        import time

        return time.perf_counter() - self.start

    def __call__(self, fraction: float) -> None:
        frac = min(max(float(fraction), 0.0), 1.0)
        secs = self._seconds()
        if self.tty:
            n = int(round(frac * self.width))
            self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (self.width - n)}] "
                              f"{100 * frac:3.0f}%  {secs:5.1f} s")
            self.shown = True
            if frac >= 1.0 and self.done:
                self.stream.write(f"\n{self.done}\n")
                self.shown = False
        else:
            quarter = int(4 * frac)
            if quarter <= self._quarter or secs < LINES_AFTER_S:
                return
            self._quarter = quarter
            then = f"; {self.done}" if frac >= 1.0 and self.done else ""
            self.stream.write(f"{self.label}: {100 * frac:3.0f}% after {secs:.1f} s{then}\n")
        self.stream.flush()

    def stage(self, text: str) -> None:
        """A line saying what the run does next (``"verifying the recommendation ..."``):
        on a terminal always, elsewhere once the run has lasted :data:`LINES_AFTER_S`."""
        secs = self._seconds()
        if not self.tty and secs < LINES_AFTER_S:
            return
        if self.shown:
            self.stream.write("\n")
            self.shown = False
        self.stream.write(f"{self.label}: {text} ({secs:.1f} s)\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line (on a terminal)."""
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


def progress_bar(args: argparse.Namespace, label: str, done: str = "") -> ProgressBar | None:
    """Progress on stderr (a bar on a terminal, lines elsewhere), ``None`` under ``--json``."""
    err = getattr(args, "stderr", None) or sys.stderr  # the terminal, not the capture of main()
    if args.json:
        return None
    return ProgressBar(err, label, tty=bool(hasattr(err, "isatty") and err.isatty()), done=done)


def zero_below_rounding(values: Sequence[float], digits: int = 6) -> list[float]:
    """``values`` (one gain over a front) with those below the rounding of the largest set to 0.

    Printed with ``digits`` significant digits, the largest magnitude ``M`` of the gain over
    the front shows its last digit in steps of ``10^(floor(log10 M) - digits + 1)``; a value
    smaller than half that step rounds to 0 on the largest's scale and is printed as 0
    (``1.7e-30`` V/N beside ``0.00962409`` V/N, whose step is 1e-8: a solver's zero, not a
    design quantity). The JSON and CSV keep the exact values."""
    top = max((abs(float(v)) for v in values), default=0.0)
    if not (top > 0 and math.isfinite(top)):
        return [float(v) for v in values]
    floor = 0.5 * 10.0 ** (math.floor(math.log10(top)) - digits + 1)
    return [0.0 if abs(float(v)) < floor else float(v) for v in values]


def format_pareto(report: Mapping[str, Any]) -> str:
    """The text form of :func:`~teleop_design.cli.design.pareto_report`: one row per front
    point, the names in a first header row and their units in a second, as in the CSV; gains
    below the rounding of the front's largest are 0 (:func:`zero_below_rounding`)."""
    lines = [f"{report['title']}  ({report['source']})"]
    over = report.get("sample_periods") is not None  # a front over the sample period
    if report.get("controller"):  # a designed period's sentence gives its range
        lines.append(f"controller: digital, {report['controller']['text']}")
    u = report["units"]
    lines.append(
        f"front: method {report['method']}, status {report['status']}, "
        f"{len(report['points'])} points, {report['evaluations']} model evaluations, "
        f"{report['seconds']:.3g} s, hypervolume {num(report['hypervolume'])} {u['hypervolume']}"
    )
    if report["message"]:
        lines.append(f"  {report['message']}")
    if report.get("digital"):
        lines.append(f"  {report['digital']}")
    pts = report["points"]
    if pts:
        names = list(pts[0]["gains"])
        rate = ["sample_period", "sample_rate"] if over else []
        head = [*names, *rate, "intersystem_stiffness", "drag", "active"]
        known = u.get("gains", {})
        units = ([known.get(n) or gain_unit(n) for n in names] + ["s", "Hz"][:len(rate)]
                 + [u["intersystem_stiffness"], u["drag"], ""])
        width = max(12, *(len(h) for h in head))
        lines.append("  " + "  ".join(f"{h:>{width}}" for h in head))
        lines.append("  " + "  ".join(f"{'(' + x + ')' if x else '':>{width}}" for x in units))
        gains = {n: zero_below_rounding([p["gains"][n] for p in pts]) for n in names}
        for i, p in enumerate(pts):
            cells = [f"{num(gains[n][i], 6):>{width}}" for n in names]
            cells += [f"{num(p[r], 4):>{width}}" for r in rate]
            cells += [f"{num(p['intersystem_stiffness'], 6):>{width}}",
                      f"{num(p['drag'], 6):>{width}}"]
            cells.append(f"{', '.join(p['active']) or '-':>{width}}")
            lines.append("  " + "  ".join(cells))
    for key in ("csv", "plot"):
        if report.get(key):
            lines.append(f"{key} written: {report[key]}")
    return "\n".join(lines)


def csv_table(report: Mapping[str, Any]) -> list[list[str]]:
    """The rows of ``pareto --csv``: names (no units), units, then one row per point.

    Columns: each gain, on a front over the sample period ``sample_period`` (s) and
    ``sample_rate`` (Hz), ``intersystem_stiffness``, ``drag``, each constraint's value (as in
    :func:`constraint_json`: ``stable`` is the spectral abscissa) followed, for a constraint
    searched only up to a bound, by ``<name>.searched_to``; then ``active`` (``;``-separated).
    An unbounded or not-found value is ``inf`` (the ``searched_to`` column tells which). Values
    are written in full (``repr``), exact gains included.
    """
    pts = report["points"]
    if not pts:
        return [[], []]
    first = pts[0]
    gains = list(first["gains"])
    cons = list(first["constraints"])
    searched = {c for c in cons if any(p["constraints"][c]["searched_to"] is not None for p in pts)}
    rate = ["sample_period", "sample_rate"] if report.get("sample_periods") is not None else []
    names = [*gains, *rate, "intersystem_stiffness", "drag"]
    known = report.get("units", {}).get("gains", {})
    units = [known.get(g) or gain_unit(g) for g in gains] + ["s", "Hz"][:len(rate)] + [
        OBJECTIVE_UNITS["intersystem_stiffness"], OBJECTIVE_UNITS["drag"]]
    for c in cons:
        unit = first["constraints"][c]["unit"]
        names.append(c)
        units.append(unit)
        if c in searched:
            names.append(f"{c}.searched_to")
            units.append(unit)
    names.append("active")
    units.append("")
    rows = [names, units]

    def cell(x: float | None) -> str:
        return "inf" if x is None else repr(float(x))

    for p in pts:
        row = [repr(p["gains"][g]) for g in gains]
        row += [cell(p[r]) for r in rate]
        row += [cell(p["intersystem_stiffness"]), cell(p["drag"])]
        for c in cons:
            row.append(cell(p["constraints"][c]["value"]))
            if c in searched:
                s = p["constraints"][c]["searched_to"]
                row.append("" if s is None else repr(float(s)))
        row.append(";".join(p["active"]))
        rows.append(row)
    return rows
