"""The nlp method's sweep: :func:`nlp_front` (the two optima by multistart, the ε-levels in
the widest gaps warm started from their neighbours, the passes that move the levels to a
better local front) and :func:`nlp_point` (one level)."""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any, Literal

import numpy as np

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ..base import (
    Progress,
    assemble_front,
    binding_constraint,
    reference_point,
    unmeetable_limit,
)
from ..pareto import nondominated
from ..result import Front, FrontStatus
from ..spec import SENSE, DesignSpec
from .checker import _Checker, _evaluate_cost
from .formulation import _Formulation
from .point import NlpPoint, NlpStatus, _Solved, _Warm
from .settings import DEFAULT, NlpSettings
from .variables import _start_vector

__all__ = ["nlp_point", "nlp_front", "nlp_level"]


@with_single_blas_thread
def nlp_point(
    spec: DesignSpec,
    bound_on_second_objective: float | None,
    start: NlpPoint | Mapping[str, float] | Sequence[float] | None = None,
    *,
    optimize: Literal[0, 1] = 0,
    settings: NlpSettings | None = None,
) -> NlpPoint:
    """Solve one level of the ε-constraint problem and verify it independently.

    Parameters
    ----------
    spec
        The design problem.
    bound_on_second_objective
        ``ε``: the second objective must be ``<= ε`` (``>= ε`` where it is maximised), in its
        unit; ``None`` leaves it free.
    start
        A previous :class:`NlpPoint` (a warm start: its tracked roots and loop cases too),
        variable values (by name or in variable order), or ``None`` for the base gains
        clipped into the bounds.
    optimize
        Which objective to optimise: 0 (the first, the ε-constraint problem) or 1 (the second
        alone; the bound then does not apply).
    settings
        The search settings (default :class:`NlpSettings`()); ignored with a warm start
        (the start's formulation keeps its own).

    Raises
    ------
    RequestError
        An objective the NLP cannot express, a start of the wrong length or outside the
        bounds' scale, a bad bound.
    """
    _check_settings(settings)
    if optimize not in (0, 1):
        raise RequestError(f"optimize must be 0 or 1, got {optimize!r}")
    if bound_on_second_objective is not None and not math.isfinite(bound_on_second_objective):
        raise RequestError(f"the bound must be a finite number, got {bound_on_second_objective!r}")
    t0 = time.perf_counter()
    if isinstance(start, NlpPoint) and isinstance(start.warm, _Warm) and start.warm.form.spec is spec:
        form, state = start.warm.form, start.warm.state
    else:
        form = _Formulation(spec, DEFAULT if settings is None else settings)
        state = form.initial_state(_start_vector(spec, start))
    pt = form.level(state, bound_on_second_objective, optimize)
    return replace(pt, seconds=time.perf_counter() - t0)


