"""Design under a digital controller (``docs/digital.md``).

Every design method works on a problem whose system has a
:class:`~teleop_design.models.DigitalController`:

1. **Proposals.** The method runs on the problem's *continuous counterpart* (the same devices,
   channels, scenarios and constraints with the continuous law): its machinery (the
   low-frequency port series, the exact-delay roots, IPOPT, the LMIs) is that of a continuous
   loop.
2. **Exact evaluation.** Each proposed design is evaluated in the sampled-data loop
   (:func:`scenario_constraints`: the unit-circle spectrum, the exact unit-circle crossings of
   the common gain scale, the sampled delay margin and contact range, the fundamental
   free-space impedance at ``s = 0``): nothing of the continuous counterpart is kept.
3. **Pull-back.** A design the sampled loop does not accept is moved along the ray of its
   variables toward zero (each variable at least its lower bound) to the largest scale that
   meets every constraint, found by halving and then bisection to 0.1 % of the scale; a
   design no scale down to 2^-10 rescues is dropped.

The front is the non-dominated set of the accepted designs, each with its exact sampled-data
objectives and constraint values. The method is thus exact in what it reports and
approximate only in where it looks: at a slow rate the continuous counterpart's front lies
beyond the sampled one and the pull-back does the work.

:func:`~teleop_design.synthesis.verification.verify` checks one design with the controller running at
``Ts``: the sampled-data spectrum, every constraint, the margins, the contact range, and two
time simulations of the continuous plant with the law at ``Ts``
(:func:`~teleop_design.analysis.sampled.simulate.simulate_sampled`): the slew in free space
(the hand a spring and damper on the handle, its reference the slew) and the slave pressed
against the wall. Under a digital controller the wall trial holds the slave on the wall from
the start (a bilateral contact): the unilateral strike needs a switching law the sampled-data
simulation does not take yet.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..analysis.criteria import contact_range, free_space_impedance, static_contact
from ..analysis.sampled.margins import (
    common_gain_margin_sampled,
    delay_margin_sampled,
)
from ..analysis.sampled.simulate import simulate_sampled
from ..analysis.sampled.stability import sampled_spectrum
from ..analysis.twoport import llewellyn
from ..errors import RequestError
from ..models.channel import Channel
from ..models.system import System, Teleoperator
from .result import ConstraintValue, Evaluation
from .spec import OBJECTIVE_UNITS, DesignSpec, Scenario
from .values import _cv, objectives

__all__ = ["accept_proposals", "at_sample_period", "continuous_counterpart", "feasible",
           "is_digital",
           "scenario_constraints", "slew_trial_digital", "wall_trial_digital"]

_PULL_HALVINGS = 10  # the smallest scale tried is 2^-10
_PULL_RTOL = 1e-3  # bisection of the scale to 0.1 % of it: the constraint that stops the ray
# then lies within evaluate's activity tolerance (values._ACTIVE_RTOL) of its bound
_CONTACT_SEARCH = 2.0  # as evaluate: the critical Ke searched to twice Ke_max


def is_digital(spec: DesignSpec) -> bool:
    """Whether the problem's system has a digital controller."""
    return bool(getattr(spec.scenarios[0].system, "digital", False))


def continuous_counterpart(spec: DesignSpec) -> DesignSpec:
    """The same problem with the continuous law in every scenario (without ``Ts_min``, which
    bounds a sample period, nor the sample period as a variable: a front over it proposes on
    the counterpart's front of stiffness against drag)."""
    objectives = spec.objectives
    if spec.sample_period is not None:
        objectives = ("intersystem_stiffness", "drag")
    return replace(spec, scenarios=tuple(
        Scenario(sc.name, sc.system.with_controller(None)) for sc in spec.scenarios),
        constraints=replace(spec.constraints, Ts_min=None), sample_period=None,
        objectives=objectives)


def at_sample_period(spec: DesignSpec, Ts: float) -> DesignSpec:
    """The problem with its digital controller at sample period ``Ts`` (s) in every scenario,
    the computation delay the same fraction of the period
    (:meth:`~teleop_design.models.DigitalController.at_period`). A problem whose sample period
    is a variable becomes the fixed-rate problem of stiffness against drag at ``Ts``.

    Raises
    ------
    RequestError
        A scenario without a digital controller (``key="controller"``), or ``Ts`` outside
        its range (``key="controller.Ts"``).
    """
    scenarios = []
    for sc in spec.scenarios:
        controller = getattr(sc.system, "controller", None)
        if controller is None:
            raise RequestError(f"scenario {sc.name!r} has no digital controller to run at "
                               f"Ts = {Ts:g} s", key="controller")
        scenarios.append(Scenario(sc.name, sc.system.with_controller(controller.at_period(Ts))))
    objectives = spec.objectives
    if spec.sample_period is not None:
        objectives = ("intersystem_stiffness", "drag")
    return replace(spec, scenarios=tuple(scenarios), sample_period=None, objectives=objectives)


