"""Evaluate a design exactly, independently of the optimizer that proposed it.

Every objective and constraint of a :class:`~teleop_design.synthesis.spec.DesignSpec` is
computed by the analyses of :mod:`teleop_design.analysis` with their exact methods: the
criteria from the state space at ``s = 0``; stability and damping from the rightmost
characteristic roots of the exact delay system; the common gain margin from the exact
crossings along the common scale of the gains; the delay range from the exact delay margin;
the contact range from the exact crossings along ``Ke``. Each constraint is checked in every
scenario and reported with its worst value.

The smallest damping ratio is taken over the ``n`` rightmost roots (``n`` the model order):
a delay system has infinitely many roots, whose chains far to the left have damping ratios
tending to zero and are not modes of the mechanism.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from .._args import check_instance, check_mapping
from .._threads import with_single_blas_thread
from ..analysis.criteria import (
    contact_range,
    free_space_impedance,
    static_contact,
)
from ..analysis.crossings import stability_limits
from ..analysis.delay import delay_margin, delay_spectrum, gain_crossings
from ..analysis.margins import scale_path, scaled_loop
from ..analysis.twoport import llewellyn
from ..errors import RequestError
from ..models.channel import Channel
from ..models.system import System, Teleoperator
from .result import ConstraintValue, Evaluation
from .spec import OBJECTIVE_UNITS, DesignSpec
from .values import _cv, objectives

__all__ = ["evaluate", "objectives", "stiffness_and_drag", "force_reflection"]



def stiffness_and_drag(spec: DesignSpec, point: Any) -> tuple[float, float]:
    """A front point's intersystem stiffness (N/m) and slew drag (N·s/m) in the nominal
    scenario: from its objectives where the problem optimises them, else computed (a front of
    stiffness against mass still shows both)."""
    obj = dict(point.objectives)
    missing = tuple(n for n in ("intersystem_stiffness", "drag") if n not in obj)
    if missing:
        obj.update(objectives(spec.scenarios[0].system, point.gains, missing))
    return float(obj["intersystem_stiffness"]), float(obj["drag"])


@with_single_blas_thread
def evaluate(spec: DesignSpec, gains: Mapping[str, float]) -> Evaluation:
    """Objectives (nominal scenario) and every constraint (worst scenario) at ``gains``.

    Parameters
    ----------
    spec
        The design problem.
    gains
        A full gain set (see :meth:`DesignSpec.gains`).
    """
    check_instance(spec, DesignSpec, "spec", "a DesignSpec (problem_file.parse_design)")
    check_mapping(gains, "gains", optional=False)
    c = spec.constraints
    worst: dict[str, ConstraintValue] = {}
    objs: dict[str, float] = {}
    want = tuple(spec.objectives) + tuple(
        n for n, lim in (("drag", c.max_drag), ("mass", c.max_mass)) if lim is not None
    )
    key = _memo_key(spec, gains)
    hit = _MEMO.get(key)
    if hit is not None and hit[0] is spec:
        _MEMO.move_to_end(key)
        return hit[1]
    first: dict[str, Any] = {}
    for i, sc in enumerate(spec.scenarios):
        values = _scenario(spec, sc.system, gains, want, first if i == 0 else None)
        for cv in values:
            cv = replace(cv, scenario=sc.name)
            prev = worst.get(cv.name)
            if prev is None or _worse(cv, prev):
                worst[cv.name] = cv
        if sc.name == "nominal":
            try:
                objs = objectives(sc.system, gains, tuple(spec.objectives))
            except RequestError:
                objs = {n: math.nan for n in spec.objectives}
    cons = tuple(worst.values())
    feasible = all(cv.satisfied for cv in cons) and all(math.isfinite(v) for v in objs.values())
    out = Evaluation(dict(gains), objs, cons, feasible)
    _MEMO[key] = (spec, out, first)
    while len(_MEMO) > _MEMO_SIZE:
        _MEMO.popitem(last=False)
    return out


# The last evaluations, keyed by the problem (its identity: the entry holds it, so the id
# cannot be reused while the entry lives) and the gains: the verification asks again for the
# point a front has just evaluated, and reads the first scenario's roots and contact range
# from here instead of computing them a second time. Every value is a deterministic function
# of (spec, gains), so a hit returns what a new call would.
_MEMO_SIZE = 64
_MEMO: OrderedDict[tuple[int, tuple[tuple[str, float], ...]],
                   tuple[DesignSpec, Evaluation, dict[str, Any]]] = OrderedDict()


def _memo_key(spec: DesignSpec, gains: Mapping[str, float]) -> tuple[int, tuple[tuple[str, float], ...]]:
    return id(spec), tuple(sorted((str(k), float(v)) for k, v in gains.items()))


def first_scenario_analyses(spec: DesignSpec, gains: Mapping[str, float]) -> dict[str, Any]:
    """What :func:`evaluate` computed on the first scenario at ``gains``, if it is still
    remembered: ``"roots"`` (the :func:`delay_spectrum` of ``n_dynamic`` roots) and
    ``"contact"`` (``(Ke_max searched, ContactRange)``); empty otherwise."""
    hit = _MEMO.get(_memo_key(spec, gains))
    return dict(hit[2]) if hit is not None and hit[0] is spec else {}


def clear_memo() -> None:
    """Forget every remembered evaluation (tests: the same results without it)."""
    _MEMO.clear()


def _worse(a: ConstraintValue, b: ConstraintValue) -> bool:
    if a.satisfied != b.satisfied:
        return not a.satisfied
    return a.value < b.value if a.sense == ">=" else a.value > b.value


def _scenario(
    spec: DesignSpec, system: System, gains: Mapping[str, float], want: tuple[str, ...],
    keep: dict[str, Any] | None = None,
) -> list[ConstraintValue]:
    if getattr(system, "digital", False):
        from .digital import scenario_constraints

        return scenario_constraints(spec, system, gains, _cv, keep)
    c = spec.constraints
    loop = system.closed_loop(gains)
    out: list[ConstraintValue] = []
    roots = delay_spectrum(loop, count=loop.n_dynamic)
    if keep is not None:
        keep["roots"] = roots
    sa = float(roots.spectral_abscissa)
    out.append(_cv("stable", -sa, 0.0, ">=", "rad/s"))
    if c.spectral_abscissa is not None:
        out.append(_cv("spectral_abscissa", sa, c.spectral_abscissa, "<=", "rad/s"))
    if c.min_damping is not None:
        r = roots.roots[np.abs(roots.roots.imag) > 1e-9 * np.maximum(np.abs(roots.roots), 1.0)]
        zmin = float(np.min(-r.real / np.abs(r))) if r.size else 1.0
        out.append(_cv("min_damping", zmin, c.min_damping, ">=", "1"))
    stable = sa < 0
    if c.common_gain_margin is not None:
        out.append(_cv("common_gain_margin", _common_margin(loop, c.common_gain_margin) if stable else 0.0,
                       c.common_gain_margin, ">=", "1",
                       searched_to=_margin_top(c.common_gain_margin)))
    if c.delay_max is not None and isinstance(system, Teleoperator):
        out.append(_cv("delay_max", _delay_range(system, gains, c.delay_max) if stable else 0.0,
                       c.delay_max, ">=", "s"))
    if c.Ke_max is not None:
        out.append(_cv("Ke_max", _contact(system, gains, c.Ke_max, keep, roots) if stable else 0.0,
                       c.Ke_max, ">=", "N/m", searched_to=_CONTACT_SEARCH * c.Ke_max))
    if c.max_drag is not None or c.max_mass is not None:
        z = free_space_impedance(system, gains)
        if c.max_drag is not None:
            out.append(_cv("max_drag", z.drag, c.max_drag, "<=", OBJECTIVE_UNITS["drag"]))
        if c.max_mass is not None:
            out.append(_cv("max_mass", z.mass, c.max_mass, "<=", OBJECTIVE_UNITS["mass"]))
    if c.min_force_reflection is not None or c.max_force_reflection is not None:
        ratio = force_reflection(system, gains)
        if c.min_force_reflection is not None:
            out.append(_cv("min_force_reflection", ratio, c.min_force_reflection, ">=", "1"))
        if c.max_force_reflection is not None:
            out.append(_cv("max_force_reflection", ratio, c.max_force_reflection, "<=", "1"))
    if c.llewellyn:
        ll = llewellyn(system, gains)
        out.append(ConstraintValue("llewellyn", float(ll.worst_value), 1.0, ">=", bool(ll.holds),
                                   False, "1"))
    return out


_CONTACT_SEARCH = 2.0  # the critical Ke is searched to twice Ke_max
_SCALE_SAMPLES = 48  # gain scales sampled where the exact crossings do not apply


def force_reflection(system: System, gains: Mapping[str, float]) -> float:
    """The static force reflection ratio (1) of :func:`static_contact`: the slave's force on
    a rigid environment over the operator's force (NaN where it does not exist)."""
    try:
        ratio = static_contact(system, gains).force_reflection_ratio
    except RequestError:
        return math.nan
    return math.nan if ratio is None else float(ratio)


