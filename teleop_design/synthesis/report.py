"""A design report: the problem, the front, the recommended gains and their verification.

:func:`format_design` gives the plain-text summary the command line and the examples print;
:func:`design_markdown` the Markdown report. :func:`write_design_report` is the only function
of the design package that writes files: it draws the front (:mod:`teleop_design.plots.front`),
the root loci at the recommendation along each design variable (:mod:`teleop_design.plots.locus`),
the impedance and hybrid parameters (:mod:`teleop_design.plots.bode`) and the two
verification simulations (:mod:`teleop_design.plots.simulation`), then writes ``report.md``
beside them. It computes nothing: the loci and the hybrid response come computed, from
:func:`~teleop_design.synthesis.figures.report_data`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .. import __version__
from .._markdown import table as _table
from ..errors import RequestError
from ..models.device import Table1Device
from ..models.system import GAIN_UNITS, Effector, System, Teleoperator, gain_unit
from ..params import PARAM_INFO, PRESETS
from .api import DesignResult
from .figures import ReportData
from .result import ConstraintValue, Front
from .spec import OBJECTIVE_UNITS, SENSE, DesignSpec, Variable
from .verification import Verification

__all__ = ["REPORT_NAME", "describe_problem", "format_design", "design_markdown",
           "write_design_report", "report_files"]

REPORT_NAME = "report.md"
"""File name of the Markdown report."""

_CONSTRAINT_TEXT = {
    "stable": "stability",
    "spectral_abscissa": "spectral abscissa",
    "min_damping": "smallest damping ratio",
    "common_gain_margin": "common gain margin",
    "delay_max": "stable for every channel delay up to",
    "Ke_max": "smallest destabilizing contact stiffness",
    "max_drag": "slew drag",
    "max_mass": "apparent mass",
    "llewellyn": "Llewellyn absolute stability (smallest η)",
    "Ts_min": "sample period",
}


# --------------------------------------------------------------------------- numbers


def _g(x: float | None, digits: int = 5) -> str:
    """A number to ``digits`` significant figures (``∞``, ``—`` for ``None``/NaN)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}g}"


def _unit(system: System, name: str) -> str:
    """The unit of gain ``name`` of ``system`` (its device's command unit per m, N, m/s)."""
    return gain_unit(system, name)


def _units_sentence(system: System) -> str:
    """What the gains' units are: Table 1's where every side is commanded in volts."""
    names = system.gain_names
    units = {n: _unit(system, n) for n in names}
    if all(units[n] == GAIN_UNITS[n.rpartition(".")[2]] for n in names):
        return "gains Kp in V/m, Kf in V/N, Kd in V·s/m"
    return "gains " + ", ".join(f"{n} in {u}" for n, u in units.items())


def _channel_text(system: System) -> str:
    if not isinstance(system, Teleoperator):
        return "no channel (an effector)"
    parts = []
    for label, ch in (("to slave", system.to_slave), ("to master", system.to_master)):
        if ch.model == "none" or ch.T == 0:
            parts.append(f"{label}: direct")
        elif ch.model == "delay":
            parts.append(f"{label}: pure delay {_g(1e3 * ch.T)} ms (exact)")
        elif ch.model == "lag":
            parts.append(f"{label}: first-order lag T = {_g(1e3 * ch.T)} ms")
        else:
            parts.append(f"{label}: Padé order {ch.order} of a {_g(1e3 * ch.T)} ms delay")
    return "; ".join(parts)


def _device_text(device: object) -> str:
    """A state-space device in one phrase: its size, ports, sensors and contact load."""
    d = device.describe()  # type: ignore[attr-defined]
    ports = d["ports"]
    sensors = [f"position {ports['position']}"]
    sensors.append(f"velocity {ports['velocity']}" if "velocity" in ports
                   else "velocity differentiated")
    sensors.append(f"force {ports['force']}" if "force" in ports else "no force sensor")
    text = (f"a state-space device of {d['states']} states commanded by {ports['command']} "
            f"({d['units'][ports['command']]}); {', '.join(sensors)}")
    load = {k: v for k, v in d["load"].items() if v}
    if load:
        text += "; contact load " + ", ".join(
            f"{k} = {_g(v)} {PARAM_INFO[k][0]}" for k, v in load.items())
    return text


