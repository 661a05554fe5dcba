"""Pareto fronts: the method dispatch, the shared assembly of verified points, the reference
point and hypervolume, and the naming of the binding constraint of an infeasible problem.

Reference point (:func:`reference_point`), in the objectives' SI units
    *The problem's reference* (no fronts given; what ``Front.hypervolume`` is measured
    against, the same for every method): a maximised objective (stiffness, bandwidth) has
    reference 0 (no stiffness, no bandwidth; below 0 only if a sampled design is negative,
    then 1.1 times the smallest); a minimised one (drag, mass) has its ``max_drag`` /
    ``max_mass`` limit where the problem sets one (no feasible design lies beyond it), else
    1.1 times its largest value over a sample of the variable box: ``m`` values per axis on
    each variable's scale, ``m = max(2, ⌊729^(1/d)⌋)`` (9 × 9 for two variables), from one
    batch of :class:`~teleop_design.design.batch.BatchEvaluator`. It depends on nothing
    but the problem.

    *A shared reference for comparing fronts* (fronts given): the worst value of each
    objective over the union of the fronts' points, moved away from them by 10 % of the
    union's range in that objective (by 10 % of its magnitude, or 1, if the range is zero).
    Tighter than the problem's, so differences between fronts are not diluted by area that
    every front covers; compute every hypervolume of a comparison against the same one
    (:func:`hypervolume_of`).

Sweeps (``placement`` and ``lmi``)
    Each method gives one design per value of its own parameter; every design is evaluated
    by :func:`~teleop_design.design.evaluate.evaluate`, and the front is the non-dominated
    set of the feasible ones.

    - ``placement``: :func:`~teleop_design.design.placement.place_poles` puts the dominant
      pair at ``ωn`` with a fixed ``ζ = max(0.1, 1.02 · min_damping)`` (0.1 without a damping
      constraint; 2 % inside a higher bound, so the placed pair is not on it: placed at the
      bound itself, the other poles fall below it). ``ωn`` runs geometrically over
      ``[ω_lo, ω_hi]``: the smallest and largest natural frequency of the rightmost complex
      pair of roots at those corners and the centre of the variable box where the loop is
      stable (at all of them if fewer than two are).
    - ``lmi``: :func:`~teleop_design.design.lmi_design.lmi_design` (H∞ from the operator's
      force to the position mismatch, decay rate ``α``) for ``α`` evenly spaced over
      ``[0, 0.95 α_top]``, ``α_top`` the best decay rate its start search finds in the box.
      About seconds per ``α``.

Infeasible problems (:func:`unmeetable_limit`, :func:`binding_constraint`)
    A ``max_drag`` or ``max_mass`` that every design of the box sample of the problem's
    reference exceeds cannot be met even alone: it is the binding constraint, whatever else
    the designs evaluated in full violate (those designs sit where the method was drawn, not
    where the limit could be met). Otherwise the binding constraint is the one violated at
    the most of the designs evaluated in full; a tie goes to the one whose least-violating
    design misses its bound by the smallest relative amount. The message gives the count
    and that closest value.

Statuses
    ``OK``: at least one verified point. ``INFEASIBLE``: the request cannot be met: no point
    of the grid (which covers the box) meets every constraint, a smooth limit is exceeded
    everywhere in the box sample, or (nlp) IPOPT proved its starts locally infeasible.
    ``FAILED``: the method failed: a method that proposes a few designs (placement, lmi, an
    nlp whose starts neither converged nor were shown infeasible) found none feasible, which
    says nothing about the problem; the message says so and suggests another method.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .._args import check_instance
from .._threads import with_single_blas_thread
from ..errors import RequestError, TeleopError
from ..models.system import Teleoperator
from .evaluate import evaluate
from .pareto import hypervolume, nondominated
from .result import ConstraintValue, Evaluation, Front, FrontPoint, FrontStatus
from .spec import METHODS, SENSE, DesignSpec

__all__ = [
    "Progress", "pareto_front", "reference_point", "hypervolume_of", "assemble_front",
    "binding_constraint", "unmeetable_limit", "spread", "placement_front", "lmi_front",
]

Array = NDArray[np.float64]
Progress = Callable[[float], None]
"""A progress callback: called with the fraction done (0 to 1, non-decreasing)."""

_REFERENCE_SAMPLE = 729  # box sample of the problem's reference (9 × 9 for two variables)
_REFERENCE_FACTOR = 1.1
_UNION_MARGIN = 0.1
_PLACEMENT_ZETA = 0.1
_PLACEMENT_INSIDE = 1.02
_LMI_TOP = 0.95
_NO_DESIGN = "no design meets every constraint: "


# --------------------------------------------------------------------------- dispatch


@with_single_blas_thread
def pareto_front(
    spec: DesignSpec,
    *,
    method: str | None = None,
    points: int | None = None,
    progress: Progress | None = None,
    rng: np.random.Generator | None = None,
) -> Front:
    """The Pareto front of ``spec`` by one of the design methods.

    Parameters
    ----------
    spec
        The design problem.
    method
        ``"grid"``, ``"nlp"``, ``"placement"`` or ``"lmi"``; default ``spec.method``.
    points
        Points on the front (default ``spec.points``): an integer from 2 to 500, the range of
        ``design.points`` (a front needs its two ends). The grid's resolution does not depend
        on it (:func:`~teleop_design.design.grid.grid_axes`, about 1000 points), so neither
        does the grid's worst-case cost.
    progress
        Called with the fraction done (0 to 1).
    rng
        Random generator for the methods that draw (multi-start); default
        ``np.random.default_rng(0)``.

    Returns
    -------
    Front
        Every point verified by :func:`~teleop_design.design.evaluate.evaluate`; an
        infeasible problem or a failed method is a status with a message, not an exception.

    Raises
    ------
    RequestError
        An unknown method or a bad number of points.
    """
    check_instance(spec, DesignSpec, "spec", "a DesignSpec (design.spec.parse_design)")
    if rng is not None:
        check_instance(rng, np.random.Generator, "rng", "a numpy Generator (np.random.default_rng)")
    if progress is not None and not callable(progress):
        raise RequestError(f"progress must be callable, got {type(progress).__name__}",
                           key="progress")
    method = spec.method if method is None else method
    if method not in METHODS:
        raise RequestError(f"method must be one of {', '.join(METHODS)}, got {method!r}",
                           key="method")
    n = spec.points if points is None else points
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= 500:
        raise RequestError(f"points must be an integer from 2 to 500 (a front has two ends), "
                           f"got {n!r}", key="points")
    n = int(n)
    rng = np.random.default_rng(0) if rng is None else rng
    if method == "grid":
        from .grid import grid_front

        return grid_front(spec, n, progress=progress)
    if method == "nlp":
        from .nlp import nlp_front

        return nlp_front(spec, n, progress=progress, rng=rng)
    if method == "placement":
        return placement_front(spec, n, progress=progress, rng=rng)
    return lmi_front(spec, n, progress=progress)


# --------------------------------------------------------------------------- reference, area


def reference_point(spec: DesignSpec, *fronts: Front) -> tuple[float, float]:
    """The hypervolume reference point, in the objectives' SI units (module docstring).

    Without ``fronts``: the problem's reference. With them: the shared reference of their
    union (the problem's, if they hold no point).
    """
    senses = [SENSE[o] for o in spec.objectives]
    pts = [p for f in fronts for p in f.points]
    if pts:
        v = np.array([[p.objectives[o] for o in spec.objectives] for p in pts], dtype=float)
        out = []
        for j, s in enumerate(senses):
            col = v[:, j] if s == "min" else -v[:, j]
            worst, span = float(np.max(col)), float(np.ptp(col))
            pad = _UNION_MARGIN * (span if span > 0 else (abs(worst) if worst != 0 else 1.0))
            r = worst + pad
            out.append(r if s == "min" else -r)
        return out[0], out[1]
    return _problem_reference(spec)


def _problem_reference(spec: DesignSpec) -> tuple[float, float]:
    c = spec.constraints
    limits = {"drag": c.max_drag, "mass": c.max_mass}
    need_sample = [o for o in spec.objectives if not (SENSE[o] == "min" and limits.get(o) is not None)]
    sample = _box_objectives(spec, tuple(spec.objectives)) if need_sample else None
    out = []
    for j, o in enumerate(spec.objectives):
        if SENSE[o] == "min" and limits.get(o) is not None:
            out.append(float(limits[o]))  # type: ignore[arg-type]
            continue
        assert sample is not None  # computed above for this objective
        col = sample[:, j][np.isfinite(sample[:, j])]
        if SENSE[o] == "max":
            low = float(np.min(col)) if col.size else 0.0
            out.append(0.0 if low >= 0 else _REFERENCE_FACTOR * low)
        else:
            high = float(np.max(col)) if col.size else 1.0
            out.append(_REFERENCE_FACTOR * high if high > 0 else high / _REFERENCE_FACTOR)
    return out[0], out[1]


def _box_objectives(spec: DesignSpec, names: tuple[str, ...]) -> Array:
    """The objectives over the box sample of the problem's reference, shape ``(m^d, 2)``."""
    from .grid import grid_objectives

    _, gains = _box_sample(spec)
    return grid_objectives(spec, gains)


def _box_sample(spec: DesignSpec) -> tuple[Array, list[dict[str, float]]]:
    """The box sample of the problem's reference: ``m`` values per axis (module docstring),
    as variable values ``(m^d, d)`` and gain sets."""
    from .grid import grid_axes

    d = len(spec.variables)
    m = max(2, int(math.floor(_REFERENCE_SAMPLE ** (1.0 / d) + 1e-9)))
    axes = grid_axes(spec, m)
    mesh = np.meshgrid(*axes, indexing="ij")
    values = np.column_stack([a.ravel() for a in mesh])
    return values, [spec.gains(list(row)) for row in values]


def hypervolume_of(
    points: Sequence[FrontPoint], spec: DesignSpec, reference: tuple[float, float]
) -> float:
    """Area dominated by ``points`` and bounded by ``reference`` (units: product of the two
    objectives' units, e.g. N/m · N·s/m)."""
    if not points:
        return 0.0
    v = np.array([[p.objectives[o] for o in spec.objectives] for p in points], dtype=float)
    senses = [SENSE[o] for o in spec.objectives]
    return hypervolume(v, senses, np.asarray(reference, dtype=float))


# --------------------------------------------------------------------------- assembly


def spread(values: Array, k: int) -> NDArray[np.intp]:
    """Indices of up to ``k`` entries of ``values`` spread evenly over their range.

    Targets are ``k`` evenly spaced values from the smallest to the largest; each takes the
    nearest entry not yet taken (so both ends are always in). Sorted, without repeats.
    """
    v = np.asarray(values, dtype=float)
    if v.size <= k:
        return np.arange(v.size)
    targets = np.linspace(float(np.min(v)), float(np.max(v)), k)
    free = np.ones(v.size, dtype=bool)
    out = []
    for t in targets:
        d = np.where(free, np.abs(v - t), np.inf)
        i = int(np.argmin(d))
        free[i] = False
        out.append(i)
    return np.array(sorted(out), dtype=np.intp)


def assemble_front(
    spec: DesignSpec,
    method: str,
    evaluations: Sequence[Evaluation],
    *,
    points: int | None = None,
    count: int = 0,
    seconds: float = 0.0,
    extra: Mapping[str, object] | None = None,
    diagnosis: Sequence[Evaluation] | None = None,
    exhaustive: bool = True,
) -> Front:
    """A :class:`Front` from designs already evaluated by :func:`evaluate`.

    The feasible ones are filtered to the non-dominated set (and, with ``points``, spread
    along the second objective); each becomes a :class:`FrontPoint` with its constraint
    values and active names, sorted by the first objective. With no feasible design the
    status is ``INFEASIBLE`` (``exhaustive``: the method searched the whole box, as the grid
    does) or ``FAILED`` (a method that proposes a few designs: none of them was feasible,
    which does not prove the problem is), and the message names the binding constraint of
    ``diagnosis`` (default: ``evaluations``).

    Parameters
    ----------
    count
        Model evaluations the method made (``Front.evaluations``).
    seconds
        Wall time of the method, s.
    """
    reference = reference_point(spec)
    extra = dict(extra or {})
    feas = [e for e in evaluations if e.feasible]
    if not feas:
        pool = list(diagnosis if diagnosis is not None else evaluations)
        alone = unmeetable_limit(spec)
        name, message = alone if alone is not None else binding_constraint(pool)
        extra["binding"] = name
        status = FrontStatus.INFEASIBLE
        if not exhaustive and alone is None:
            # a few proposed designs prove nothing about the problem: the method failed
            status = FrontStatus.FAILED
            message = (f"the {method} method failed: none of its {len(evaluations)} designs meets "
                       f"every constraint ({message.removeprefix(_NO_DESIGN)}); the problem may "
                       f"still have feasible designs (try method 'grid' or 'nlp')")
        return Front(method, tuple(spec.objectives), (), 0.0, reference, status, message, count,
                     seconds, extra)
    senses = [SENSE[o] for o in spec.objectives]
    v = np.array([[e.objectives[o] for o in spec.objectives] for e in feas], dtype=float)
    keep = np.flatnonzero(nondominated(v, senses))
    if points is not None and keep.size > points:
        keep = keep[spread(v[keep, 1], points)]
    keep = keep[np.argsort(v[keep, 0], kind="stable")]
    fps = tuple(
        FrontPoint(dict(feas[i].gains), dict(feas[i].objectives), feas[i].constraints,
                   tuple(c.name for c in feas[i].constraints if c.active))
        for i in keep
    )
    hv = hypervolume_of(fps, spec, reference)
    return Front(method, tuple(spec.objectives), fps, hv, reference, FrontStatus.OK, "", count,
                 seconds, extra)


def binding_constraint(evaluations: Sequence[Evaluation]) -> tuple[str, str]:
    """The constraint that binds where no design is feasible, and a message saying so.

    The constraint violated at the most designs; a tie goes to the one whose least-violating
    design is closest to its bound (relative). ``("", message)`` without any evaluation.
    (A ``max_drag`` or ``max_mass`` that no design of the box meets is found first, by
    :func:`unmeetable_limit`.)
    """
    if not evaluations:
        return "", "no design could be evaluated"
    m = len(evaluations)
    counts: dict[str, int] = {}
    closest: dict[str, tuple[float, ConstraintValue]] = {}
    for e in evaluations:
        for cv in e.violated:
            counts[cv.name] = counts.get(cv.name, 0) + 1
            gap = _relative_violation(cv)
            if cv.name not in closest or gap < closest[cv.name][0]:
                closest[cv.name] = (gap, cv)
    if not counts:
        bad = [o for e in evaluations for o, x in e.objectives.items() if not math.isfinite(x)]
        what = ", ".join(sorted(set(bad))) or "the objectives"
        return "objectives", f"no design has finite {what}"
    name = min(counts, key=lambda n: (-counts[n], closest[n][0]))
    cv = closest[name][1]
    unit = "" if cv.unit in ("", "1") else f" {cv.unit}"
    if name == "stable":
        shown = "stable (every root in the left half-plane)"
        value_text = f"its rightmost root at Re s = {-cv.value:.4g} rad/s"
    else:
        shown = f"{name} {cv.sense} {cv.limit:g}{unit}"
        value_text = f"{name} = {cv.value:.4g}{unit}"
    where = "" if cv.scenario == "nominal" else f" (scenario {cv.scenario!r})"
    return name, (
        f"{_NO_DESIGN}{shown} is violated at {counts[name]} of the {m} "
        f"designs evaluated in full; the closest has {value_text}{where}"
    )


def unmeetable_limit(spec: DesignSpec) -> tuple[str, str] | None:
    """``(name, message)`` of a ``max_drag`` or ``max_mass`` that every design of the box
    sample of the problem's reference exceeds (the request, not a method, is at fault), else
    ``None``."""
    c = spec.constraints
    limits = [(n, o, lim) for n, o, lim in (("max_drag", "drag", c.max_drag),
                                            ("max_mass", "mass", c.max_mass)) if lim is not None]
    if not limits:
        return None
    from .grid import _criteria

    values, gains = _box_sample(spec)
    try:
        crit = _criteria(spec, gains, tuple(o for _, o, _ in limits))
    except TeleopError:
        return None
    for name, o, lim in limits:
        col = np.asarray(crit[o], float)
        col = col[np.isfinite(col)]
        if col.size and float(np.min(col)) > lim:
            unit = "N·s/m" if o == "drag" else "kg"
            return name, (
                f"{_NO_DESIGN}{name} <= {lim:g} {unit} is violated at "
                f"every one of the {len(gains)} designs of a sample of the variable box (the "
                f"smallest {o} there is {float(np.min(col)):.4g} {unit})"
            )
    return None


def _relative_violation(cv: ConstraintValue) -> float:
    if not math.isfinite(cv.value):
        return math.inf
    scale = max(abs(cv.limit), 1e-12) if cv.limit != 0 else max(abs(cv.value), 1e-12)
    miss = cv.limit - cv.value if cv.sense == ">=" else cv.value - cv.limit
    return max(miss, 0.0) / scale


def _evaluate_all(
    spec: DesignSpec, gain_sets: Sequence[Mapping[str, float]]
) -> tuple[list[Evaluation], int]:
    out = []
    errors = 0
    for g in gain_sets:
        try:
            out.append(evaluate(spec, g))
        except TeleopError:
            errors += 1
    return out, errors


# --------------------------------------------------------------------------- sweeps


@with_single_blas_thread
def placement_front(
    spec: DesignSpec,
    points: int,
    *,
    progress: Progress | None = None,
    rng: np.random.Generator | None = None,
) -> Front:
    """The front of pole placements swept over the target natural frequency (module docstring).

    ``extra`` holds ``"zeta"`` (1), ``"omega_n"`` (rad/s, each target), ``"residual"`` (each
    relative miss) and ``"errors"`` (designs that could not be evaluated).
    """
    from .placement import place_poles

    t0 = time.perf_counter()
    rng = np.random.default_rng(0) if rng is None else rng
    system = spec.scenarios[0].system
    c = spec.constraints
    zeta = min(max(_PLACEMENT_ZETA, _PLACEMENT_INSIDE * (c.min_damping or 0.0)), 0.99)
    lo, hi = _dominant_range(spec)
    omegas = np.geomspace(lo, hi, points) if points > 1 else np.array([math.sqrt(lo * hi)])
    gain_sets, residuals = [], []
    count = 0
    for k, w in enumerate(omegas):
        try:
            pl = place_poles(system, spec.base_gains, spec.variables, float(w), zeta, rng=rng,
                             starts=2)
        except TeleopError:
            residuals.append(math.nan)
            continue
        count += 1
        # the variables' values, through the problem's own tie rules (force reflection)
        gain_sets.append(spec.gains({v.name: pl.gains[v.targets[0]] for v in spec.variables}))
        residuals.append(pl.residual)
        if progress is not None:
            progress(0.9 * (k + 1) / len(omegas))
    evals, errors = _evaluate_all(spec, gain_sets)
    count += len(evals) * len(spec.scenarios)
    if progress is not None:
        progress(1.0)
    extra = {"zeta": zeta, "omega_n": tuple(float(w) for w in omegas),
             "residual": tuple(residuals), "errors": errors}
    return assemble_front(spec, "placement", evals, points=points, count=count,
                          seconds=time.perf_counter() - t0, extra=extra, exhaustive=False)


def _dominant_range(spec: DesignSpec) -> tuple[float, float]:
    """Smallest and largest ``|s|`` (rad/s) of the rightmost complex root pair at the box's
    corners and centre."""
    from itertools import product

    from ..analysis.delay import delay_spectrum

    system = spec.scenarios[0].system
    ends = [(v.low, v.high) for v in spec.variables]
    mids = [math.sqrt(v.low * v.high) if v.scale == "log" else 0.5 * (v.low + v.high)
            for v in spec.variables]
    found, stable = [], []
    for corner in [*product(*ends), tuple(mids)]:
        loop = system.closed_loop(spec.gains(list(corner)))
        roots = delay_spectrum(loop, count=loop.n_dynamic)
        r = roots.roots
        cplx = r[np.abs(r.imag) > 1e-9 * np.maximum(np.abs(r), 1.0)]
        if cplx.size:
            found.append(float(np.abs(cplx[0])))
            if roots.spectral_abscissa < 0:
                stable.append(found[-1])
    if not found:
        raise RequestError("the loop has no complex poles in the box: nothing to place")
    if len(stable) >= 2:
        found = stable
    lo, hi = min(found), max(found)
    if hi <= lo * 1.01:
        lo, hi = lo / 2, hi * 2
    return lo, hi


@with_single_blas_thread
def lmi_front(spec: DesignSpec, points: int, *, progress: Progress | None = None) -> Front:
    """The front of LMI designs swept over the decay rate (module docstring).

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
        :func:`~teleop_design.design.lmi_design.lmi_design`).
    """
    from dataclasses import replace

    try:
        from .lmi_design import LmiStatus, lmi_design
    except ImportError:  # pragma: no cover - the module ships with the package
        raise RequestError("'lmi' is not a front method yet (teleop_design.design.lmi_design "
                           "is missing)") from None
    t0 = time.perf_counter()
    system = spec.scenarios[0].system
    if not isinstance(system, Teleoperator):
        raise RequestError("the 'lmi' front needs a teleoperator (its objective is F_h to the "
                           "master-slave mismatch)")
    kw = {"force_reflection": spec.force_reflection, "state_feedback": False}
    probe = lmi_design(system, spec.base_gains, spec.variables, alpha=1e4, **kw)
    top = probe.decay_rate if probe.status is LmiStatus.INFEASIBLE_START else 1e4
    if not (math.isfinite(top) and top > 0):
        return assemble_front(spec, "lmi", [], count=1, seconds=time.perf_counter() - t0,
                              extra={"alpha": (), "lmi_status": (probe.status.value,)},
                              diagnosis=_evaluate_all(spec, [dict(probe.gains)])[0],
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
    evals, errors = _evaluate_all(spec, gain_sets)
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