@with_single_blas_thread
def nlp_front(
    spec: DesignSpec,
    points: int,
    *,
    progress: Progress | None = None,
    rng: np.random.Generator | None = None,
    workers: int = 1,
    settings: NlpSettings | None = None,
) -> Front:
    """The Pareto front of ``spec.objectives`` by an ε-constraint sweep of NLPs.

    The single-objective optima come first: the first from ``settings.starts`` starts (the base
    gains clipped into the bounds and random points of the box), the second from the first
    optimum, the base gains and ``settings.starts − 1`` random points; each is made lexicographic
    and checked, best first, until one passes. Then ``points − 2`` ε-levels between them,
    each in the widest gap of the front so far (each objective scaled by its range over the
    front), warm started from the gap's end (its gains and tracked roots). Every point on
    the front passed :func:`evaluate`; the front keeps the non-dominated ones, sorted by the
    first objective, with the hypervolume against the problem's reference
    (:func:`~teleop_design.synthesis.base.reference_point`).

    Parameters
    ----------
    spec
        The design problem.
    points
        Points to compute, both optima included (at least 2); the front has at most this
        many.
    progress
        Called with the fraction done (0 to 1) after each solve.
    rng
        Random generator for the extra starts (default ``np.random.default_rng(0)``).
    workers
        Processes for the independent checks of the levels (they cost more than the solves):
        1 checks in this process; more fork that many workers (where the platform forks;
        else 1), which run while the levels are solved. The front is the same.
    settings
        The search settings (default :class:`NlpSettings`()).

    Returns
    -------
    Front
        ``status`` OK with at least one verified point; INFEASIBLE when no start reached a
        feasible design (``message`` names the binding constraint, with its value at the
        closest design); FAILED when the solver failed without a point to check. ``extra``:
        ``"starts"`` (single-objective solves), ``"levels"`` (ε-levels asked for),
        ``"cases"`` (the loops whose roots were constrained, added ones included),
        ``"unverified"`` (levels without a verified point: not converged, or failed the
        check), ``"second_optimum"`` (whether the second objective's optimum was verified;
        without it the front is the first optimum alone), ``"rounds"`` (IPOPT runs), ``"filled"``
        (levels added in gaps of the verified front).

    Raises
    ------
    RequestError
        ``points < 2``, or an objective the NLP cannot express.
    """
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise RequestError(f"points must be an integer of at least 2, got {points!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise RequestError(f"workers must be a positive integer, got {workers!r}")
    _check_settings(settings)
    points = int(points)
    t0 = time.perf_counter()
    rng = np.random.default_rng(0) if rng is None else rng
    form = _Formulation(spec, DEFAULT if settings is None else settings)
    starts = form.settings.starts
    total = 2 * starts + 2 * points - 2
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(min(done / total, 1.0))

    base = _start_vector(spec, None)
    randoms = [rng.uniform(0.0, 1.0, len(spec.variables)) for _ in range(2 * (starts - 1))]
    tried: list[NlpPoint] = []
    # the first objective's optimum: every start solved, then checked best first until one
    # passes (it is a point of the front)
    first = [form.solve(form.initial_state(x), None, 0) for x in [base] + randoms[: starts - 1]]
    for _ in first:
        tick()
    a = _optimum(form, first, tried, None)
    if a is None:
        if progress is not None:
            progress(1.0)
        return _no_front(spec, form, tried, t0)
    # the second objective's optimum, the other end of the ε range: from the first optimum,
    # the base gains and random points; checked best first like the first
    seeds = [a.warm.state, form.initial_state(base)]
    seeds += [form.initial_state(x) for x in randoms[starts - 1:]]
    second = []
    for st in seeds:
        second.append(form.solve(st, None, 1))
        tick()
    b = _optimum(form, second, [], tick)
    found: list[NlpPoint] = [a]
    if b is not None:
        found.append(b)
        levels, unverified = _checked_levels(form, a, b, points - 2, workers, tick)
        found, improved, probes = _improve(form, found + levels, rng, len(spec.variables) >= 3)
        found, filled = _fill_gaps(form, found, points)
    else:
        unverified = points - 2
        improved = probes = filled = 0
    extra: dict[str, object] = {"starts": 2 * starts + 1, "levels": points - 2,
                                "unverified": unverified, "second_optimum": b is not None,
                                "rounds": form.rounds, "improved": improved, "probes": probes,
                                "filled": filled,
                                "cases": tuple(c.label for c in form.cases)}
    if progress is not None:
        progress(1.0)
    _remember(spec, form, found)
    return _make_front(spec, form, found, t0, extra)


# The last fronts' formulations and points, keyed by the problem (its identity: the entry
# holds it, so the id cannot be reused while the entry lives): the knee's refinement
# (:func:`nlp_level`) solves its levels in the front's own formulation, warm from the front's
# points, instead of a new multistart sweep.
_WARM_SIZE = 2
_WARM: OrderedDict[int, tuple[DesignSpec, _Formulation, list[NlpPoint]]] = OrderedDict()


def _remember(spec: DesignSpec, form: _Formulation, found: list[NlpPoint]) -> None:
    _WARM[id(spec)] = (spec, form, [p for p in found if p.verified and isinstance(p.warm, _Warm)])
    _WARM.move_to_end(id(spec))
    while len(_WARM) > _WARM_SIZE:
        _WARM.popitem(last=False)


def nlp_level(spec: DesignSpec, bound: float,
              points: Sequence[Any] | None = None) -> tuple[Front, int] | None:
    """The best design with the second objective within ``bound`` (``<=``, ``>=`` where it
    is maximised), solved in the formulation of the last :func:`nlp_front` of ``spec``
    (the same object) warm from its two points nearest the bound on either side, the better
    converged solve checked first (the other where it fails): ``(a front of that point,
    evaluations)``, the front empty (status FAILED) where neither passes; ``None`` where no
    front of ``spec`` is remembered. ``points`` (front points, by their gains): warm start
    only from those of them the sweep computed (``None`` where it computed none of them).

    A level of the front itself is solved the same way (:func:`nlp_front`, warm from the
    end of its gap); the knee's refinement (:func:`~teleop_design.synthesis.recommend.
    refine_front`) adds its levels so.
    """
    hit = _WARM.get(id(spec))
    if hit is None or hit[0] is not spec or not hit[2]:
        return None
    t0 = time.perf_counter()
    _, form, pts = hit
    if points is not None:
        wanted = {_key(p.gains) for p in points}
        pts = [p for p in pts if _key(p.gains) in wanted]
        if not pts:
            return None
    ev0 = form.evaluations
    j0, j1 = spec.objectives
    below = [p for p in pts if (p.objectives[j1] <= bound) == (SENSE[j1] == "min")]
    above = [p for p in pts if p not in below]
    near = [min(side, key=lambda p: abs(p.objectives[j1] - bound)) for side in (above, below)
            if side]
    sols = [form.solve(p.warm.state, float(bound), 0) for p in near]  # type: ignore[union-attr]
    found: list[NlpPoint] = []
    for sol in sorted((x for x in sols if x.converged), key=lambda x: _rank(spec, x)):
        pt = form.check(sol, time.perf_counter(), form.evaluations)
        if pt.verified:
            found.append(pt)
            hit[2].append(pt)  # a later level may start from it
            break
    extra: dict[str, object] = {"level": float(bound), "solves": len(sols)}
    if not found:
        return (Front("nlp", spec.objectives, (), 0.0, reference_point(spec), FrontStatus.FAILED,
                      "no warm-started solve of the level passed the check",
                      form.evaluations - ev0, time.perf_counter() - t0, extra),
                form.evaluations - ev0)
    return _make_front(spec, form, found, t0, extra), form.evaluations - ev0


def _check_settings(settings: object) -> None:
    if settings is not None and not isinstance(settings, NlpSettings):
        raise RequestError(f"settings must be an NlpSettings, got {type(settings).__name__}",
                           key="settings")


def _optimum(form: _Formulation, sols: list[_Solved], tried: list[NlpPoint],
             tick: Callable[[], None] | None) -> NlpPoint | None:
    """The best of single-objective solves that passes the check once made lexicographic:
    checked best first (``tried`` collects the checks). With ``tick`` (the second optimum),
    the unconverged solves are not checked and each check ticks."""
    for sol in sorted(sols, key=lambda x: _rank(form.spec, x)):
        if tick is not None and not sol.converged:
            break
        pt = form.check(_lexicographic(form, sol), time.perf_counter(), form.evaluations)
        tried.append(pt)
        if tick is not None:
            tick()
        if pt.verified:
            return pt
    return None


def _checked_levels(form: _Formulation, a: NlpPoint, b: NlpPoint, count: int, workers: int,
                    tick: Callable[[], None]) -> tuple[list[NlpPoint], int]:
    """The ε-levels between the optima, solved here and checked by the workers while the
    next are solved: the verified points and how many levels have none."""
    spec = form.spec
    found: list[NlpPoint] = []
    unverified = 0
    jobs: list[tuple[_Solved, Any]] = []
    with _Checker(spec, workers) as checker:
        for sol in _levels(form, a, b, count, tick):
            jobs.append((sol, checker.submit(form.gains(sol.state.t))))
        for sol, job in jobs:
            ev = checker.result(job)
            form.evaluations += _evaluate_cost(spec)
            pt = form.check(sol, time.perf_counter(), form.evaluations, ev)
            tick()
            if pt.verified:
                found.append(pt)
            else:
                unverified += 1
    return found, unverified + count - len(jobs)


def _levels(form: _Formulation, a: NlpPoint, b: NlpPoint, count: int,
            tick: Callable[[], None]) -> list[_Solved]:
    """``count`` ε-levels between the two optima, each placed in the widest gap of the front
    so far and solved warm from the gap's end on the side of the first optimum.

    The gap width is the distance between neighbours with each objective divided by its
    range over the front, so the points spread evenly along a curved front as along a
    straight one. A level that does not converge from that end (a local infeasibility: the
    ε-region lies beyond a hill of the second objective) is tried from the other end; a gap
    where both fail is not tried again. A level is placed by its first objective clipped to
    the gap's ends (the NLP's value before the check can lie beyond them).
    """
    spec = form.spec
    j0, j1 = spec.objectives
    ends = [(a.objectives[j0], a.objectives[j1], a.warm.state),
            (b.objectives[j0], b.objectives[j1], b.warm.state)]
    pts = sorted(ends, key=lambda e: e[1])  # by the second objective
    r0 = abs(ends[0][0] - ends[1][0]) or 1.0
    r1 = abs(ends[0][1] - ends[1][1]) or 1.0
    out: list[_Solved] = []
    dead: set[tuple[float, float]] = set()
    for _ in range(count):
        gaps = [(math.hypot((p[0] - q[0]) / r0, (p[1] - q[1]) / r1), i)
                for i, (p, q) in enumerate(zip(pts[:-1], pts[1:])) if (p[1], q[1]) not in dead]
        if not gaps:
            break
        _, i = max(gaps)
        lo, hi = pts[i], pts[i + 1]
        eps = 0.5 * (lo[1] + hi[1])
        # the end nearer the first optimum first: it meets the ε-constraint after the move
        near, far = (hi, lo) if _toward_first(spec, hi, lo) else (lo, hi)
        sol = form.solve(near[2], eps, 0)
        if not sol.converged:
            sol = form.solve(far[2], eps, 0)
        tick()
        if not sol.converged:
            dead.add((lo[1], hi[1]))
            continue
        out.append(sol)
        # placed by its first objective clipped to the gap's ends: on a front it lies between
        # them, and a value beyond (the NLP has not yet met a root that the check will add)
        # would make the gap beside it look widest and draw every later level into it
        x0 = min(max(sol.objectives[j0], min(lo[0], hi[0])), max(lo[0], hi[0]))
        pts.insert(i + 1, (x0, sol.objectives[j1], sol.state))
    return out


def _first(spec: DesignSpec, x: float) -> float:
    """The first objective as a value to maximise."""
    return x if SENSE[spec.objectives[0]] == "max" else -x


def _better(form: _Formulation, x: float, y: float) -> bool:
    return x > y + form.settings.improve_rel * max(abs(x), abs(y))


def _probes(form: _Formulation, found: list[NlpPoint], levels: list[NlpPoint],
            rng: np.random.Generator) -> list[NlpPoint]:
    """Random starts at the probe levels (``settings.probe_levels``); the verified ones that
    beat the front's best point within the level (seeds, not front points)."""
    spec = form.spec
    j0, j1 = spec.objectives
    seeds: list[NlpPoint] = []
    by_eps = sorted(float(p.bound) for p in levels)  # type: ignore[arg-type]
    for f in form.settings.probe_levels:
        eps = by_eps[min(int(f * len(by_eps)), len(by_eps) - 1)]
        # the best verified point of the front within the level, to beat
        within = [_first(spec, p.objectives[j0]) for p in found
                  if (p.objectives[j1] <= eps if SENSE[j1] == "min" else p.objectives[j1] >= eps)]
        best = max(within) if within else -math.inf
        for _ in range(form.settings.probe_starts):
            sol = form.solve(form.initial_state(rng.uniform(0.0, 1.0, form.m)), eps, 0)
            if not (sol.converged and _better(form, _first(spec, sol.objectives[j0]), best)):
                continue
            pt = form.check(sol, time.perf_counter(), form.evaluations)
            if pt.verified:
                seeds.append(pt)
                best = max(best, _first(spec, pt.objectives[j0]))
    return seeds


def _improve(form: _Formulation, found: list[NlpPoint], rng: np.random.Generator,
             probe: bool) -> tuple[list[NlpPoint], int, int]:
    """Move the levels to a better local front where there is one (``docs/nlp.md``,
    *Branches*): probes, then a pass up and a pass down the front, each level re-solved warm
    from its neighbour on the side the pass comes from. Returns the points (the two optima,
    then the levels), how many levels improved, and how many probes passed the check."""
    spec = form.spec
    j0, j1 = spec.objectives
    ends, levels = found[:2], [p for p in found[2:] if p.bound is not None]
    if not levels:
        return found, 0, 0
    seeds = _probes(form, found, levels, rng) if probe else []
    improved = 0
    for direction in (1, -1):
        order = sorted(range(len(levels)), key=lambda i: levels[i].objectives[j1],
                       reverse=direction < 0)
        for i in order:
            pt = levels[i]
            eps = _own_level(spec, pt)
            pool = ends + levels + seeds
            # the neighbour on the side the pass comes from (by the second objective)
            key = pt.objectives[j1]
            side = [q for q in pool if q is not pt and (q.objectives[j1] - key) * direction < 0]
            if not side:
                continue
            nb = min(side, key=lambda q: abs(q.objectives[j1] - key))
            sol = form.solve(nb.warm.state, eps, 0)
            now = _first(spec, pt.objectives[j0])
            if not (sol.converged and _better(form, _first(spec, sol.objectives[j0]), now)):
                continue
            new = form.check(sol, time.perf_counter(), form.evaluations)
            if new.verified and _better(form, _first(spec, new.objectives[j0]), now):
                levels[i] = new
                improved += 1
    return ends + levels, improved, len(seeds)


def _own_level(spec: DesignSpec, pt: NlpPoint) -> float:
    """The ε at which a re-solve of ``pt``'s level must beat it: its bound, tightened to its
    own second objective where that lies strictly inside the bound (an inactive ε-constraint).
    A better first objective at this ε then dominates ``pt``; at the looser bound it could
    move the point along the front and reopen the gap it filled."""
    j1 = spec.objectives[1]
    own = pt.objectives[j1]
    bound = float(pt.bound)  # type: ignore[arg-type]
    if not math.isfinite(own):
        return bound
    return min(bound, own) if SENSE[j1] == "min" else max(bound, own)


def _fill_gaps(form: _Formulation, found: list[NlpPoint], points: int,
               tick: Callable[[], None] | None = None) -> tuple[list[NlpPoint], int]:
    """Levels in the widest gaps of the *verified* front, while a gap is wider than twice
    the even spacing of ``points`` points, at most ``points // 2`` of them (docs/nlp.md,
    *Gaps*).

    The sweep places its levels by the NLP's objectives before the check, which may move a
    point far (a root the NLP did not track); a level that the check rejects, or that the
    passes move, can so leave a gap. Each new level is solved at the gap's middle, warm from
    the end nearer the first optimum, then from the other, and checked at once; a gap where
    neither gives a verified point is not tried again. Returns the points and how many
    levels were added."""
    spec = form.spec
    j0, j1 = spec.objectives
    ends, rest = found[:2], list(found[2:])
    dead: set[tuple[float, float]] = set()
    added = 0
    while added < points // 2:
        front = _nondominated(spec, ends + rest)
        if len(front) < 2:
            break
        xs = [(p.objectives[j0], p.objectives[j1]) for p in front]
        r0 = (max(x for x, _ in xs) - min(x for x, _ in xs)) or 1.0
        r1 = (max(y for _, y in xs) - min(y for _, y in xs)) or 1.0
        widths = [math.hypot((p[0] - q[0]) / r0, (p[1] - q[1]) / r1)
                  for p, q in zip(xs[:-1], xs[1:])]
        even = sum(widths) / max(points - 1, 1)
        gaps = [(w, i) for i, w in enumerate(widths)
                if w > 2.0 * even and (xs[i][1], xs[i + 1][1]) not in dead]
        if not gaps:
            break
        _, i = max(gaps)
        lo, hi = front[i], front[i + 1]
        eps = 0.5 * (lo.objectives[j1] + hi.objectives[j1])
        near, far = (hi, lo) if _first(spec, hi.objectives[j0]) > _first(spec, lo.objectives[j0]) \
            else (lo, hi)
        new = None
        for start in (near, far):
            sol = form.solve(start.warm.state, eps, 0)
            if not sol.converged:
                continue
            pt = form.check(sol, time.perf_counter(), form.evaluations)
            if pt.verified:
                new = pt
                break
        if tick is not None:
            tick()
        if new is None:
            dead.add((xs[i][1], xs[i + 1][1]))
            continue
        rest.append(new)
        added += 1
    return ends + rest, added


def _nondominated(spec: DesignSpec, pts: list[NlpPoint]) -> list[NlpPoint]:
    """The verified points that no other dominates (:func:`~teleop_design.synthesis.pareto.nondominated`),
    sorted by the second objective."""
    ok = [p for p in pts if p.verified]
    if not ok:
        return []
    values = np.array([[p.objectives[o] for o in spec.objectives] for p in ok], float)
    keep = nondominated(values, [SENSE[o] for o in spec.objectives])
    return sorted((p for p, k in zip(ok, keep) if k), key=lambda p: p.objectives[spec.objectives[1]])


def _toward_first(spec: DesignSpec, p: tuple[float, float, Any], q: tuple[float, float, Any]) -> bool:
    """Whether ``p`` is better than ``q`` in the first objective."""
    return p[0] > q[0] if SENSE[spec.objectives[0]] == "max" else p[0] < q[0]


_HOLD_REL = 1e-6
"""How closely a lexicographic step holds the optimised objective (relative). At 1e-7 the band
is near IPOPT's own tolerances in the scaled variables (``tol`` 1e-8, ``constr_viol_tol``
1e-9), and on the default problem the second optimum's step ran its 100 iterations without
converging (its result discarded); at 1e-6 it converges in 7."""


def _lexicographic(form: _Formulation, sol: _Solved) -> _Solved:
    """The other objective improved with this one held (to :data:`_HOLD_REL` relative): a
    single-objective optimum that is not unique (a gain without effect on it) becomes the
    non-dominated one. ``sol`` itself where the step does not converge."""
    if not sol.converged:
        return sol
    spec = form.spec
    j0, j1 = spec.objectives
    if sol.which == 0:
        x = sol.objectives[j0]
        keep = x - _HOLD_REL * abs(x) if SENSE[j0] == "max" else x + _HOLD_REL * abs(x)
        out = form.solve(sol.state, None, 1, keep)
        better = out.objectives[j1] < sol.objectives[j1] if SENSE[j1] == "min" \
            else out.objectives[j1] > sol.objectives[j1]
    else:
        y = sol.objectives[j1]
        eps = y + _HOLD_REL * abs(y) if SENSE[j1] == "min" else y - _HOLD_REL * abs(y)
        out = form.solve(sol.state, eps, 0)
        better = out.objectives[j0] > sol.objectives[j0] if SENSE[j0] == "max" \
            else out.objectives[j0] < sol.objectives[j0]
    if not (out.converged and better):
        return sol
    return replace(out, which=sol.which, bound=sol.bound, keep=None)


def _rank(spec: DesignSpec, sol: _Solved) -> tuple[int, float]:
    """Sort key of a solve: converged first, then the better value of its objective."""
    name = spec.objectives[sol.which]
    x = sol.objectives[name]
    if not math.isfinite(x):
        return (2, 0.0)
    return (0 if sol.converged else 1, -x if SENSE[name] == "max" else x)


def _no_front(spec: DesignSpec, form: _Formulation, tried: list[NlpPoint], t0: float) -> Front:
    """INFEASIBLE (no start reached a feasible design) or FAILED, naming what bound."""
    evs = [p.evaluation for p in tried if p.evaluation is not None]
    extra: dict[str, object] = {"starts": len(tried),
                                "solver": tuple(sorted({p.message for p in tried}))}
    seconds = time.perf_counter() - t0
    alone = unmeetable_limit(spec)
    if alone is not None:
        # a smooth limit no design of the box meets: the request, not the method
        name, msg = alone
        extra["binding"] = name
        return Front("nlp", spec.objectives, (), 0.0, reference_point(spec),
                     FrontStatus.INFEASIBLE, msg, form.evaluations, seconds, extra)
    name, msg = binding_constraint(evs)
    if not evs:
        msg = ("the nlp method failed: the solver produced no point to check: "
               + "; ".join(extra["solver"]))  # type: ignore[arg-type]
        return Front("nlp", spec.objectives, (), 0.0, reference_point(spec), FrontStatus.FAILED,
                     msg, form.evaluations, seconds, extra)
    extra["binding"] = name
    if name == "llewellyn":
        return Front("nlp", spec.objectives, (), 0.0, reference_point(spec), FrontStatus.FAILED,
                     "the nlp method does not model the llewellyn condition (it only verifies it) "
                     f"and no optimum met it; use method 'grid' ({msg})",
                     form.evaluations, seconds, extra)
    # INFEASIBLE where IPOPT found a start locally infeasible; FAILED where every start
    # ended otherwise (a solver failure, or points the check did not confirm)
    infeasible = any(p.status is NlpStatus.INFEASIBLE for p in tried)
    status = FrontStatus.INFEASIBLE if infeasible else FrontStatus.FAILED
    msg = f"{msg} (nlp, {len(tried)} starts)"
    if status is FrontStatus.FAILED:
        msg = (f"the nlp method failed: no start reached a verified design "
               f"({msg.removeprefix('no design meets every constraint: ')}); the problem may "
               f"still have feasible designs (try method 'grid')")
    return Front("nlp", spec.objectives, (), 0.0, reference_point(spec), status, msg,
                 form.evaluations, seconds, extra)


def _make_front(spec: DesignSpec, form: _Formulation, found: list[NlpPoint], t0: float,
                extra: dict[str, object]) -> Front:
    """The verified points as a front (front.py's assembly and reference), with the
    constraints the NLP found binding marked active too."""
    evs = [p.evaluation for p in found if p.evaluation is not None and p.evaluation.feasible]
    fr = assemble_front(spec, "nlp", evs, count=form.evaluations, extra=extra)
    nlp_active = {_key(p.gains): set(p.active) for p in found}
    pts = []
    for fp in fr.points:
        names = nlp_active.get(_key(fp.gains), set()) | set(fp.active)
        cons = tuple(replace(cv, active=cv.active or cv.name in names) for cv in fp.constraints)
        order = [cv.name for cv in cons]
        act = tuple(n for n in order if n in names)
        pts.append(replace(fp, constraints=cons, active=act))
    return replace(fr, points=tuple(pts), evaluations=form.evaluations,
                   seconds=time.perf_counter() - t0)


def _key(gains: Mapping[str, float]) -> tuple[tuple[str, float], ...]:
    return tuple(sorted((k, float(v)) for k, v in gains.items()))
