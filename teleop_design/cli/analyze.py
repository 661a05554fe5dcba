"""``teleop-design analyze``: the closed loop at the file's gains (model, poles, stability,
criteria, margins)."""

from __future__ import annotations

import argparse
from typing import Any, TextIO

from ..analysis.criteria import criteria
from ..analysis.margins import margins
from ..analysis.summaries import loop_stability
from ..errors import RequestError
from ..models.channel import Channel
from ..models.device import Device, StateSpaceDevice, Table1Device
from ..models.system import Effector, System
from ..params import PARAM_INFO, PRESETS, Params
from ..problem_file import Problem
from .output import (
    MARGIN_UNITS,
    METRIC_UNITS,
    format_analyze,
    gain_unit,
    json_ready,
    margins_json,
    pairs,
    print_json,
)
from .problem import blame, load

__all__ = ["analyze_report", "device_notes", "run", "system_summary"]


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


def _side_summary(device: Device) -> dict[str, Any]:
    """``order``, ``params``, ``params_changed`` and ``device`` of one side: a Table 1 side's
    order and parameters; a state-space side's number of states and contact load (changed:
    the nonzero ones)."""
    if isinstance(device, Table1Device):
        return {"order": device.order, "params": device.params.as_dict(),
                "params_changed": _param_changes(device.params), "device": device.describe()}
    params = {k: device.parameter(k) for k in device.parameter_names}
    return {"order": device.n_states, "params": params,
            "params_changed": {k: v for k, v in params.items() if v != 0},
            "device": device.describe()}


def controller_summary(system: System) -> dict[str, Any] | None:
    """The digital controller of ``system`` as a JSON-ready dictionary, or ``None`` for the
    continuous controller: ``Ts`` (s), ``rate`` (Hz), ``nyquist`` (rad/s), ``compute_delay``
    (s), ``velocity``, ``velocity_cutoff`` (rad/s or ``null``), ``parts`` (each command part:
    ``name``, ``delay`` in s from sampling to the actuator, ``samples`` and ``fraction`` in s,
    ``delay = samples · Ts + fraction``) and ``text`` (a sentence)."""
    c = system.controller
    if c is None:
        return None
    loop = system.sampled_loop({})
    return {
        "Ts": c.Ts, "rate": c.rate, "nyquist": c.nyquist, "compute_delay": c.compute_delay,
        "velocity": c.velocity, "velocity_cutoff": c.velocity_cutoff,
        "parts": [{"name": p.name, "delay": p.delay, "samples": p.samples,
                   "fraction": p.fraction} for p in loop.parts],
        "text": loop.describe(),
    }


def system_summary(system: System) -> dict[str, Any]:
    """The structure of ``system`` as a JSON-ready dictionary.

    Keys: ``kind``; ``order`` (effector) or ``master_order``, ``slave_order`` and
    ``channel`` (teleoperator, each direction's ``model``, ``T`` in s and Padé ``order``);
    ``params`` (every Table 1 value, per side for a teleoperator) and ``params_changed``
    (those differing from the ``paper`` preset); ``device`` (effector) or ``devices`` (per
    side): the device's :meth:`~teleop_design.models.Device.describe`. A state-space side's
    order is its number of states and its ``params`` its contact load ``Ke``, ``B6``, ``M6``
    (changed: the nonzero ones). ``controller``: :func:`controller_summary` (``null`` for
    the continuous controller).
    """
    if isinstance(system, Effector):
        return {"kind": "effector", **_side_summary(system.device),
                "controller": controller_summary(system)}
    sides = {s: _side_summary(system.device(s)) for s in ("master", "slave")}
    return {
        "kind": "teleoperator",
        "controller": controller_summary(system),
        "master_order": sides["master"]["order"],
        "slave_order": sides["slave"]["order"],
        "channel": {
            "to_slave": _channel_summary(system.to_slave),
            "to_master": _channel_summary(system.to_master),
        },
        "params": {s: sides[s]["params"] for s in sides},
        "params_changed": {s: sides[s]["params_changed"] for s in sides},
        "devices": {s: sides[s]["device"] for s in sides},
    }


