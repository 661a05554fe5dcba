"""The recommended design on a Pareto front: the knee, or the stiffest design within a drag.

:func:`recommend` picks a point of a :class:`~teleop_design.synthesis.result.Front`: the knee
(:func:`~teleop_design.synthesis.pareto.knee`) by default, or the stiffest design whose slew drag
does not exceed ``max_drag`` (N·s/m). A front that bends away from the ideal corner (or is
straight) has no knee: the point nearest the ideal corner, the objectives normalised over the
front, is recommended instead and the status says so. How pronounced the knee is, is part of
the recommendation (:func:`knee_strength`).

A front is a handful of samples of a curve, and the knee of a nearly straight front is flat:
picked among the samples alone, it falls wherever the sampling puts a point.
:func:`refine_front` therefore adds points where the knee is (or at ``max_drag``) until it
stops moving (``docs/knee.md``); :func:`~teleop_design.synthesis.api.design` calls it between the
front and the recommendation.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from .._threads import with_single_blas_thread
from ..errors import RequestError
from ..models.digital import period_text
from .evaluate import objectives
from .pareto import (
    chord_distance,
    hypervolume,
    knee,
    knee_prominence,
    nondominated,
    to_minimization,
)
from .result import Front, FrontPoint, FrontStatus
from .spec import SENSE, DesignSpec

__all__ = [
    "RecommendationStatus",
    "Recommendation",
    "recommend",
    "knee_strength",
    "PRONOUNCED",
    "WEAK",
    "KNEE_TOLERANCE",
    "MAX_LEVELS",
    "REFINED_METHODS",
    "refine_front",
    "stiffness_drag",
    "check_drag",
]

Array = NDArray[np.float64]

PRONOUNCED = 0.05
"""Knee prominence (:attr:`Recommendation.knee_prominence`) from which a knee is pronounced:
the front bends visibly, its knee 5 % of the chord's length off the chord."""
WEAK = 0.01
"""Knee prominence below which a front is nearly straight (the knee 1 % of the chord's length
off it: a bend no plot shows)."""


def knee_strength(prominence: float | None) -> str:
    """A word for a knee prominence (:attr:`Recommendation.knee_prominence`).

    ``"pronounced"`` from :data:`PRONOUNCED`, ``"weak"`` from :data:`WEAK`, ``"none: the front
    is nearly straight"`` within ``±WEAK`` of 0, ``"none: the front bends away from the ideal
    corner"`` below, and ``"none: the front has at most two points"`` for ``None``.
    """
    if prominence is None:
        return "none: the front has at most two points"
    if prominence >= PRONOUNCED:
        return "pronounced"
    if prominence >= WEAK:
        return "weak"
    if prominence > -WEAK:
        return "none: the front is nearly straight"
    return "none: the front bends away from the ideal corner"


class RecommendationStatus(Enum):
    """How the recommended point was chosen, or why there is none."""

    KNEE = "knee"
    """The knee of the front (the point farthest from the line through its two ends, on the
    side of the ideal corner; :func:`~teleop_design.synthesis.pareto.knee`)."""
    COMPROMISE = "compromise"
    """The front has no knee (two points or fewer, or no point on the ideal side of the line
    through its ends): the point nearest the ideal corner with both objectives normalised to
    [0, 1] over the front (a tie goes to the better first objective)."""
    MAX_DRAG = "max_drag"
    """The stiffest point whose slew drag is at most ``max_drag``."""
    DRAG_UNREACHABLE = "drag_unreachable"
    """No point of the front has a drag as low as ``max_drag`` (``smallest_drag`` says how low
    it goes)."""
    NO_DESIGN = "no_design"
    """The front has no point: the problem is infeasible or the method failed."""
    NEAREST_VERIFIED = "nearest_verified"
    """The first choice (knee, compromise or max-drag point) failed its verification: the
    nearest front point that passes is recommended instead
    (:func:`~teleop_design.synthesis.verification.nearest_verified`);
    ``rejected`` names the points that failed and why."""