def _margin_top(need: float) -> float:
    """How far the common gain margin is searched for a requirement ``need``."""
    return max(2.0 * need, 2.0)


def _common_margin(loop, need: float) -> float:  # type: ignore[no-untyped-def]
    """The common gain margin, searched to twice the requirement (``inf`` beyond it).

    Exact crossings along the common scale; where the delay system is not affine in it (a
    force gain on a second-order side, whose algebraic part the scale changes), the
    rightmost root at :data:`_SCALE_SAMPLES` scales spaced geometrically over ``(1, top]``,
    the first unstable one refined by bisection to 1e-4 (relative): sampled, not exact.
    """
    top = _margin_top(need)
    if loop.has_delay:
        # the crossings alone (not the stable intervals, each a rightmost-root computation):
        # the loop is stable at scale 1 (the caller's certified roots), and the margin is
        # the first crossing above it that destabilizes
        try:
            crossings = gain_crossings(scaled_loop(loop), "scale", 1.0, top)
        except RequestError:
            return _sampled_margin(loop, top)
    else:
        crossings = stability_limits(scale_path(loop), 1.0, np.inf).crossings
    ups = [x.gain for x in crossings if x.gain > 1.0 and x.direction == "unstable"]
    return float(min(ups)) if ups else math.inf


def _sampled_margin(loop, top: float) -> float:  # type: ignore[no-untyped-def]
    """The first unstable common gain scale in ``(1, top]`` by sampling (``inf`` if none)."""
    gains = dict(loop.gains)

    def stable(k: float) -> bool:
        g = {n: k * v for n, v in gains.items()}
        return bool(delay_spectrum(loop, g, count=1).spectral_abscissa < 0)

    lo = 1.0
    for k in np.geomspace(1.0, top, _SCALE_SAMPLES + 1)[1:]:
        if stable(float(k)):
            lo = float(k)
            continue
        hi = float(k)
        while hi - lo > 1e-4 * lo:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        return hi
    return math.inf


