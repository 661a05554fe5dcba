"""The ``grid`` method: a gain grid evaluated in batches, the baseline and reference front.

Grid
    Each variable is sampled on its own scale (``geomspace`` for ``scale = "log"``,
    ``linspace`` otherwise), both bounds included. The default resolution (:func:`grid_axes`)
    gives the first variable ``4 r`` values and every other ``r``, with
    ``r = max(2, ⌊256^(1/d)⌋)`` for ``d ≥ 2`` variables, so ``4 r^d ≈ 1000`` points: 64 × 16
    = 1024 for two variables, 24 × 6 × 6 = 864 for three, 16 × 4 × 4 × 4 = 1024 for four; a
    single variable gets 128 values. The first axis is the finer one because a whole line of
    it costs one crossing search, whatever its length (stage 2).

Stages, cheapest first
    1. The objectives of every point in one call of
       :class:`~teleop_design.synthesis.batch.BatchEvaluator` (the ``s = 0`` series of the
       bordered port problems, stacked); ``max_drag`` and ``max_mass`` from the same call;
       ``min_force_reflection`` / ``max_force_reflection`` from the static contact problem
       of each point (one small solve each, in every scenario).
    2. Stability along every line of the first variable, the others fixed. The gains on a
       line are ``g(k) = g₀ + k d`` (``d`` sets the variable's targets, and the
       force-reflection ratio on ``slave.Kp``), so the loop is affine in ``k`` and its exact
       crossings (:func:`~teleop_design.analysis.delay.delay_limits` with a pure delay,
       :func:`~teleop_design.analysis.crossings.stability_limits` without) give the stable
       intervals of the whole line at once; in every scenario.
    3. Per point, only where stage 4 asks: each constraint by its exact analysis, over
       exactly the range the constraint names, stopping at the first one violated:
       ``delay_max`` (the exact delay margin, as :func:`~teleop_design.synthesis.evaluate.evaluate`
       defines the delay range), ``stable``, ``spectral_abscissa`` and ``min_damping`` (the
       ``n`` rightmost characteristic roots, ``n`` the model order), ``common_gain_margin``
       (the exact crossings along the common scale of all gains over ``[1, g]``),
       ``Ke_max`` (the exact crossings along the slave's ``Ke`` over ``[0, Ke_max]``),
       ``llewellyn``; each in every scenario. The two crossing searches are guarded by a
       direct look at the far end of their range (the rightmost root with the gains scaled
       by ``g``, or in contact with ``Ke_max``): a crossing the search missed and nothing
       undid there is still caught.
    4. The front, lazily. Among the points not known to be infeasible the non-dominated set
       is found and ``points`` of it are picked, spread evenly in the second objective (both
       ends included: :func:`~teleop_design.synthesis.base.spread`). Picks not yet checked are
       checked (stage 3); picks that passed are re-verified by
       :func:`~teleop_design.synthesis.evaluate.evaluate`, the independent check. A point that
       fails either is removed and the picks are made again, until every pick is verified.
       A verified point that is non-dominated among all points not known to be infeasible
       is non-dominated among the feasible ones: every front point is a non-dominated point
       of the feasible grid. Points no pick ever needed are never checked.

A model evaluation (``Front.evaluations``) is one closed loop at one gain set: one row of the
batch, one line of crossings (its loop at one value of the other variables), one point
checked in one scenario, one :func:`evaluate` in one scenario.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from .._threads import with_single_blas_thread
from ..analysis.criteria import contact_range
from ..analysis.crossings import stability_limits
from ..analysis.delay import delay_limits, delay_spectrum
from ..analysis.margins import scale_path, scaled_loop
from ..analysis.path import Path
from ..analysis.poles import damping
from ..analysis.twoport import llewellyn
from ..errors import RequestError, TeleopError
from ..models.closed_loop import ClosedLoop
from ..models.system import System, Teleoperator
from .base import assemble_front, spread
from .evaluate import _delay_range, evaluate, force_reflection
from .pareto import nondominated
from .result import Evaluation, Front
from .sample import batch_criteria, grid_axes
from .spec import SENSE, DesignSpec

__all__ = ["STAGES", "grid_front"]

Array = NDArray[np.float64]

STAGES: tuple[str, ...] = (
    "objectives", "max_drag", "max_mass", "force_reflection", "stable (line)", "delay_max", "stable",
    "spectral_abscissa", "min_damping", "common_gain_margin", "Ke_max", "llewellyn",
    "evaluate",
)
"""The checks in the order the grid makes them; ``extra["first_failure"]`` counts the points
that failed at each (``"evaluate"``: passed every grid check, failed the re-verification)."""

_LEVEL = {name: i for i, name in enumerate(STAGES)}
_UNKNOWN, _SCREENED, _VERIFIED, _INFEASIBLE = 0, 1, 2, -1
_DIAGNOSIS = 8  # designs evaluated in full to name the binding constraint of an infeasible grid


@with_single_blas_thread
def grid_front(
    spec: DesignSpec,
    points: int,
    *,
    resolution: int | Sequence[int] | None = None,
    progress: Callable[[float], None] | None = None,
) -> Front:
    """The Pareto front of the feasible grid points, each point verified by :func:`evaluate`.

    Parameters
    ----------
    spec
        The design problem.
    points
        How many front points to return (fewer if the grid's front has fewer).
    resolution
        See :func:`grid_axes`.
    progress
        Called with the fraction done, from 0 to 1 (non-decreasing).

    Returns
    -------
    Front
        ``OK`` with the verified points sorted by the first objective; ``INFEASIBLE`` with a
        message naming the binding constraint when no grid point meets every constraint.
        ``extra`` holds ``"resolution"``; the grid: ``"grid_values"`` (shape ``(P, d)``, the
        variables' values), ``"grid_objectives"`` (shape ``(P, 2)``, SI units, from the
        batch) and ``"grid_state"`` (per point: 2 verified, 1 passed the grid's checks only,
        0 never needed, −1 infeasible) and ``"grid_failure"`` (per point the index in
        :data:`STAGES` of the check it failed, −1 if none); ``"first_failure"`` (how many
        points failed at each of :data:`STAGES`); counts (``"line_searches"``,
        ``"point_checks"``, ``"verified"``, ``"disagreements"``: points the grid passed and
        :func:`evaluate` did not, or could not evaluate) and the seconds of each stage.

    Raises
    ------
    RequestError
        ``points`` below 1, or a bad resolution.
    """

    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 1:
        raise RequestError(f"points must be a positive integer, got {points!r}")
    t0 = time.perf_counter()
    report = _Monotone(progress)
    g = _screen(spec, grid_axes(spec, resolution))
    report(0.02)
    t1 = time.perf_counter()
    lines = _stage_lines(spec, g, report)
    t2 = time.perf_counter()
    chosen, evaluations, tally = _lazy_front(spec, g, points, report)
    t3 = time.perf_counter()

    extra: dict[str, object] = {
        "resolution": tuple(a.size for a in g.axes),
        "grid_points": g.P,
        "grid_values": g.values,
        "grid_objectives": g.obj,
        "grid_state": g.state,
        "grid_failure": g.level,
        "first_failure": {s: int(np.sum(g.level == k)) for k, s in enumerate(STAGES)},
        "line_searches": lines,
        "point_checks": tally["checked"],
        "verified": tally["verified"],
        "disagreements": tally["disagreements"],
        "seconds_batch": t1 - t0,
        "seconds_lines": t2 - t1,
        "seconds_checks": tally["t_check"],
        "seconds_verify": tally["t_verify"],
    }
    if chosen.size:
        front_evals = [evaluations[int(i)] for i in chosen]
        report(1.0)
        return assemble_front(spec, "grid", front_evals, count=g.count,
                              seconds=time.perf_counter() - t0, extra=extra)
    return _infeasible(spec, g, extra, t0, t3, report)


@dataclass
class _Grid:
    """The grid and what is known of each point: ``state`` (:data:`_UNKNOWN`, ...), ``level``
    (the index in :data:`STAGES` of the first check failed, −1 if none), and the model
    evaluations so far."""

    axes: tuple[Array, ...]
    values: Array
    gains: list[dict[str, float]]
    obj: Array
    state: NDArray[np.int8]
    level: NDArray[np.int16]
    count: int

    @property
    def P(self) -> int:
        return self.values.shape[0]

    def fail(self, idx: NDArray[np.intp], stage: str) -> None:
        """Points ``idx`` fail at ``stage`` (the first failure is kept)."""
        new = idx[self.state[idx] != _INFEASIBLE]
        self.level[new] = _LEVEL[stage]
        self.state[new] = _INFEASIBLE


def _screen(spec: DesignSpec, axes: tuple[Array, ...]) -> _Grid:
    """Stage 1: the objectives and the limits of every point from one batch, and the
    force-reflection range from the static contact problem."""
    c = spec.constraints
    mesh = np.meshgrid(*axes, indexing="ij")
    values = np.column_stack([m.ravel() for m in mesh])  # the first variable varies slowest
    P = values.shape[0]
    gains = [spec.gains(list(row)) for row in values]
    want = tuple(spec.objectives) + tuple(
        o for o, lim in (("drag", c.max_drag), ("mass", c.max_mass))
        if lim is not None and o not in spec.objectives
    )
    crit = batch_criteria(spec, gains, want)
    obj = np.column_stack([crit[o] for o in spec.objectives])
    g = _Grid(axes, values, gains, obj, np.full(P, _UNKNOWN, dtype=np.int8),
              np.full(P, -1, dtype=np.int16), P)
    g.fail(np.flatnonzero(~np.all(np.isfinite(obj), axis=1)), "objectives")
    for stage, key, lim in (("max_drag", "drag", c.max_drag), ("max_mass", "mass", c.max_mass)):
        if lim is not None:
            g.fail(np.flatnonzero(~(crit[key] <= lim)), stage)
    if c.min_force_reflection is not None or c.max_force_reflection is not None:
        lo = -math.inf if c.min_force_reflection is None else c.min_force_reflection
        hi = math.inf if c.max_force_reflection is None else c.max_force_reflection
        for s_ in spec.scenarios:
            idx = np.flatnonzero(g.state != _INFEASIBLE)
            ratio = np.array([force_reflection(s_.system, gains[i]) for i in idx])
            g.count += idx.size
            g.fail(idx[~((ratio >= lo) & (ratio <= hi))], "force_reflection")
    return g


def _stage_lines(spec: DesignSpec, g: _Grid, report: _Monotone) -> int:
    """Stage 2: stability along the lines of the first variable; the line searches made."""
    n0 = g.axes[0].size
    n_lines = g.P // n0
    lines = 0
    total_lines = n_lines * len(spec.scenarios)
    for s, sc in enumerate(spec.scenarios):
        for j in range(n_lines):
            idx = np.arange(n0) * n_lines + j
            if np.all(g.state[idx] == _INFEASIBLE):
                continue
            ok, used = _line_stable(spec, sc.system, g.values[idx[0]], g.axes[0])
            lines += 1
            g.count += used
            g.fail(idx[~ok], "stable (line)")
            report(0.02 + 0.18 * (s * n_lines + j + 1) / total_lines)
    return lines


def _lazy_front(spec: DesignSpec, g: _Grid, points: int, report: _Monotone
                ) -> tuple[NDArray[np.intp], dict[int, Evaluation], dict[str, float]]:
    """Stages 3 and 4: the picks, each checked and verified, until every pick is verified.
    Returns the picks (empty if no point is left), their evaluations and the tallies."""
    senses = tuple(SENSE[o] for o in spec.objectives)
    state, obj = g.state, g.obj
    evaluations: dict[int, Evaluation] = {}
    checked = verified = disagreements = 0
    t_check = t_verify = 0.0
    chosen = np.zeros(0, dtype=np.intp)
    while True:
        alive = np.flatnonzero(state >= 0)
        if alive.size == 0:
            chosen = np.zeros(0, dtype=np.intp)
            break
        nd = alive[nondominated(obj[alive], senses)]
        chosen = nd[spread(obj[nd, 1], points)]
        todo = chosen[state[chosen] == _UNKNOWN]
        if todo.size:
            ts = time.perf_counter()
            for i in todo:
                stage = _check_point(spec, g.gains[i])
                checked += 1
                g.count += len(spec.scenarios)
                if stage is None:
                    state[i] = _SCREENED
                else:
                    g.fail(np.array([i]), stage)
            t_check += time.perf_counter() - ts
            continue
        pending = chosen[state[chosen] == _SCREENED]
        if not pending.size:
            break
        ts = time.perf_counter()
        for i in pending:
            ev = _verify(spec, g.gains[i])
            g.count += len(spec.scenarios)
            verified += 1
            if ev is not None and ev.feasible:
                evaluations[int(i)] = ev
                state[i] = _VERIFIED
            else:
                disagreements += 1
                g.fail(np.array([i]), "evaluate")
        t_verify += time.perf_counter() - ts
        report(0.2 + 0.8 * float(np.mean(state[chosen] == _VERIFIED)))
    tally = {"checked": checked, "verified": verified, "disagreements": disagreements,
             "t_check": t_check, "t_verify": t_verify}
    return chosen, evaluations, tally


def _infeasible(spec: DesignSpec, g: _Grid, extra: dict[str, object], t0: float, t3: float,
                report: _Monotone) -> Front:
    """No point left: evaluate in full a few of the points that came closest (failed
    latest), and name the binding constraint."""
    top = int(np.max(g.level))
    near = np.flatnonzero(g.level == top)
    sample = near[np.unique(np.linspace(0, near.size - 1, min(_DIAGNOSIS, near.size)).round().astype(int))]
    diagnosis = [ev for ev in (_verify(spec, g.gains[i]) for i in sample) if ev is not None]
    g.count += len(sample) * len(spec.scenarios)
    extra["seconds_diagnosis"] = time.perf_counter() - t3
    extra["closest_stage"] = STAGES[top]
    report(1.0)
    # evaluate() is the arbiter: a diagnosed design it finds feasible makes the front.
    front = assemble_front(spec, "grid", diagnosis, count=g.count,
                           seconds=time.perf_counter() - t0, extra=extra)
    if front.points:
        return front
    tally = ", ".join(f"{n} for {k}" for n, k in extra["first_failure"].items() if k)  # type: ignore[union-attr]
    grid = " × ".join(str(a.size) for a in g.axes)
    return replace(front, message=f"{front.message}; the first check failed by each point of "
                                  f"the {grid} grid: {tally}")


# --------------------------------------------------------------------------- stage 2


def _line_stable(
    spec: DesignSpec, system: System, row: Array, axis: Array
) -> tuple[NDArray[np.bool_], int]:
    """Stability of each point of one line of the first variable, and the model evaluations
    used (1 for the crossing search; one per point where it does not apply)."""
    first = spec.variables[0].name
    vals = {v.name: float(x) for v, x in zip(spec.variables, row)}
    g0 = spec.gains({**vals, first: 0.0})
    g1 = spec.gains({**vals, first: 1.0})
    direction = {n: g1[n] - g0[n] for n in g1 if g1[n] != g0[n]}
    line = system.closed_loop(g0).along(direction, name="line")
    lo, hi = float(axis[0]), float(axis[-1])
    try:
        if line.has_delay:
            lim = delay_limits(line, "line", lo, hi)
        else:
            A0, A1 = line.A.const, line.A.terms["line"]
            path = Path("line", "", 0.0, line.E, A0, A1, lambda k: A0 + k * A1,
                        line.n_dynamic, -np.inf)
            lim = stability_limits(path, lo, hi)
    except RequestError:
        # not affine along the line (a force gain on a second-order effector): point by point
        ok = np.array([
            delay_spectrum(system.closed_loop(spec.gains({**vals, first: float(k)})), count=1)
            .spectral_abscissa < 0 for k in axis
        ])
        return ok, axis.size
    ok = np.array([any(a <= k <= b for a, b in lim.stable_intervals) for k in axis])
    return ok, 1


# --------------------------------------------------------------------------- stage 3


def _check_point(spec: DesignSpec, gains: Mapping[str, float]) -> str | None:
    """The first of :data:`STAGES` this design fails in any scenario, or ``None``."""
    c = spec.constraints
    cases = [(sc.system, sc.system.closed_loop(gains)) for sc in spec.scenarios]
    if c.delay_max is not None:
        for system, _ in cases:
            if isinstance(system, Teleoperator) and not (
                _delay_range(system, gains, c.delay_max) >= c.delay_max
            ):
                return "delay_max"
    for _, loop in cases:
        stage = _roots_fail(loop, c.spectral_abscissa, c.min_damping)
        if stage is not None:
            return stage
    if c.common_gain_margin is not None:
        for system, loop in cases:
            if not (_scale_holds(loop, c.common_gain_margin)
                    and _stable_with(system, gains, scale=c.common_gain_margin)):
                return "common_gain_margin"
    if c.Ke_max is not None and c.Ke_max > 0:
        for system, _ in cases:
            cr = contact_range(system, gains, Ke_max=c.Ke_max)
            if cr.critical_Ke is not None and cr.critical_Ke < c.Ke_max:
                return "Ke_max"
            if not _stable_with(system, gains, Ke=c.Ke_max):
                return "Ke_max"
    if c.llewellyn:
        for system, _ in cases:
            if not llewellyn(system, gains).holds:
                return "llewellyn"
    return None


def _roots_fail(loop: ClosedLoop, sa_max: float | None, zeta_min: float | None) -> str | None:
    """Stability, spectral abscissa and smallest damping from the ``n`` rightmost roots (the
    definitions of :func:`evaluate`)."""
    roots = delay_spectrum(loop, count=loop.n_dynamic)
    sa = float(roots.spectral_abscissa)
    if not sa < 0:
        return "stable"
    if sa_max is not None and not sa <= sa_max:
        return "spectral_abscissa"
    if zeta_min is not None:
        r = roots.roots
        cplx = r[np.abs(r.imag) > 1e-9 * np.maximum(np.abs(r), 1.0)]
        if cplx.size and not float(np.min(damping(cplx))) >= zeta_min:
            return "min_damping"
    return None


def _scale_holds(loop: ClosedLoop, need: float) -> bool:
    """Whether every gain scaled by any factor in ``[1, need]`` keeps the (stable) loop stable:
    the exact crossings along the common scale over that range only."""
    if need <= 1.0:
        return True
    if loop.has_delay:
        lim = delay_limits(scaled_loop(loop), "scale", 1.0, need)
    else:
        lim = stability_limits(scale_path(loop), 1.0, need)
    return any(a <= 1.0 and b >= need for a, b in lim.stable_intervals)


def _stable_with(
    system: System, gains: Mapping[str, float], *, scale: float = 1.0, Ke: float | None = None
) -> bool:
    """Stability from the rightmost root, with every gain scaled by ``scale`` and the slave
    (an effector's load) in contact with ``Ke`` (N/m): the guard at the far end of a
    crossing search."""
    if Ke is not None:
        system = system.in_contact(Ke)
    loop = system.closed_loop({n: scale * g for n, g in gains.items()})
    return bool(delay_spectrum(loop, count=1).spectral_abscissa < 0)


def _verify(spec: DesignSpec, gains: Mapping[str, float]) -> Evaluation | None:
    """:func:`evaluate`, or ``None`` where an analysis cannot be made at these gains."""
    try:
        return evaluate(spec, gains)
    except TeleopError:
        return None


class _Monotone:
    """Calls ``progress`` with a non-decreasing fraction."""

    def __init__(self, progress: Callable[[float], None] | None) -> None:
        self.progress = progress
        self.done = 0.0

    def __call__(self, fraction: float) -> None:
        if self.progress is None:
            return
        self.done = max(self.done, min(1.0, fraction))
        self.progress(self.done)