@dataclass(frozen=True)
class Recommendation:
    """The design recommended on a front.

    Attributes
    ----------
    status
        How it was chosen (or why there is none).
    point
        The front point, ``None`` without a recommendation.
    index
        Its index in ``front.points``.
    intersystem_stiffness
        ``k_is`` at the point, N/m.
    drag
        Slew drag ``b_fs`` at the point, N·s/m.
    max_drag
        The drag limit asked for, N·s/m (``None``: the knee was asked for).
    smallest_drag
        The least drag of any point on the front, N·s/m (``None`` for an empty front).
    message
        One sentence saying what was chosen, or why nothing was.
    rejected
        Front points verified and rejected before this one, as ``(index, issues)``: the first
        choice and the nearer points
        (:func:`~teleop_design.synthesis.verification.nearest_verified`); empty otherwise.
    knee_prominence
        How pronounced the front's knee is: the largest distance of a front point from the
        chord (the line through the front's two ends), on the side of the ideal corner, over
        the chord's length, both objectives normalised to [0, 1] over the front
        (:func:`~teleop_design.synthesis.pareto.chord_distance`). 0.5 for an L-shaped front,
        0.207 for a quarter circle, 0 for a straight one, negative for a front bent away from
        the ideal corner; ``None`` for at most two points. Given whatever the status.
    knee
        That prominence in words (:func:`knee_strength`): ``"pronounced"``, ``"weak"`` or
        ``"none: ..."`` with the reason.
    """

    status: RecommendationStatus
    point: FrontPoint | None
    index: int | None
    intersystem_stiffness: float | None
    drag: float | None
    max_drag: float | None
    smallest_drag: float | None
    message: str
    rejected: tuple[tuple[int, tuple[str, ...]], ...] = ()
    knee_prominence: float | None = None
    knee: str = ""

    @property
    def found(self) -> bool:
        """Whether a point was recommended."""
        return self.point is not None

    @property
    def gains(self) -> Mapping[str, float] | None:
        """The recommended gains (``None`` without a recommendation)."""
        return None if self.point is None else self.point.gains


def stiffness_drag(front: Front, spec: DesignSpec) -> tuple[Array, Array]:
    """``k_is`` (N/m) and ``b_fs`` (N·s/m) of every front point, from the point where the
    front carries them, else computed on the nominal system."""
    nominal = spec.scenarios[0].system
    k, b = [], []
    for p in front.points:
        have = dict(p.objectives)
        missing = tuple(n for n in ("intersystem_stiffness", "drag") if n not in have)
        if missing:
            have.update(objectives(nominal, p.gains, missing))
        k.append(float(have["intersystem_stiffness"]))
        b.append(float(have["drag"]))
    return np.asarray(k, float), np.asarray(b, float)


@with_single_blas_thread
def recommend(front: Front, spec: DesignSpec, *, max_drag: float | None = None) -> Recommendation:
    """The knee of ``front``, or its stiffest point with a slew drag of at most ``max_drag``.

    Where the front has no knee (see :attr:`RecommendationStatus.COMPROMISE`) the point
    nearest the ideal corner is recommended instead, and the status says so.

    Parameters
    ----------
    front
        A Pareto front of ``spec``.
    spec
        The design problem (its nominal system gives ``k_is`` and ``b_fs`` where the front's
        objectives are others).
    max_drag
        Largest acceptable slew drag, N·s/m; ``None`` for the knee.

    Returns
    -------
    Recommendation
        With status ``DRAG_UNREACHABLE`` (naming the smallest drag on the front) when no
        point meets ``max_drag``, ``NO_DESIGN`` when the front is empty. On a front over the
        sample period (stiffness against sample rate) the knee is that front's, and the
        message names the point's period and rate.

    Raises
    ------
    RequestError
        ``max_drag`` is not a positive finite number.
    """
    max_drag = check_drag(max_drag)
    if not front.points:
        why = front.message or f"the front is {front.status.value}"
        return Recommendation(RecommendationStatus.NO_DESIGN, None, None, None, None, max_drag,
                              None, f"no design to recommend: {why}")
    k, b = stiffness_drag(front, spec)
    smallest = float(np.min(b))
    values = _values(front)
    senses = [SENSE[o] for o in front.objectives]
    prominence = knee_prominence(values, senses)
    shape = dict(knee_prominence=prominence, knee=knee_strength(prominence))
    if max_drag is None:
        i = knee(values, senses)
        where = f"point {{}} of {len(front.points)}"
        if i is not None:
            status = RecommendationStatus.KNEE
            how = f"the knee of the front ({where.format(i + 1)})"
        else:
            i = _compromise(to_minimization(values, senses))
            status = RecommendationStatus.COMPROMISE
            how = (f"the front has no knee (no point lies on the ideal side of the line through "
                   f"its ends); the point nearest the ideal corner in normalised objectives "
                   f"({where.format(i + 1)})")
        msg = f"{how}: intersystem_stiffness = {k[i]:.5g} N/m, drag = {b[i]:.5g} N·s/m"
        if prominence is not None:
            msg += f"; knee prominence {prominence:.2g} ({shape['knee']})"
    else:
        ok = np.flatnonzero(b <= max_drag)
        if ok.size == 0:
            return Recommendation(
                RecommendationStatus.DRAG_UNREACHABLE, None, None, None, None, max_drag,
                smallest,
                f"no design on the front has a slew drag of at most {max_drag:.5g} N·s/m: the "
                f"smallest is {smallest:.5g} N·s/m", **shape,
            )
        i = int(ok[np.argmax(k[ok])])
        status = RecommendationStatus.MAX_DRAG
        msg = (f"the stiffest design with drag <= {max_drag:.5g} N·s/m (point {i + 1} of "
               f"{len(front.points)}): intersystem_stiffness = {k[i]:.5g} N/m, drag = {b[i]:.5g} N·s/m")
    Ts = front.points[i].sample_period
    if Ts is not None:  # a front over the sample period: the rate is the point's
        msg += f", at {period_text(Ts)}"
    return Recommendation(status, front.points[i], int(i), float(k[i]), float(b[i]), max_drag,
                          smallest, msg, **shape)