def _delay_range(system: Teleoperator, gains: Mapping[str, float], t_max: float) -> float:
    """Largest T such that every channel delay in [0, T] is stable (``inf`` if all are).

    (With lag or Padé channels: the largest stable sample, at most ``2 t_max``.)

    For a pure-delay channel this is the exact delay margin of the loop with no channel. For
    lag or Padé channels the time constant is swept on a logarithmic grid up to twice ``t_max``
    (sampled, not exact: the result is the largest sample before the first unstable one).
    """
    if system.to_slave.model in ("delay", "none") and system.to_master.model in ("delay", "none"):
        bare = system.with_channels(Channel())
        dm = delay_margin(bare, gains)
        return math.inf if dm.margin is None else float(dm.margin)
    last = 0.0
    for T in np.unique(np.r_[np.geomspace(t_max * 1e-3, 2 * t_max, 40), t_max]):
        sys_t = system.with_delay(float(T))
        if delay_spectrum(sys_t.closed_loop(gains), count=1).spectral_abscissa >= 0:
            return last
        last = float(T)
    return last  # stable at every sample, up to twice t_max: no more is known


def _contact(system: System, gains: Mapping[str, float], ke_max: float,
             keep: dict[str, Any] | None = None, roots: Any = None) -> float:
    """The smallest destabilizing Ke (N/m), searched to twice ``ke_max`` (``inf`` beyond);
    ``roots``: the loop's, already computed (:func:`contact_range` reads them where they
    are the free-space loop's)."""
    cr = contact_range(system, gains, Ke_max=_CONTACT_SEARCH * ke_max, roots=roots)
    if keep is not None:
        keep["contact"] = (_CONTACT_SEARCH * ke_max, cr)
    return math.inf if cr.critical_Ke is None else float(cr.critical_Ke)