# --------------------------------------------------------------------------- evaluation


class _Violated(Exception):
    """A constraint failed where only feasibility was asked (:func:`feasible`)."""


def scenario_constraints(
    spec: DesignSpec, system: System, gains: Mapping[str, float],
    cv: Callable[..., ConstraintValue], keep: dict[str, Any] | None = None,
    *, first_failure: bool = False,
) -> list[ConstraintValue]:
    """Every constraint of ``spec`` in one digital scenario at ``gains`` (the counterpart of
    :func:`~teleop_design.synthesis.evaluate.evaluate`'s continuous scenario).

    ``stable`` is the decay rate ``−ln ρ / Ts`` of the sampled-data loop (``ρ`` its spectral
    radius; 0 where the unit-circle decision is undecided); the smallest damping is over the
    ``n`` rightmost poles mapped back to ``s`` (``n`` the plant's order: the controller's
    memory adds poles near ``z = 0`` that are not modes of the mechanism), the common gain
    margin from the exact unit-circle crossings of the common scale, the delay range from the
    sampled delay margin of the system without its channel delay, the contact range by
    continuation in ``Ke``, drag and mass from the fundamental free-space impedance.

    With ``first_failure`` the constraints are computed cheapest first, the first one that
    fails raises :class:`_Violated` (what :func:`feasible` asks), and the delay and contact
    ranges are searched only up to their requirement (an unbounded value above it meets it).
    """
    c = spec.constraints
    if first_failure:
        inner = cv

        def cv(*args: Any, **kw: Any) -> ConstraintValue:  # type: ignore[no-redef]
            value = inner(*args, **kw)
            if not value.satisfied:
                raise _Violated(value.name)
            return value

    out = []
    if c.Ts_min is not None:  # the computer's limit: not a function of the gains
        out.append(cv("Ts_min", float(system.controller.Ts), c.Ts_min, ">=", "s"))  # type: ignore[union-attr]
    sp = sampled_spectrum(system, gains)
    if keep is not None:
        keep["spectrum"] = sp
    sa = float(sp.spectral_abscissa)
    decided = sp.stability != "undecided"
    out.append(cv("stable", -sa if decided else min(-sa, 0.0), 0.0, ">=", "rad/s"))
    stable = bool(sp.stable)
    if c.spectral_abscissa is not None:
        out.append(cv("spectral_abscissa", sa, c.spectral_abscissa, "<=", "rad/s"))
    if c.min_damping is not None:
        out.append(cv("min_damping", _min_damping(sp.poles, _order(system)), c.min_damping,
                      ">=", "1"))
    if c.max_drag is not None or c.max_mass is not None:
        z = free_space_impedance(system, gains)
        if c.max_drag is not None:
            out.append(cv("max_drag", z.drag, c.max_drag, "<=", OBJECTIVE_UNITS["drag"]))
        if c.max_mass is not None:
            out.append(cv("max_mass", z.mass, c.max_mass, "<=", OBJECTIVE_UNITS["mass"]))
    if c.common_gain_margin is not None:
        top = max(2.0 * c.common_gain_margin, 2.0)
        value = 0.0
        if stable:
            gm = common_gain_margin_sampled(system, gains)
            value = math.inf if gm.upper_ratio is None else float(gm.upper_ratio)
            if math.isfinite(value) and gm.upper_ratio is not None and value > top:
                value = math.inf
        out.append(cv("common_gain_margin", value, c.common_gain_margin, ">=", "1",
                      searched_to=top))
    if c.delay_max is not None and isinstance(system, Teleoperator):
        value = 0.0
        if stable:
            bare = system.with_channels(Channel())
            # feasibility needs the delays up to delay_max only; the value, twice that
            reach = (1.0 + 1e-9) * c.delay_max if first_failure else 2.0 * c.delay_max
            dm = delay_margin_sampled(bare, gains, search=reach)
            value = math.inf if dm.margin is None else float(dm.margin)
        # the scan reaches its top only: "none up to there", not "none at all"
        out.append(cv("delay_max", value, c.delay_max, ">=", "s",
                      searched_to=(1.0 + 1e-9) * c.delay_max if first_failure
                      else 2.0 * c.delay_max))
    if c.Ke_max is not None:
        value = 0.0
        if stable:
            reach = (1.0 + 1e-9) * c.Ke_max if first_failure else _CONTACT_SEARCH * c.Ke_max
            cr = contact_range(system, gains, Ke_max=reach)
            if keep is not None and not first_failure:
                keep["contact"] = (_CONTACT_SEARCH * c.Ke_max, cr)
            value = math.inf if cr.critical_Ke is None else float(cr.critical_Ke)
        out.append(cv("Ke_max", value, c.Ke_max, ">=", "N/m",
                      searched_to=_CONTACT_SEARCH * c.Ke_max))
    if c.min_force_reflection is not None or c.max_force_reflection is not None:
        try:
            ratio = static_contact(system, gains).force_reflection_ratio
        except RequestError:
            ratio = None
        ratio = math.nan if ratio is None else float(ratio)
        if c.min_force_reflection is not None:
            out.append(cv("min_force_reflection", ratio, c.min_force_reflection, ">=", "1"))
        if c.max_force_reflection is not None:
            out.append(cv("max_force_reflection", ratio, c.max_force_reflection, "<=", "1"))
    if c.llewellyn:
        ll = llewellyn(system, gains)
        out.append(ConstraintValue("llewellyn", float(ll.worst_value), 1.0, ">=", bool(ll.holds),
                                   False, "1"))
    return out


