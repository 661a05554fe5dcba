"""The ``lmi`` front: LMI designs swept over the decay rate (:func:`lmi_front`)."""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.system import Teleoperator
from ..base import Progress, account, assemble_front, evaluate_all, reference_point, sweep_designs
from ..result import Front, FrontStatus
from ..spec import DesignSpec
from .design import LmiSettings, lmi_design
from .results import LmiStatus

__all__ = ["lmi_front"]

_LMI_TOP = 0.95


@with_single_blas_thread
def lmi_front(spec: DesignSpec, points: int, *, progress: Progress | None = None) -> Front:
    """The front of LMI designs swept over the decay rate ``α`` (evenly over
    ``[0, 0.95 α_top]``, ``α_top`` the best decay rate the start search finds in the box).

    Each design minimises a certified bound on the H∞ norm from the operator's force to the
    handle-tool mismatch ``x_h − x_e`` (m/N), with every pole left of ``−α``; neither
    stiffness nor drag is its objective, and wherever ``α`` does not bind the design is the
    same H∞-optimal one, so the front has few distinct points. What the method is for, and
    what became of every ``α`` (no design, infeasible, dominated, duplicate, on the front;
    how many distinct), is said in ``message``: certificate-backed H∞-optimal structured
    gains, not the trade-off.

    ``extra`` holds ``"alpha"`` (1/s, each value), ``"lmi_status"``, ``"hinf_bound"`` (the
    certified bound of each design, m/N; ``inf`` without one), ``"alpha_binds"`` (whether the
    design's decay rate is within 1 % of ``α``: the constraint shaped it), ``"designs"``
    (each ``α``'s gain set, ``None`` without a design), ``"outcome"`` (what became of each:
    ``"no design"``, ``"not evaluated"`` or one of
    :data:`~teleop_design.synthesis.base.FATES`), ``"violated"`` (how many infeasible designs
    violate each constraint), ``"distinct"`` (gain sets among the designs that differ by more
    than 1 % in some variable), ``"front_distinct"`` (the same among the front's points) and
    ``"errors"``.

    Raises
    ------
    RequestError
        The LMI method cannot take this system (see
        :func:`~teleop_design.synthesis.lmi.lmi_design`).
    """
    t0 = time.perf_counter()
    system = spec.scenarios[0].system
    if not isinstance(system, Teleoperator):
        raise RequestError("the 'lmi' front needs a teleoperator (its objective is F_h to the "
                           "master-slave mismatch)")
    kw = {"force_reflection": spec.force_reflection,
          "settings": LmiSettings(state_feedback=False)}
    probe = lmi_design(system, spec.base_gains, spec.variables, alpha=1e4, **kw)
    top = probe.decay_rate if probe.status is LmiStatus.INFEASIBLE_START else 1e4
    if not (math.isfinite(top) and top > 0):
        return assemble_front(spec, "lmi", [], count=1, seconds=time.perf_counter() - t0,
                              extra={"alpha": (), "lmi_status": (probe.status.value,)},
                              diagnosis=evaluate_all(spec, [dict(probe.gains)])[0],
                              exhaustive=False)
    alphas = np.linspace(0.0, _LMI_TOP * top, points)
    extra, count = _sweep(spec, alphas, kw, progress)
    designs = extra["designs"]
    swept = sweep_designs(spec, designs, points, "no design")
    evals, count = list(swept.evaluations), count + swept.evaluated
    if progress is not None:
        progress(1.0)
    extra["outcome"] = swept.outcome
    extra["violated"] = swept.violated
    extra["distinct"] = _distinct(spec, [g for g in designs if g is not None])
    extra["errors"] = swept.errors
    if all(g is None for g in designs):
        return Front("lmi", tuple(spec.objectives), (), 0.0, reference_point(spec),
                     FrontStatus.FAILED, "no LMI design was found for any decay rate", count,
                     time.perf_counter() - t0, extra)
    front = assemble_front(spec, "lmi", evals, points=points, count=count,
                           seconds=time.perf_counter() - t0, extra=extra, exhaustive=False)
    if front.status is not FrontStatus.OK:
        return front
    extra = {**front.extra, "front_distinct": _distinct(spec, [p.gains for p in front.points])}
    return replace(front, message=_message(extra, len(front.points)), extra=extra)