def _param_changes(system: System) -> str:
    ref = PRESETS["paper"].as_dict()
    sides = ([("", system.device)] if isinstance(system, Effector)
             else [("master ", system.device("master")), ("slave ", system.device("slave"))])
    out = []
    for label, dev in sides:
        if not isinstance(dev, Table1Device):
            out.append(label + _device_text(dev))
            continue
        ch = {k: v for k, v in dev.params.as_dict().items() if v != ref[k]}
        if ch:
            out.append(label + ", ".join(f"{k} = {_g(v)} {PARAM_INFO[k][0]}" for k, v in ch.items()))
    if out:
        return "; ".join(out)
    return "Table 1 of the paper" + ("" if isinstance(system, Effector) else " on both sides")


def _variable_text(system: System, v: Variable) -> str:
    u = _unit(system, v.targets[0])
    tied = f" (tied: {' = '.join(v.targets)})" if len(v.targets) > 1 else ""
    return f"{v.name} in [{_g(v.low)}, {_g(v.high)}] {u}, {v.scale} scale{tied}"


def _constraints_text(spec: DesignSpec) -> list[str]:
    c = spec.constraints
    out = []
    if c.common_gain_margin is not None:
        out.append(f"common gain margin >= {_g(c.common_gain_margin)}")
    if c.min_damping is not None:
        out.append(f"smallest damping ratio >= {_g(c.min_damping)}")
    if c.spectral_abscissa is not None:
        out.append(f"spectral abscissa <= {_g(c.spectral_abscissa)} rad/s")
    if c.delay_max is not None:
        out.append(f"stable for every channel delay in [0, {_g(1e3 * c.delay_max)} ms]")
    if c.Ke_max is not None:
        out.append(f"stable in contact with any Ke in [0, {_g(c.Ke_max)}] N/m")
    if c.max_drag is not None:
        out.append(f"slew drag <= {_g(c.max_drag)} N·s/m")
    if c.max_mass is not None:
        out.append(f"apparent mass <= {_g(c.max_mass)} kg")
    if c.llewellyn:
        out.append("Llewellyn absolute stability")
    if c.Ts_min is not None:
        out.append(f"sample period >= {_g(1e3 * c.Ts_min)} ms (the computer's fastest)")
    return out or ["stability only"]


def describe_problem(spec: DesignSpec) -> list[str]:
    """The problem in a few lines: system, channel, variables, constraints, scenarios."""
    system = spec.scenarios[0].system
    lines = [
        f"system: {'teleoperator' if isinstance(system, Teleoperator) else 'effector'}; "
        f"parameters: {_param_changes(system)}",
        f"channel: {_channel_text(system)}",
        "variables: " + "; ".join(_variable_text(system, v) for v in spec.variables),
    ]
    if spec.sample_period is not None:
        sp = spec.sample_period
        lines[-1] += (f"; Ts in [{_g(1e3 * sp.low)}, {_g(1e3 * sp.high)}] ms, log scale (the "
                      "controller's sample period)")
    if spec.force_reflection is not None:
        lines.append(f"force reflection: slave.Kp = {_g(spec.force_reflection)} × master.Kp")
    fixed = {k: v for k, v in spec.base_gains.items()
             if v and not any(k in var.targets for var in spec.variables)}
    if fixed:
        lines.append("fixed gains: " + ", ".join(f"{k} = {_g(v)} {_unit(system, k)}" for k, v in fixed.items()))
    lines.append("objectives: " + ", ".join(
        f"{'maximize' if SENSE[o] == 'max' else 'minimize'} {o} ({OBJECTIVE_UNITS[o]})"
        for o in spec.objectives))
    lines.append("constraints: " + "; ".join(_constraints_text(spec)))
    if len(spec.scenarios) > 1:
        lines.append("scenarios (each must meet every constraint): nominal, "
                     + ", ".join(s.name for s in spec.scenarios[1:]))
    return lines


_GAIN_DIGITS = 6  # significant digits of a printed gain