def _complex_text(z: complex) -> str:
    if z.imag == 0:
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.6g}j"


def device_notes(system: System) -> list[str]:
    """One note per side whose device has open-loop modes no gain can move
    (:meth:`~teleop_design.models.StateSpaceDevice.unseen_modes`)."""
    devices = ({"device": system.device} if isinstance(system, Effector) else
               {s: system.device(s) for s in ("master", "slave")})
    notes = []
    for side, dev in devices.items():
        modes = dev.unseen_modes() if isinstance(dev, StateSpaceDevice) else ()
        if not modes:
            continue
        # a complex pair once, by its upper member
        shown = [z for z in modes if z.imag >= 0]
        where = ", ".join(_complex_text(z) + ("" if z.imag == 0 else " (and its conjugate)")
                          for z in shown)
        many = len(shown) > 1
        notes.append(
            f"{side}: open-loop mode{'s' if many else ''} at s = {where} rad/s "
            f"{'are' if many else 'is'} not seen by the controller (unobservable from "
            "position/velocity/force) or not moved by the command: no gain can stabilize "
            f"{'them' if many else 'it'}")
    return notes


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
    (the largest real part of the poles, rad/s: negative is stable), ``condition`` (largest
    eigenvalue condition number), ``metrics``
    (:func:`teleop_design.analysis.criteria.criteria`; a criterion that is not applicable is
    ``null`` with its reason in ``metrics.not_applicable``), ``margins`` (:func:`margins_json`;
    ``null`` when every gain is zero), ``notes`` (what the analysis cannot change, see
    :func:`device_notes`) and ``units``. With an exact delay (``delay: true``)
    the poles are the ``order`` rightmost characteristic roots of the delay system and the
    spectral abscissa is that system's (:func:`teleop_design.analysis.summaries.loop_stability`).
    Under a digital controller (``system.controller``) the poles are the sampled-data loop's
    (``z`` mapped back to ``s = ln z / Ts``; the rightmost ``order`` of them, ``memory``
    naming the controller's states besides the plant's), ``spectral_radius`` is the largest
    ``|z|`` (below 1 is stable; ``null`` for a continuous controller).

    Raises
    ------
    ProblemFileError
        The loop's algebraic part is singular at these gains, or an analysis cannot be posed.
    """
    digital = problem.system.digital
    loop = (problem.system.sampled_loop(problem.gains) if digital
            else problem.system.closed_loop(problem.gains))
    try:
        st = loop_stability(loop)
        metrics = criteria(problem.system, problem.gains).as_dict()
        marg = margins(problem.system, problem.gains) if any(loop.gains.values()) else None
    except RequestError as exc:
        raise blame(problem, exc, "gains") from None
    n = loop.n_plant if digital else loop.n_dynamic
    return {
        "title": problem.title,
        "source": problem.source,
        "system": system_summary(problem.system),
        "notes": device_notes(problem.system),
        "states": [{"name": s.name, "unit": s.unit} for s in loop.states[:n]],
        "algebraic": ([] if digital else
                      [{"name": s.name, "unit": s.unit} for s in loop.states[n:]]),
        "gains": {k: float(v) for k, v in loop.gains.items()},
        "order": n,
        "memory": ([{"name": s.name, "unit": s.unit} for s in loop.states[n:]]
                   if digital else []),
        "spectral_radius": st.spectral_radius,
        "delay": st.delay,
        "stable": st.stable,
        "stability": st.stability,
        "stability_reason": st.reason,
        "spectral_abscissa": st.spectral_abscissa,
        "poles": pairs(st.poles),
        "natural_frequency": [float(x) for x in st.natural_frequency],
        "damping": [float(z) for z in st.damping],
        "condition": st.condition,
        "metrics": json_ready(metrics),
        "margins": None if marg is None else margins_json(marg),
        "units": {
            "gains": {k: gain_unit(k, problem.system) for k in loop.gains},
            "poles": "rad/s",
            "natural_frequency": "rad/s",
            "damping": "1",
            "spectral_abscissa": "rad/s",
            "spectral_radius": "1",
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