def _values(front: Front) -> Array:
    """The front's objectives, shape ``(P, 2)``, SI units."""
    return np.array([[p.objectives[o] for o in front.objectives] for p in front.points], float)


def _compromise(v: Array) -> int:
    """Index of the point nearest the ideal corner, both objectives (minimised, ``v``)
    normalised to [0, 1] over the front; a tie goes to the better first objective."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    u = (v - lo) / np.where(hi > lo, hi - lo, 1.0)
    d = np.hypot(u[:, 0], u[:, 1])
    near = np.flatnonzero(d <= d.min() * (1 + 1e-9) + 1e-12)
    return int(near[np.argmin(v[near, 0])])


def check_drag(max_drag: float | None) -> float | None:
    if max_drag is None:
        return None
    if isinstance(max_drag, bool) or not isinstance(max_drag, (int, float)) or not (
        math.isfinite(max_drag) and max_drag > 0
    ):
        raise RequestError(f"max_drag must be a positive drag in N·s/m, got {max_drag!r}",
                           key="max_drag")
    return float(max_drag)


# =========================================================================== refinement

KNEE_TOLERANCE = 0.005
"""How closely :func:`refine_front` locates the knee: to 0.5 % of the front's drag range
(``docs/knee.md``). Near the knee the trade-off is flat, so 0.5 % of the range moves the
design's stiffness and drag by about 0.5 % of theirs: far below the 5 % the verification
resolves (:data:`~teleop_design.synthesis.trials.CONSISTENCY`) and below what an operator feels;
each halving costs one more solve of the method."""
MAX_LEVELS = 10
"""Most drag levels :func:`refine_front` adds."""
_BRACKET = 0.1  # the knee's neighbours within 10 % of the range: a parabola models the merit
REFINED_METHODS = ("nlp", "grid")
"""The methods whose front at a drag limit is the stiffest design within it over the whole
box (an ε-constraint problem), so a front point can be added at any drag. ``placement`` and
``lmi`` give one design per value of their own parameter, which a drag limit only filters."""


@with_single_blas_thread
def refine_front(
    front: Front,
    spec: DesignSpec,
    *,
    max_drag: float | None = None,
    rng: np.random.Generator | None = None,
    workers: int = 1,
    tolerance: float = KNEE_TOLERANCE,
    max_levels: int = MAX_LEVELS,
) -> Front:
    """``front`` with points added where its recommendation lies, until it stops moving.

    Each added point is the stiffest design with a slew drag of at most a level ``L``: on an
    ``nlp`` front of drag as its second objective, one more ε-level of that front's sweep
    (:func:`~teleop_design.synthesis.nlp.nlp_level`, warm from the front's neighbours of
    ``L``); otherwise, or where it finds none, the best end of
    :func:`~teleop_design.synthesis.front.pareto_front` (same method, two points) on ``spec``
    with the constraint ``max_drag = L`` (the point keeps ``spec``'s own constraints).
    With ``max_drag`` the one level is ``max_drag`` itself (where the front's drag range
    holds it and no point is within ``tolerance`` below). Otherwise the knee is searched
    along the drag (``docs/knee.md``): from the point farthest from the chord on the ideal
    side, a level at the vertex of the parabola through it and its two neighbours, or
    halfway to a neighbour that lies farther (a front whose samples all lie below the
    chord) or more than 10 % of the range away; the search stops when the vertex is within
    ``tolerance`` of the drag range from the best point, or a level adds no new point. A
    front whose samples bend away from the ideal corner by more than :data:`WEAK` is not
    searched for a knee; a front left without one is searched alike for the point nearest
    the ideal corner (:attr:`RecommendationStatus.COMPROMISE`), which on a front bent away
    may still depend on the sampling (its two ends are often nearly as near).

    Parameters
    ----------
    front
        A front of ``spec`` (from :func:`~teleop_design.synthesis.front.pareto_front`).
    spec
        Its problem.
    max_drag
        The drag limit of the recommendation, N·s/m (``None``: the knee).
    rng, workers
        Passed to :func:`~teleop_design.synthesis.front.pareto_front`.
    tolerance
        How closely to locate the knee, a fraction of the front's drag range
        (:data:`KNEE_TOLERANCE`).
    max_levels
        Most levels added (:data:`MAX_LEVELS`).

    Returns
    -------
    Front
        ``front`` itself where nothing is refined (a front that is not OK, of fewer than two
        points, of a method outside :data:`REFINED_METHODS`, or without ``drag`` among its
        objectives); otherwise a front with the added points (non-dominated, sorted by the
        first objective, hypervolume recomputed) and ``extra["refined"]``: the drag levels
        asked for (N·s/m), the points added and the tolerance.
    """
    max_drag = check_drag(max_drag)
    if (front.status is not FrontStatus.OK or len(front.points) < 2
            or front.method not in REFINED_METHODS or "drag" not in front.objectives):
        return front
    t0 = time.perf_counter()
    run = _Levels(front, spec, rng, workers)
    b = [p.objectives["drag"] for p in front.points]
    lo, span = min(b), max(b) - min(b)
    if span <= 0:
        return front
    if max_drag is not None:
        below = [x for x in b if x <= max_drag]
        if below and max(below) < max_drag - tolerance * span and max_drag < lo + span:
            run.add(max_drag)
    else:
        # a front whose samples bend away from the ideal corner by more than WEAK has no
        # knee to find; a nearly straight one may hide it between its samples
        bent = (knee_prominence(_values(front), run.senses) or 0.0) <= -WEAK
        for merit in (_knee_merit, _compromise_merit):
            if merit is _knee_merit and bent:
                continue
            if merit is _compromise_merit and knee(_values(run.front()), run.senses) is not None:
                break
            while len(run.levels) < max_levels:
                nxt = _next_levels(run.front(), run.senses, merit, tolerance)
                if not nxt or not all(run.add(lo + x * span) for x in nxt):
                    break
    out = run.front()
    extra = {**front.extra, "refined": {"levels": tuple(run.levels), "added": run.added,
                                        "tolerance": tolerance}}
    return replace(out, seconds=front.seconds + time.perf_counter() - t0,
                   evaluations=front.evaluations + run.evaluations, extra=extra,
                   gain_units=front.gain_units)


def _knee_merit(front: Front, senses: list) -> tuple[Array, bool]:
    """Signed chord distance of each point; the search is over the interior points."""
    d = chord_distance(_values(front), senses)
    return (np.zeros(len(front.points)) if d is None else d), True


def _compromise_merit(front: Front, senses: list) -> tuple[Array, bool]:
    """Minus the distance to the ideal corner, normalised objectives; over every point."""
    v = to_minimization(_values(front), senses)
    lo, hi = v.min(axis=0), v.max(axis=0)
    u = (v - lo) / np.where(hi > lo, hi - lo, 1.0)
    return -np.hypot(u[:, 0], u[:, 1]), False


def _next_levels(front: Front, senses: list, merit: Callable, tol: float) -> list[float]:
    """The next drag levels, as fractions of the drag range (empty: the search stopped)."""
    m, interior = merit(front, senses)
    b = np.array([p.objectives["drag"] for p in front.points])
    order = np.argsort(b, kind="stable")
    x = (b[order] - b.min()) / (b.max() - b.min())
    m = m[order]
    n = x.size
    if n < 3:
        return [0.5]
    pool = range(1, n - 1) if interior else range(n)
    j = max(pool, key=lambda i: m[i])
    sides = [s for s in (j - 1, j + 1) if 0 <= s < n]
    higher = [s for s in sides if m[s] > m[j]]
    if higher or len(sides) == 1:
        return [0.5 * (x[j] + x[s]) for s in (higher or sides) if abs(x[s] - x[j]) > tol]
    left, right = sides
    wide = left if x[j] - x[left] > x[right] - x[j] else right
    if abs(x[wide] - x[j]) > _BRACKET:  # too wide for a parabola to model: halve it
        return [0.5 * (x[j] + x[wide])]
    v = _vertex(x[left], m[left], x[j], m[j], x[right], m[right])
    if v is None or abs(v - x[j]) <= tol:
        return []
    if min(v - x[left], x[right] - v) < 0.25 * tol:  # next to a neighbour: halve that gap
        v = 0.5 * (x[j] + (x[left] if v < x[j] else x[right]))
    return [float(v)]


def _vertex(x0: float, y0: float, x1: float, y1: float, x2: float, y2: float) -> float | None:
    """Abscissa of the vertex of the parabola through three points (``None``: a line)."""
    p, q = (x1 - x0) * (y1 - y2), (x1 - x2) * (y1 - y0)
    den = p - q
    if den == 0 or not math.isfinite(den):
        return None
    return float(x1 - 0.5 * ((x1 - x0) * p - (x1 - x2) * q) / den)


class _Levels:
    """The points of a front and those added at drag levels."""

    def __init__(self, front: Front, spec: DesignSpec, rng: np.random.Generator | None,
                 workers: int) -> None:
        self.base, self.spec, self.rng, self.workers = front, spec, rng, workers
        self.senses = [SENSE[o] for o in front.objectives]
        self.points = list(front.points)
        self.levels: list[float] = []
        self.added = 0
        self.evaluations = 0

    def add(self, level: float) -> bool:
        """Add the stiffest design with drag <= ``level``; False if it is not new."""
        from .front import pareto_front  # the methods are loaded on first use

        self.levels.append(float(level))
        warm = None
        if self.base.method == "nlp" and self.spec.objectives[1] == "drag":
            from .nlp import nlp_level

            # the ε-level of the front's own formulation, warm from its neighbours
            warm = nlp_level(self.spec, float(level), self.points)
        if warm is not None:
            f, count = warm
            self.evaluations += count
        if warm is None or not f.points:
            # no front to warm start from, or no warm solve passed: a sweep of its own
            c = replace(self.spec.constraints, max_drag=float(level))
            f = pareto_front(replace(self.spec, constraints=c), method=self.base.method,
                             points=2, rng=self.rng, workers=self.workers)
            self.evaluations += f.evaluations
        if f.status is not FrontStatus.OK or not f.points:
            return False
        j = 1 - self.base.objectives.index("drag")
        name, sense = self.base.objectives[j], self.senses[j]
        best = (max if sense == "max" else min)(f.points, key=lambda p: p.objectives[name])
        if any(_same(best, p, self.base.objectives) for p in self.points):
            return False
        self.points.append(self._own_constraints(best))
        self.added += 1
        return True

    def _own_constraints(self, p: FrontPoint) -> FrontPoint:
        """``p`` with its drag constraint as ``spec`` states it (none, or ``spec``'s limit)."""
        limit = self.spec.constraints.max_drag
        cons = []
        for cv in p.constraints:
            if cv.name == "max_drag":
                if limit is None:
                    continue
                active = abs(cv.value - limit) <= 1e-6 * abs(limit)
                cv = replace(cv, limit=limit, satisfied=cv.value <= limit, active=active)
            cons.append(cv)
        return replace(p, constraints=tuple(cons),
                       active=tuple(cv.name for cv in cons if cv.active))

    def front(self) -> Front:
        v = np.array([[p.objectives[o] for o in self.base.objectives] for p in self.points])
        keep = np.flatnonzero(nondominated(v, self.senses))
        keep = keep[np.argsort(v[keep, 0], kind="stable")]
        pts = tuple(self.points[i] for i in keep)
        hv = hypervolume(v[keep], self.senses, np.asarray(self.base.reference, float))
        return replace(self.base, points=pts, hypervolume=float(hv))


def _same(a: FrontPoint, b: FrontPoint, names: tuple[str, ...]) -> bool:
    return all(math.isclose(a.objectives[o], b.objectives[o], rel_tol=1e-9, abs_tol=0.0)
               for o in names)