def feasible(spec: DesignSpec, gains: Mapping[str, float]) -> bool:
    """Whether ``gains`` meet every constraint in every scenario (and give finite
    objectives), stopping at the first that fails: what the pull-back asks of each scale."""
    return _first_failure(spec, gains) is None


def _first_failure(spec: DesignSpec, gains: Mapping[str, float]) -> str | None:
    """The first constraint that fails at ``gains`` (``"objectives"`` where an objective is
    not finite or cannot be computed), or ``None`` where every one holds."""
    try:
        for sc in spec.scenarios:
            scenario_constraints(spec, sc.system, gains, _cv, first_failure=True)
        objs = objectives(spec.scenarios[0].system, gains, tuple(spec.objectives))
    except _Violated as exc:
        return str(exc)
    except RequestError:
        return "objectives"
    return None if all(math.isfinite(v) for v in objs.values()) else "objectives"


def _order(system: System) -> int:
    return int(system.sampled_loop({}).n_plant)


def _min_damping(poles: np.ndarray, n: int) -> float:
    p = np.asarray(poles, complex)
    p = p[np.isfinite(p)]
    p = p[np.lexsort((p.imag, -p.real))][:n]
    p = p[np.abs(p.imag) > 1e-9 * np.maximum(np.abs(p), 1.0)]
    return float(np.min(-p.real / np.abs(p))) if p.size else 1.0


# --------------------------------------------------------------------------- the front


def accept_proposals(
    spec: DesignSpec, proposed: Sequence[Mapping[str, float]],
    evaluate: Callable[[DesignSpec, Mapping[str, float]], Evaluation],
    progress: Callable[[float], None] | None = None,
) -> tuple[list[Evaluation], int, int]:
    """Each design proposed on the continuous counterpart, evaluated exactly in the
    sampled-data loop and pulled back along its ray where it fails (the module docstring):
    the accepted evaluations, how many were pulled back, and the model evaluations made.
    ``evaluate`` is :func:`~teleop_design.synthesis.evaluate.evaluate` (passed in: the
    evaluation dispatches here for a digital scenario)."""
    evaluations: list[Evaluation] = []
    count = 0
    pulled = 0
    for i, gains in enumerate(proposed):
        g = dict(gains)
        count += 1
        binding = _first_failure(spec, g)
        if binding is None:
            ev: Evaluation | None = evaluate(spec, g)
            count += 1
        else:
            ev, used = _pull_back(spec, g, evaluate, binding)
            count += used
            pulled += ev is not None
        if ev is not None:
            evaluations.append(ev)
        if progress is not None:
            progress((i + 1) / len(proposed))
    return evaluations, pulled, count


def _margin_guess(spec: DesignSpec, gains: Mapping[str, float]) -> float | None:
    """``0.98 · margin / need`` where the nominal common gain margin falls short of the
    requirement (scaling every gain by it would just meet it), else ``None``."""
    need = spec.constraints.common_gain_margin
    if need is None:
        return None
    try:
        if not sampled_spectrum(spec.scenarios[0].system, gains).stable:
            return None
        gm = common_gain_margin_sampled(spec.scenarios[0].system, gains).upper_ratio
    except RequestError:
        return None
    if gm is None or not math.isfinite(gm) or gm >= need:
        return None
    return float(np.clip(0.98 * gm / need, 2.0 ** -_PULL_HALVINGS, 0.99))


