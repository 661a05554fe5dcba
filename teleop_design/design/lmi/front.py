"""The ``lmi`` front: LMI designs swept over the decay rate (:func:`lmi_front`)."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.system import Teleoperator
from ..base import Progress, assemble_front, evaluate_all, reference_point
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
    same H∞-optimal one, so the front has few distinct points. What the method is for is
    said in ``message``: certificate-backed H∞-optimal structured gains, not the trade-off.

    ``extra`` holds ``"alpha"`` (1/s, each value), ``"lmi_status"``, ``"hinf_bound"`` (the
    certified bound of each design, m/N; ``inf`` without one), ``"alpha_binds"`` (whether the
    design's decay rate is within 1 % of ``α``: the constraint shaped it), ``"distinct"``
    (gain sets among the designs that differ by more than 1 % in some variable) and
    ``"errors"``.

    Raises
    ------
    RequestError
        The LMI method cannot take this system (see
        :func:`~teleop_design.design.lmi.lmi_design`).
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
    gain_sets, statuses, bounds, binds = [], [], [], []
    count = 1
    for k, a in enumerate(alphas):
        d = lmi_design(system, spec.base_gains, spec.variables, alpha=float(a), **kw)
        count += 1 + d.iterations + d.start_iterations
        statuses.append(d.status.value)
        bounds.append(float(d.gamma))
        binds.append(bool(math.isfinite(d.gamma) and d.decay_rate <= 1.01 * a))
        if d.status is not LmiStatus.INFEASIBLE_START and math.isfinite(d.gamma):
            gain_sets.append(dict(d.gains))
        if progress is not None:
            progress(0.9 * (k + 1) / len(alphas))
    evals, errors = evaluate_all(spec, gain_sets)
    count += len(evals) * len(spec.scenarios)
    if progress is not None:
        progress(1.0)
    # Designs whose variables all agree within 1 % (or 1e-6 of the variable's range, for
    # values near 0) are one design: the iteration stops where a step lowers the bound by
    # less than 1e-4, and the optimum is flat in the gains.
    def same(g: Mapping[str, float], r: Mapping[str, float]) -> bool:
        return all(abs(g[t] - r[t]) <= 0.01 * max(abs(g[t]), abs(r[t])) + 1e-6 * (v.high - v.low)
                   for v in spec.variables for t in v.targets[:1])

    reps: list[Mapping[str, float]] = []
    for g in gain_sets:
        if not any(same(g, r) for r in reps):
            reps.append(g)
    distinct = len(reps)
    extra = {"alpha": tuple(float(a) for a in alphas), "lmi_status": tuple(statuses),
             "hinf_bound": tuple(bounds), "alpha_binds": tuple(binds), "distinct": distinct,
             "errors": errors}
    if not gain_sets:
        return Front("lmi", tuple(spec.objectives), (), 0.0, reference_point(spec),
                     FrontStatus.FAILED, "no LMI design was found for any decay rate", count,
                     time.perf_counter() - t0, extra)
    front = assemble_front(spec, "lmi", evals, points=points, count=count,
                           seconds=time.perf_counter() - t0, extra=extra, exhaustive=False)
    if front.status is not FrontStatus.OK:
        return front
    best = min(bounds)
    purpose = (
        f"lmi: certificate-backed H∞-optimal gains, not a stiffness-drag trade-off: each "
        f"design minimises a certified bound on |x_h − x_e|/|F_h| (best {best:.4g} m/N) with "
        f"every pole left of −α, α swept over [0, {alphas[-1]:.4g}] 1/s; α shaped "
        f"{sum(binds)} of the {len(alphas)} designs, and they hold {distinct} gain sets "
        "distinct by more than 1 % (where α does not bind the design is the same), so use nlp "
        "or grid for the front"
    )
    return replace(front, message=purpose)