def _ordered(spec: DesignSpec, gains: Mapping[str, float]) -> list[tuple[str, float]]:
    """``gains`` in the system's order (``master.Kp``, ``master.Kf``, …), each below the
    rounding of its variable's range printed as 0.

    A variable's bounds set its scale: printed to :data:`_GAIN_DIGITS` significant digits, a
    value of the size of its upper bound moves in steps of ``10^(floor(log10 |high|) − 5)``; a
    value smaller than half a step (``4.01196e-27`` V/N in a box up to 0.1 V/N: an optimizer's
    zero) is shown as 0. The JSON keeps the exact value."""
    order = {n: i for i, n in enumerate(spec.scenarios[0].system.gain_names)}
    floor: dict[str, float] = {}
    for v in spec.variables:
        top = max(abs(v.low), abs(v.high))
        if top > 0 and math.isfinite(top):
            for t in v.targets:
                floor[t] = 0.5 * 10.0 ** (math.floor(math.log10(top)) - _GAIN_DIGITS + 1)
    shown = [(k, 0.0 if abs(x) < floor.get(k, 0.0) else x) for k, x in gains.items()]
    return sorted(shown, key=lambda kv: order.get(kv[0], len(order)))


def _constraint_row(c: ConstraintValue) -> tuple[str, str, str, str]:
    if c.name == "stable":
        value = f"rightmost root at {_g(-c.value)} rad/s"
        limit = "< 0 rad/s"
    elif c.name in ("delay_max", "Ts_min"):
        value, limit = f"{_g(1e3 * c.value)} ms", f"{c.sense} {_g(1e3 * c.limit)} ms"
    else:
        u = "" if c.unit == "1" else c.unit
        value, limit = f"{_g(c.value)} {u}".strip(), f"{c.sense} {_g(c.limit)} {u}".strip()
    verdict = ("ok" if c.satisfied else "FAILS") + (", active" if c.active else "")
    return _CONSTRAINT_TEXT.get(c.name, c.name), value, limit, verdict


def _roots_text(roots: np.ndarray, count: int = 8) -> str:
    shown = []
    for r in roots[:count]:
        if abs(r.imag) <= 1e-9 * max(abs(r), 1.0):
            shown.append(_g(r.real))
        elif r.imag > 0:
            shown.append(f"{_g(r.real)} ± {_g(r.imag)}j")
    return ", ".join(shown)


def _margin_lines(v: Verification) -> list[str]:
    m = v.margins
    if m is None:
        return [f"spectral abscissa {_g(v.spectral_abscissa)} rad/s; the other margins were not "
                "computed (their constraints are checked above)", _contact_line(v)]
    lines = [
        f"spectral abscissa {_g(m.spectral_abscissa)} rad/s; smallest damping ratio "
        f"{_g(m.min_damping, 3)} (of the {v.roots.size} rightmost roots)",
    ]
    if m.common is not None:
        cg = m.common.upper_ratio
        note = (f" (searched to {_g(m.common.searched_ratio)}×)"
                if m.common.searched_ratio is not None and cg is not None and math.isinf(cg) else "")
        lines.append(f"common gain margin {_g(cg)}{note}: every gain may grow by this factor")
    gm = []
    for name, g in m.gain_margins.items():
        up = g.upper_ratio
        if up is not None and math.isinf(up) and g.searched_ratio is not None:
            gm.append(f"{name} > {_g(g.searched_ratio)}× (searched)")
        else:
            gm.append(f"{name} {_g(up)}×")
    if gm:
        lines.append("gain margins: " + ", ".join(gm))
    if m.delay_applicable:
        if m.delay_margin is None:
            lines.append("delay margin: no extra channel delay destabilizes")
        else:
            lines.append(f"delay margin: {_g(1e3 * m.delay_margin)} ms of extra delay in both "
                         f"channels (crossing at {_g(m.delay_omega)} rad/s)")
    return lines + [_contact_line(v)]


def _contact_line(v: Verification) -> str:
    cr = v.contact
    iv = ", ".join(f"[{_g(a)}, {_g(b)})" for a, b in cr.stable_intervals) or "none"
    if cr.critical_Ke is not None:
        crit = f"{_g(cr.critical_Ke)} N/m"
    elif math.isinf(cr.searched_to):
        crit = "none"
    else:
        crit = f"none up to {_g(cr.searched_to)} N/m (searched)"
    return f"contact range: stable for {cr.vary} in {iv} N/m; smallest destabilizing Ke: {crit}"