def _pull_back(spec: DesignSpec, gains: Mapping[str, float],
               evaluate: Callable[[DesignSpec, Mapping[str, float]], Evaluation],
               binding: str) -> tuple[Evaluation | None, int]:
    """The design on the ray of ``gains``' variables at the largest scale in ``(0, 1)`` that
    meets every constraint, and the feasibility checks it took; ``None`` where no scale down
    to ``2^-10`` does. ``binding`` is the constraint that fails at the proposal itself. Each
    scale is checked by :func:`feasible` (the first failing constraint ends it); the one kept
    is evaluated in full."""
    values = {v.name: float(gains[v.targets[0]]) for v in spec.variables}

    def at(scale: float) -> dict[str, float]:
        vals = {v.name: max(v.low, min(v.high, scale * values[v.name]))
                for v in spec.variables}
        return spec.gains(vals)

    used = 0
    hi, lo = 1.0, None
    # a first guess where the common gain margin binds: the gains scaled by margin / need
    first = _margin_guess(spec, gains)
    if first is not None:
        used += 1
        why = _first_failure(spec, at(first))
        if why is None:
            lo = first
        else:
            hi, binding = first, why
    scale = hi
    for _ in range(_PULL_HALVINGS if lo is None else 0):
        scale *= 0.5
        used += 1
        why = _first_failure(spec, at(scale))
        if why is None:
            lo = scale
            break
        hi, binding = scale, why
    if lo is None:
        return None, used
    while hi - lo > _PULL_RTOL * lo:
        mid = 0.5 * (lo + hi)
        used += 1
        why = _first_failure(spec, at(mid))
        if why is None:
            lo = mid
        else:
            hi, binding = mid, why
    ev = evaluate(spec, at(lo))
    if not ev.feasible:
        return None, used + 1
    # the constraint that stops the ray is active (the bisection leaves it within _PULL_RTOL
    # of the scale; a constraint that moves faster than the scale may sit a little farther)
    ev = replace(ev, constraints=tuple(
        replace(c, active=True) if c.name == binding else c for c in ev.constraints))
    return ev, used + 1


# --------------------------------------------------------------------------- verification


_MAX_GRID = 400_000  # the simulations' grid points at most (memory: states x points)