def _sweep(spec: DesignSpec, alphas: np.ndarray, kw: Mapping[str, object],
           progress: Progress | None) -> tuple[dict[str, object], int]:
    """One design per ``α``: ``extra``'s per-``α`` entries, and the model evaluations."""
    system = spec.scenarios[0].system
    designs: list[dict[str, float] | None] = []
    statuses, bounds, binds = [], [], []
    count = 1
    for k, a in enumerate(alphas):
        d = lmi_design(system, spec.base_gains, spec.variables, alpha=float(a), **kw)
        count += 1 + d.iterations + d.start_iterations
        statuses.append(d.status.value)
        bounds.append(float(d.gamma))
        binds.append(bool(math.isfinite(d.gamma) and d.decay_rate <= 1.01 * a))
        found = d.status is not LmiStatus.INFEASIBLE_START and math.isfinite(d.gamma)
        designs.append(dict(d.gains) if found else None)
        if progress is not None:
            progress(0.9 * (k + 1) / len(alphas))
    extra: dict[str, object] = {
        "alpha": tuple(float(a) for a in alphas), "lmi_status": tuple(statuses),
        "hinf_bound": tuple(bounds), "alpha_binds": tuple(binds), "designs": tuple(designs)}
    return extra, count


def _distinct(spec: DesignSpec, gain_sets: Sequence[Mapping[str, float]]) -> int:
    """How many of the gain sets differ by more than 1 % in some variable.

    Designs whose variables all agree within 1 % (or 1e-6 of the variable's range, for
    values near 0) are one design: the iteration stops where a step lowers the bound by
    less than 1e-4, and the optimum is flat in the gains.
    """
    def same(g: Mapping[str, float], r: Mapping[str, float]) -> bool:
        return all(abs(g[t] - r[t]) <= 0.01 * max(abs(g[t]), abs(r[t])) + 1e-6 * (v.high - v.low)
                   for v in spec.variables for t in v.targets[:1])

    reps: list[Mapping[str, float]] = []
    for g in gain_sets:
        if not any(same(g, r) for r in reps):
            reps.append(g)
    return len(reps)


def _message(extra: Mapping[str, Any], on_front: int) -> str:
    """What the method is for, and what became of every ``α`` (the counts of ``extra``)."""
    alphas, outcome = extra["alpha"], extra["outcome"]
    binds, designs = extra["alpha_binds"], extra["designs"]
    n, found = len(alphas), sum(g is not None for g in designs)
    best = min(extra["hinf_bound"])
    text = (
        f"lmi: certificate-backed H∞-optimal gains, not a stiffness-drag trade-off: each "
        f"design minimises a certified bound on |x_h − x_e|/|F_h| (best {best:.4g} m/N) with "
        f"every pole left of −α, α swept over [0, {alphas[-1]:.4g}] 1/s; α shaped "
        f"{sum(binds)} of the {n} designs, and they hold {extra['distinct']} gain sets "
        "distinct by more than 1 % (wherever α does not bind, the design is the same "
        "H∞-optimal one)"
    )
    if found < n:
        why = Counter(s for s, g in zip(extra["lmi_status"], designs) if g is None)
        text += (f"; {n - found} of the {n} values of α gave no design ("
                 + ", ".join(f"{k}: {v}" for k, v in why.items()) + ")")
    text += "; " + account(outcome, extra["violated"], on_front)
    k = extra["front_distinct"]
    text += (f", which hold {k} gain set{'' if k == 1 else 's'} distinct by more than 1 %; use "
             "nlp or grid for the front")
    return text