def _slew_lines(v: Verification) -> list[str]:
    s = v.slew
    if s is None:
        return ["slew: not simulated (no operator port that moves)"]
    st = s.settings
    return [
        f"slew at {_g(st.speed)} m/s (hand {_g(st.hand_stiffness)} N/m, {_g(st.hand_damping)} "
        f"N·s/m; quintic ramps of {_g(st.ramp)} s, cruise {_g(st.cruise, 3)} s, hold "
        f"{_g(st.hold, 3)} s): peak operator force {_g(s.peak_force, 4)} N",
        f"  at cruise: F_h {_g(s.cruise_force, 4)} N = spring k_fs·x_h {_g(s.spring_force, 4)} N "
        f"+ drag {_g(s.cruise_force - s.spring_force, 4)} N at {_g(s.cruise_speed, 4)} m/s -> "
        f"{_g(s.drag_measured)} N·s/m measured against b_fs = {_g(s.drag_predicted)} N·s/m "
        f"({_g(100 * s.drag_error, 2)} % apart)",
        f"  tracking error x_h − x_e: peak {_g(1e3 * s.peak_tracking_error, 3)} mm, at cruise "
        f"{_g(1e3 * s.cruise_tracking_error, 3)} mm, at rest {_g(1e3 * s.final_tracking_error, 3)} mm"
        f"; {'bounded' if s.bounded else 'UNBOUNDED'}, {'settled' if s.settled else 'NOT settled'}",
    ]


def _wall_lines(v: Verification) -> list[str]:
    w = v.wall
    if w is None:
        return ["wall strike: not simulated (no slave load that moves)"]
    st = w.settings
    if w.wall_position == 0.0 and w.contact_time == 0.0:  # a digital law: held on the wall
        head = (f"wall contact ({_g(st.stiffness)} N/m, {_g(st.damping)} N·s/m, the slave "
                f"held on it from the start; operator {_g(st.forces[0])} N then "
                f"{_g(st.forces[1])} N, hold {_g(st.hold, 3)} s):")
    else:
        head = (f"wall strike ({_g(st.stiffness)} N/m, {_g(st.damping)} N·s/m, "
                f"{_g(1e3 * w.wall_position)} mm away; operator {_g(st.forces[0])} N then "
                f"{_g(st.forces[1])} N, hold {_g(st.hold, 3)} s):")
    if not w.contact:
        return [head, "  the slave never reached the wall"]
    settle = "does not settle" if w.settling_time is None else f"settles in {_g(w.settling_time, 3)} s"
    if w.wall_position == 0.0 and w.contact_time == 0.0:  # held on the wall: no strike
        first = f"  peak wall force {_g(w.peak_force, 4)} N, {settle} (5 % band)"
    else:
        first = (f"  strike at {_g(w.strike_speed, 3)} m/s, peak wall force "
                 f"{_g(w.peak_force, 4)} N, {w.bounces} bounce(s), {settle} (5 % band)")
    return [
        head,
        first,
        f"  steady wall force {_g(w.steady_wall_force[0], 4)} N and {_g(w.steady_wall_force[1], 4)}"
        f" N (ratio {_g(w.steady_ratio, 4)} to the operator's force; the springs to ground take "
        f"the rest)",
        f"  force reflection ΔF_wall/ΔF_h {_g(w.incremental_ratio)} measured against "
        f"{_g(w.predicted_ratio)} static ({_g(100 * w.ratio_error, 2)} % apart); "
        f"wall stiffness {'inside' if w.in_contact_range else 'OUTSIDE'} the stable contact "
        f"range; {'bounded' if w.bounded else 'UNBOUNDED'}, {'settled' if w.settled else 'NOT settled'}",
    ]


def _has_delay(spec: DesignSpec) -> bool:
    """Whether the continuous law meets an exact delay (a digital law holds it in memory)."""
    system = spec.scenarios[0].system
    if getattr(system, "digital", False):
        return False
    return bool(system.closed_loop(spec.base_gains).has_delay)


def _sim_heading(spec: DesignSpec) -> str:
    system = spec.scenarios[0].system
    if getattr(system, "digital", False):
        return (f"nominal system, the continuous plant with the law at Ts = "
                f"{_g(system.controller.Ts)} s")
    return "nominal system, " + ("exact delays" if _has_delay(spec) else "no pure delay")