def _points_per_period(duration: float, Ts: float) -> int:
    periods = max(int(math.ceil(duration / Ts)), 1)
    return int(np.clip(_MAX_GRID // periods, 1, 8))


def slew_trial_digital(system: Teleoperator, gains: Mapping[str, float], s: Any,
                       k_fs: float, b_fs: float) -> Any:
    """The slew of :func:`~teleop_design.synthesis.trials.slew_trial` with the law at ``Ts``:
    the hand (spring ``kh``, damper ``bh``) is part of the plant and its reference enters as
    the force ``kh x_ref + bh v_ref``; the recorded ``F_h`` is the hand's force on the
    handle, ``kh (x_ref − x_h) + bh (v_ref − v_h)``."""
    from .trials import (
        _SETTLED,
        SlewResult,
        _auto_hold,
        _bounded,
        _smoothstep,
        _smoothstep_integral,
        _window_stats,
    )

    kh, bh = s.hand_stiffness, s.hand_damping
    hand = system.with_port_load("master", kh, bh)
    auto = _auto_hold(-float(sampled_spectrum(hand, gains).spectral_abscissa))
    cruise = auto if s.cruise is None else s.cruise
    hold = cruise if s.hold is None else s.hold
    s = replace(s, cruise=cruise, hold=hold)
    r = s.ramp
    duration = 2 * r + cruise + hold

    def x_ref(t: np.ndarray) -> np.ndarray:
        return s.speed * r * (_smoothstep_integral(t / r) - _smoothstep_integral((t - r - cruise) / r))

    def v_ref(t: np.ndarray) -> np.ndarray:
        return s.speed * (_smoothstep(t / r) - _smoothstep((t - r - cruise) / r))

    def inputs(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        return np.c_[kh * x_ref(t) + bh * v_ref(t), np.zeros(t.size)]

    Ts = system.controller.Ts  # type: ignore[union-attr]
    sim = simulate_sampled(hand, inputs, duration, gains=gains,
                           points=_points_per_period(duration, Ts))
    t = sim.t
    xh, vh, xe = sim.output("x_h"), sim.output("v_h"), sim.output("x_e")
    F = kh * (x_ref(t) - xh) + bh * (v_ref(t) - vh)
    w = np.array(sim.w, copy=True)
    w[:, list(sim.input_names).index("F_h")] = F
    sim = replace(sim, w=w)
    window = (t >= r + 0.6 * cruise) & (t <= r + cruise)
    if not np.any(window):
        window = t >= 0.5 * t[-1]
    speed = float(np.mean(vh[window]))
    force = float(np.mean(F[window]))
    spring = float(k_fs * np.mean(xh[window]))
    measured = (force - spring) / speed if speed != 0 else math.nan
    err = abs(measured / b_fs - 1.0) if b_fs != 0 and math.isfinite(measured) else math.inf
    e = xh - xe
    peak = float(np.max(np.abs(F))) if np.all(np.isfinite(F)) else math.inf
    n = t.size
    width = max(int(np.sum(t >= t[-1] - 0.25 * hold)), 2)
    _, dev_last = _window_stats(F, n, width)
    bounded = _bounded(sim, width)
    settled = bool(bounded and dev_last <= _SETTLED * peak)
    return SlewResult(
        sim, x_ref(t), s, peak, speed, force, float(k_fs), spring, float(measured),
        float(b_fs), float(err), float(np.max(np.abs(e))), float(np.mean(e[window])),
        float(e[-1]), bounded, settled,
    )


def wall_trial_digital(system: Teleoperator, gains: Mapping[str, float], s: Any,
                       ratio: float, contact: Any) -> Any:
    """The wall trial with the law at ``Ts`` and the slave held on the wall (stiffness
    ``kw``, damping ``bw`` at its rest position) from the start: the operator's force rises to
    ``f1``, holds, rises to ``f2``, holds; the incremental wall force over the operator's
    against the static force reflection ratio."""
    from .trials import _SETTLED, WallResult, _auto_hold, _bounded, _smoothstep, _window_stats

    kw = float(s.stiffness)
    bw = s.damping
    slave = system.device("slave")
    stiff = system.in_contact(slave.parameter("Ke") + kw, slave.parameter("B6") + bw)
    hold = _auto_hold(-float(sampled_spectrum(stiff, gains).spectral_abscissa)) \
        if s.hold is None else s.hold
    s = replace(s, hold=hold)  # the gap is not used: the slave starts on the wall
    t2 = s.rise + hold
    duration = t2 + s.rise + hold
    f1, f2 = s.forces

    def inputs(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        fh = f1 * _smoothstep(t / s.rise) + (f2 - f1) * _smoothstep((t - t2) / s.rise)
        return np.c_[fh, np.zeros(t.size)]

    Ts = system.controller.Ts  # type: ignore[union-attr]
    sim = simulate_sampled(stiff, inputs, duration, gains=gains,
                           points=_points_per_period(duration, Ts))
    t = sim.t
    Fw = kw * sim.output("x_e") + bw * sim.output("v_e")
    w = np.array(sim.w, copy=True)
    w[:, list(sim.input_names).index("F_e")] = -Fw
    sim = replace(sim, w=w)
    n = t.size
    width = max(int(np.sum(t >= t[-1] - 0.25 * hold)), 2)
    k_t2 = int(np.searchsorted(t, t2))
    w1, _ = _window_stats(Fw, k_t2, width)
    w2, dev_last = _window_stats(Fw, n, width)
    pressed = (bool(np.all(Fw[max(k_t2 - width, 0):k_t2] > 0)),
               bool(np.all(Fw[max(n - width, 0):n] > 0)))
    settling = None
    if w1 > 0:
        off = np.abs(Fw[:k_t2] - w1) > 0.05 * w1
        if off.size and not off[-1]:
            last = int(np.flatnonzero(off)[-1]) + 1 if np.any(off) else 0
            settling = float(t[min(last, n - 1)])
    incr = (w2 - w1) / (f2 - f1)
    err = abs(incr / ratio - 1.0) if ratio and math.isfinite(incr) else math.inf
    in_range = any(lo <= kw < hi for lo, hi in contact.stable_intervals)
    peak = float(np.max(Fw)) if np.all(np.isfinite(Fw)) else math.inf
    bounded = _bounded(sim, width)
    settled = bool(bounded and dev_last <= _SETTLED * f2)
    return WallResult(
        sim, s, 0.0, True, 0.0, 0.0, peak, 0, settling, (float(w1), float(w2)),
        float(w2 / f2), float(incr), float(ratio), float(err), bool(in_range), bounded,
        settled, pressed,
    )
