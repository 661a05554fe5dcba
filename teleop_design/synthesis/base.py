"""What every design method shares: the progress protocol, the reference point and
hypervolume, the spread of picks, the assembly of verified points into a front and the
naming of the binding constraint of an infeasible problem.

The methods (``grid``, ``nlp``, ``placement``, ``lmi``) import this module and never the
dispatcher (:mod:`teleop_design.synthesis.front`).

Reference point (:func:`reference_point`), in the objectives' SI units
    *The problem's reference* (no fronts given; what ``Front.hypervolume`` is measured
    against, the same for every method): a maximised objective (stiffness, bandwidth) has
    reference 0 (no stiffness, no bandwidth; below 0 only if a sampled design is negative,
    then 1.1 times the smallest); a minimised one (drag, mass) has its ``max_drag`` /
    ``max_mass`` limit where the problem sets one (no feasible design lies beyond it), else
    1.1 times its largest value over a sample of the variable box: ``m`` values per axis on
    each variable's scale, ``m = max(2, ⌊729^(1/d)⌋)`` (9 × 9 for two variables), from one
    batch of :class:`~teleop_design.synthesis.batch.BatchEvaluator`. It depends on nothing
    but the problem.

    *A shared reference for comparing fronts* (fronts given): the worst value of each
    objective over the union of the fronts' points, moved away from them by 10 % of the
    union's range in that objective (by 10 % of its magnitude, or 1, if the range is zero).
    Tighter than the problem's, so differences between fronts are not diluted by area that
    every front covers; compute every hypervolume of a comparison against the same one
    (:func:`hypervolume_of`).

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import TeleopError
from .evaluate import evaluate
from .pareto import hypervolume, nondominated, to_minimization
from .result import ConstraintValue, Evaluation, Front, FrontPoint, FrontStatus
from .sample import batch_criteria, grid_axes, grid_objectives
from .spec import SENSE, DesignSpec

__all__ = [
    "Progress", "reference_point", "hypervolume_of", "assemble_front", "binding_constraint",
    "unmeetable_limit", "spread", "evaluate_all", "evaluate_each", "NO_DESIGN", "FATES", "fates",
    "violations", "account", "SweepDesigns", "sweep_designs",
]

Array = NDArray[np.float64]
Progress = Callable[[float], None]
"""A progress callback: called with the fraction done (0 to 1, non-decreasing)."""

_REFERENCE_SAMPLE = 729  # box sample of the problem's reference (9 × 9 for two variables)
_REFERENCE_FACTOR = 1.1
_UNION_MARGIN = 0.1
NO_DESIGN = "no design meets every constraint: "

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

    _, gains = _box_sample(spec)
    return grid_objectives(spec, gains)


def _box_sample(spec: DesignSpec) -> tuple[Array, list[dict[str, float]]]:
    """The box sample of the problem's reference: ``m`` values per axis (module docstring),
    as variable values ``(m^d, d)`` and gain sets."""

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
                       f"every constraint ({message.removeprefix(NO_DESIGN)}); the problem may "
                       f"still have feasible designs (try method 'grid' or 'nlp')")
        return Front(method, tuple(spec.objectives), (), 0.0, reference, status, message, count,
                     seconds, extra)
    keep = _picks(spec, feas, points)
    fps = tuple(
        FrontPoint(dict(feas[i].gains), dict(feas[i].objectives), feas[i].constraints,
                   tuple(c.name for c in feas[i].constraints if c.active))
        for i in keep
    )
    hv = hypervolume_of(fps, spec, reference)
    return Front(method, tuple(spec.objectives), fps, hv, reference, FrontStatus.OK, "", count,
                 seconds, extra)


def _picks(spec: DesignSpec, feas: Sequence[Evaluation], points: int | None) -> NDArray[np.intp]:
    """Indices into the feasible ``feas`` of the front's points, sorted by the first
    objective: the non-dominated set (exact ties kept once), spread along the second
    objective to ``points`` where it has more."""
    senses = [SENSE[o] for o in spec.objectives]
    v = np.array([[e.objectives[o] for o in spec.objectives] for e in feas], dtype=float)
    keep = np.flatnonzero(nondominated(v, senses))
    if points is not None and keep.size > points:
        keep = keep[spread(v[keep, 1], points)]
    return keep[np.argsort(v[keep, 0], kind="stable")]


FATES = ("front", "infeasible", "dominated", "duplicate", "not picked")
"""What :func:`assemble_front` makes of a design (:func:`fates`)."""


def fates(spec: DesignSpec, evaluations: Sequence[Evaluation], points: int | None = None
          ) -> tuple[str, ...]:
    """What :func:`assemble_front` (with the same ``points``) makes of each design, one of
    :data:`FATES`: ``"front"``, a point of the front; ``"infeasible"``, a constraint violated
    (or an objective not finite); ``"dominated"``, another feasible design is at least as
    good in both objectives and better in one; ``"duplicate"``, the same objectives as an
    earlier feasible design, kept once; ``"not picked"``, non-dominated but left out by the
    spread to ``points``."""
    out = ["infeasible"] * len(evaluations)
    idx = [i for i, e in enumerate(evaluations) if e.feasible]
    if not idx:
        return tuple(out)
    feas = [evaluations[i] for i in idx]
    senses = [SENSE[o] for o in spec.objectives]
    v = to_minimization(np.array([[e.objectives[o] for o in spec.objectives] for e in feas],
                                 dtype=float), senses)
    picked = set(int(k) for k in _picks(spec, feas, points))
    nd = nondominated(v, ["min"] * v.shape[1])
    for k, i in enumerate(idx):
        if k in picked:
            out[i] = "front"
        elif nd[k]:
            out[i] = "not picked"
        elif np.any(np.all(v <= v[k], axis=1) & np.any(v < v[k], axis=1)):
            out[i] = "dominated"
        else:
            out[i] = "duplicate"
    return tuple(out)


def violations(evaluations: Sequence[Evaluation]) -> dict[str, int]:
    """How many of the infeasible designs violate each constraint (a design may violate
    several; ``"objectives"``: infeasible with every constraint met, an objective not
    finite), in the order first met."""
    out: dict[str, int] = {}
    for e in evaluations:
        if e.feasible:
            continue
        names = [cv.name for cv in e.violated] or ["objectives"]
        for n in dict.fromkeys(names):
            out[n] = out.get(n, 0) + 1
    return out


def account(outcome: Sequence[str], violated: Mapping[str, int], on_front: int) -> str:
    """The clause of a sweep's message that accounts for its designs: of those that could be
    evaluated (``outcome`` one of :data:`FATES`), how many are infeasible (and which
    constraints they violate, :func:`violations`), dominated, duplicates or not picked; how
    many could not be evaluated (``"not evaluated"``); and how many are on the front."""
    n = {o: sum(1 for x in outcome if x == o) for o in (*FATES, "not evaluated")}
    designs = sum(n[o] for o in FATES)
    if n["infeasible"]:
        why = ", ".join(f"{k} violated at {v}" for k, v in violated.items())
        parts = [f"{n['infeasible']} infeasible ({why})"]
    else:
        parts = ["0 infeasible"]
    parts += [f"{n['dominated']} dominated", f"{n['duplicate']} duplicate"
              f"{'' if n['duplicate'] == 1 else 's'}"]
    if n["not picked"]:
        parts.append(f"{n['not picked']} not picked by the spread")
    text = f"of the {designs} designs {', '.join(parts)}: {on_front} on the front"
    if n["not evaluated"]:
        text += f" ({n['not evaluated']} more could not be evaluated)"
    return text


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
        f"{NO_DESIGN}{shown} is violated at {counts[name]} of the {m} "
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

    values, gains = _box_sample(spec)
    try:
        crit = batch_criteria(spec, gains, tuple(o for _, o, _ in limits))
    except TeleopError:
        return None
    for name, o, lim in limits:
        col = np.asarray(crit[o], float)
        col = col[np.isfinite(col)]
        if col.size and float(np.min(col)) > lim:
            unit = "N·s/m" if o == "drag" else "kg"
            return name, (
                f"{NO_DESIGN}{name} <= {lim:g} {unit} is violated at "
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


def evaluate_each(
    spec: DesignSpec, gain_sets: Sequence[Mapping[str, float]]
) -> list[Evaluation | None]:
    """:func:`evaluate` of each gain set, ``None`` where an analysis cannot be made."""
    out: list[Evaluation | None] = []
    for g in gain_sets:
        try:
            out.append(evaluate(spec, g))
        except TeleopError:
            out.append(None)
    return out


def evaluate_all(
    spec: DesignSpec, gain_sets: Sequence[Mapping[str, float]]
) -> tuple[list[Evaluation], int]:
    """The evaluations of the gain sets that could be evaluated, and how many could not."""
    each = evaluate_each(spec, gain_sets)
    return [e for e in each if e is not None], sum(e is None for e in each)


@dataclass(frozen=True)
class SweepDesigns:
    """The designs of a sweep (one per value of a method's own parameter) evaluated, and what
    :func:`assemble_front` makes of each.

    ``evaluations`` the designs that could be evaluated; ``evaluated`` the model evaluations
    this took (one per design and scenario); ``outcome`` one entry per design: ``missing``
    where the method gave none, ``"not evaluated"`` where an analysis failed, else one of
    :data:`FATES`; ``violated`` as :func:`violations`; ``errors`` the designs not evaluated.
    """

    evaluations: tuple[Evaluation, ...]
    evaluated: int
    outcome: tuple[str, ...]
    violated: dict[str, int]
    errors: int


def sweep_designs(spec: DesignSpec, designs: Sequence[Mapping[str, float] | None], points: int,
                  missing: str) -> SweepDesigns:
    """Evaluate a sweep's designs (``None`` where the method found none) and account for each
    (:class:`SweepDesigns`)."""
    each = evaluate_each(spec, [g for g in designs if g is not None])
    evals = [e for e in each if e is not None]
    fate = iter(fates(spec, evals, points))
    done = iter(each)
    outcome = tuple(missing if g is None else "not evaluated" if next(done) is None
                    else next(fate) for g in designs)
    return SweepDesigns(tuple(evals), len(evals) * len(spec.scenarios), outcome,
                        violations(evals), sum(e is None for e in each))