def _front_line(front: Front) -> str:
    units = " · ".join(f"({OBJECTIVE_UNITS[o]})" for o in front.objectives)
    return (f"front: method {front.method}, {len(front.points)} points, status "
            f"{front.status.value}, {front.evaluations} model evaluations, {_g(front.seconds, 3)} s"
            f", hypervolume {_g(front.hypervolume)} {units}")


def _verdict(v: Verification) -> list[str]:
    if v.verified:
        return ["VERIFIED: every constraint held in the independent check (every scenario), the "
                "roots are stable, and both simulations stayed bounded and settled, with the drag "
                "and force reflection they show matching the series values."]
    return ["NOT VERIFIED:"] + [f"  - {i}" for i in v.issues]


def format_design(
    result: DesignResult,
    spec: DesignSpec,
    *,
    title: str | None = None,
    source: str | None = None,
    note: Sequence[str] = (),
) -> str:
    """The plain-text summary of a design (every number with its unit).

    Parameters
    ----------
    result
        From :func:`~teleop_design.synthesis.api.design`.
    spec
        Its problem.
    title, source
        A heading and the problem file it came from.
    note
        Lines printed after the heading (e.g. the defaults of the default problem).
    """
    lines = []
    if title or source:
        lines.append(f"{title or ''}{f'  ({source})' if source else ''}".strip())
    lines += list(note)
    system = spec.scenarios[0].system
    if spec.sample_period is not None and result.sample_period is not None:
        run = result.verified_spec.scenarios[0].system  # type: ignore[union-attr]
        lines.append(f"controller: digital, sample period designed; the recommendation runs "
                     f"at {run.sampled_loop({}).describe()}")
    elif getattr(system, "digital", False):
        lines.append(f"controller: digital, {system.sampled_loop({}).describe()}")
    lines.append(_front_line(result.front))
    if result.front.message:
        lines.append(f"  {result.front.message}")
    if result.front.extra.get("digital"):
        lines.append(f"  {result.front.extra['digital']}")
    rec = result.recommendation
    lines.append(f"recommendation: {rec.message}")
    v = result.verification
    if rec.point is None or v is None:
        return "\n".join(lines)
    lines.append("gains:")
    system = spec.scenarios[0].system
    lines += [f"  {k:<10} = {_g(x, 6)} {_unit(system, k)}" for k, x in _ordered(spec, v.gains)]
    lines.append("achieved (nominal):")
    lines += [
        f"  intersystem_stiffness   {_g(v.intersystem_stiffness)} N/m",
        f"  drag                    {_g(v.drag)} N·s/m (slew drag b_fs)",
        f"  mass                    {_g(v.mass)} kg (apparent mass m_fs)",
        f"  free_stiffness          {_g(v.free_stiffness)} N/m (residual spring k_fs)",
        f"  force_reflection_ratio  {_g(v.force_reflection_ratio)}",
    ]
    lines.append("constraints (worst scenario, independent check):")
    for c in v.evaluation.constraints:
        text, value, limit, verdict = _constraint_row(c)
        where = "" if c.scenario == "nominal" else f" [{c.scenario}]"
        lines.append(f"  {text}: {value} ({limit}) {verdict}{where}")
    lines.append("margins:")
    lines += [f"  {x}" for x in _margin_lines(v)]
    what = ("rightmost poles of the sampled-data loop, z mapped to s = ln z / Ts" if getattr(
        spec.scenarios[0].system, "digital", False) else "rightmost roots")
    lines.append(f"{what} (rad/s): {_roots_text(v.roots)}")
    lines.append(f"simulations ({_sim_heading(result.verified_spec or spec)}):")
    lines += [f"  {x}" for x in _slew_lines(v) + _wall_lines(v)]
    lines += _verdict(v)
    return "\n".join(lines)


# --------------------------------------------------------------------------- Markdown


def design_markdown(
    result: DesignResult,
    spec: DesignSpec,
    *,
    title: str,
    source: str,
    figures: Mapping[str, str] | None = None,
    note: Sequence[str] = (),
) -> str:
    """The Markdown report of a design.

    Parameters
    ----------
    figures
        Figure key (``"front"``, ``"impedance"``, ``"slew"``, ``"wall"``, ``"locus:<name>"``)
        -> image file name relative to the report.
    note
        Lines set under the title (e.g. the defaults of the default problem).
    """
    files = dict(figures or {})
    front, rec, v = result.front, result.recommendation, result.verification
    system = spec.scenarios[0].system
    L = [f"# Design: {title}", "", f"Problem: `{source}`. teleop-design {__version__}. SI units "
         f"throughout ({_units_sentence(system)}).", ""]
    L += [f"> {x}" for x in note] + ([""] if note else [])
    L += ["## Problem", ""] + [f"- {x}" for x in describe_problem(spec)] + [""]
    L += ["## Verdict", ""]
    if v is None:
        L += [f"No design recommended: {rec.message}.", ""]
    else:
        L += _verdict(v) + [""]
    L += ["## Pareto front", "", _front_line(front) + ".", ""]
    if front.message:
        L += [front.message, ""]
    if "front" in files:
        L += [f"![Pareto front]({files['front']})", ""]
    if front.points:
        names = [var.name for var in spec.variables]
        over = front.over_sample_period
        header = ["#", *[f"{n} ({_unit(system, var.targets[0])})" for n, var in zip(names, spec.variables)],
                  *(["Ts (ms)"] if over else []),
                  *[f"{o} ({OBJECTIVE_UNITS[o]})" for o in front.objectives], "active"]
        rows = []
        for i, p in enumerate(front.points):
            mark = " ★" if rec.index == i else ""
            rows.append([f"{i + 1}{mark}", *[_g(p.gains[var.targets[0]], 5) for var in spec.variables],
                         *([_g(1e3 * p.sample_period, 4)] if over and p.sample_period else []),
                         *[_g(p.objectives[o]) for o in front.objectives],
                         ", ".join(p.active) or "—"])
        L += _table(header, rows)
    L += ["## Recommendation", "", rec.message[0].upper() + rec.message[1:] + ".", ""]
    if v is None:
        return "\n".join(L)
    L += _table(["gain", "value", "unit"], [[k, _g(x, 6), _unit(system, k)] for k, x in _ordered(spec, v.gains)])
    L += ["### Achieved (nominal system)", ""]
    L += _table(["criterion", "value", "unit"], [
        ["intersystem_stiffness", _g(v.intersystem_stiffness), "N/m"],
        ["drag (slew drag b_fs)", _g(v.drag), "N·s/m"],
        ["mass (apparent mass m_fs)", _g(v.mass), "kg"],
        ["free_stiffness (residual spring k_fs)", _g(v.free_stiffness), "N/m"],
        ["force_reflection_ratio", _g(v.force_reflection_ratio), "1"],
    ])
    L += ["### Constraints (independent check, worst scenario)", ""]
    L += _table(["constraint", "value", "limit", "verdict", "scenario"],
                [[*_constraint_row(c), c.scenario] for c in v.evaluation.constraints])
    L += ["### Margins and contact range", ""] + [f"- {x}" for x in _margin_lines(v)] + [""]
    what = ("Rightmost poles of the sampled-data loop (rad/s, z mapped to s = ln z / Ts)"
            if getattr(spec.scenarios[0].system, "digital", False) else
            f"Rightmost characteristic roots (rad/s{', exact delays' if _has_delay(spec) else ''})")
    L += [f"{what}: {_roots_text(v.roots, 12)}.", ""]
    loci = [k for k in files if k.startswith("locus:")]
    if loci:
        L += ["### Root loci at the recommendation", "",
              "Each design variable swept over its bounds with the others at the recommendation; "
              "the stars are the recommended roots.", ""]
        L += [f"![root locus along {k[6:]}]({files[k]})" for k in loci] + [""]
    if "impedance" in files:
        L += ["### Impedance and hybrid parameters", "",
              f"![impedance]({files['impedance']})", ""]
    L += [f"## Simulations ({_sim_heading(result.verified_spec or spec)})", ""]
    L += [f"- {x.strip()}" for x in _slew_lines(v)] + [""]
    if "slew" in files:
        L += [f"![slew]({files['slew']})", ""]
    L += [f"- {x.strip()}" for x in _wall_lines(v)] + [""]
    if "wall" in files:
        L += [f"![wall strike]({files['wall']})", ""]
    L += ["The slew drag is measured as (F_h − k_fs x_h)/v_h over the last 40 % of the cruise: at "
          "constant speed the impedance series Z(s) = k_fs + b_fs s + m_fs s² + … gives exactly "
          "F_h = k_fs x_h + b_fs v, so this is an independent check of b_fs. The force reflection is "
          "the change of the steady wall force over the change of the operator's force between "
          "the two levels.", ""]
    return "\n".join(L)


# --------------------------------------------------------------------------- figures


def write_design_report(
    result: DesignResult,
    spec: DesignSpec,
    out_dir: Path,
    *,
    title: str,
    source: str,
    note: Sequence[str] = (),
    data: ReportData | None = None,
) -> list[Path]:
    """Write the figures (PNG) and ``report.md`` of a design into ``out_dir``.

    ``data`` is what the figures show beyond ``result``
    (:func:`~teleop_design.synthesis.figures.report_data`); it is needed when a design was
    recommended (``result.verification`` set).

    Writes ``front.png`` and, when a design was recommended, ``locus_<variable>.png`` for each
    variable, ``impedance.png`` (teleoperator), ``slew.png`` and ``wall.png`` (when simulated),
    then ``report.md``; files of these names are overwritten, nothing else is touched.

    Returns
    -------
    list of Path
        The files written, the report last.

    Raises
    ------
    RequestError
        ``out_dir`` is not a directory, or ``data`` is missing for a recommended design.
    """
    from ..plots.front import plot_front

    out = Path(out_dir)
    if not out.is_dir():
        raise RequestError(f"output {str(out)!r} is not a directory")
    if result.verification is not None and data is None:
        raise RequestError("data must hold the report's loci and hybrid response "
                           "(synthesis.figures.report_data)", key="data")
    written: list[Path] = []
    files: dict[str, str] = {}

    def save(fig: object, key: str, name: str) -> None:
        path = out / name
        fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
        written.append(path)
        files[key] = name

    save(plot_front(result.front, result.recommendation, title=title), "front", "front.png")
    v = result.verification
    if v is not None and data is not None:
        _loci_figures(data, v, save)
        if data.hybrid is not None:
            from ..plots.bode import plot_impedance

            fig = plot_impedance(data.hybrid)
            fig.suptitle(f"{title}: free-space impedance and hybrid parameters at the recommendation")
            save(fig, "impedance", "impedance.png")
        from ..plots.simulation import plot_slew, plot_wall

        if v.slew is not None:
            save(plot_slew(v.slew), "slew", "slew.png")
        if v.wall is not None:
            save(plot_wall(v.wall), "wall", "wall.png")
    report = out / REPORT_NAME
    report.write_text(design_markdown(result, spec, title=title, source=source, figures=files,
                                      note=note), encoding="utf-8")
    written.append(report)
    return written


def _locus_file(variable: str) -> str:
    return "locus_" + "".join(ch if ch.isalnum() else "_" for ch in variable) + ".png"


def report_files(spec: DesignSpec) -> tuple[str, ...]:
    """Every file :func:`write_design_report` may write for ``spec``."""
    return (REPORT_NAME, "front.png", "impedance.png", "slew.png", "wall.png",
            *(_locus_file(v.name) for v in spec.variables))


def _loci_figures(data: ReportData, v: Verification, save: object) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..plots.locus import plot_locus

    for vl in data.loci:
        caption = f"root locus along {vl.locus.vary} ({vl.locus.unit}) at the recommendation"
        if vl.note:
            caption += f"; {vl.note}"
        fig = Figure(figsize=(7.0, 6.4), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        # drawn first, so that plot_locus's legend under the axes lists it too
        ax.plot(v.roots.real, v.roots.imag, "*", color="C1", ms=12, mec="k", mew=0.6, ls="none",
                zorder=5, label=f"recommended, {vl.variable} = {_g(vl.value)} {vl.locus.unit}")
        plot_locus(vl.locus, ax=ax, title=caption)
        save(fig, f"locus:{vl.variable}", _locus_file(vl.variable))  # type: ignore[operator]
