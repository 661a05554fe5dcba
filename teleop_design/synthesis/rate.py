"""The sample period as a design variable: the stiffest design at each sample rate
(``docs/digital.md``, "What rate do I need").

A problem with ``[design.variables] Ts = { low, high }`` and the objectives
``intersystem_stiffness`` and ``sample_rate`` (:class:`~teleop_design.synthesis.spec.SamplePeriod`)
asks for the front of stiffness against the rate ``1/Ts``: at each rate, the stiffest design that
meets every constraint (``max_drag`` included). It is found by an epsilon constraint on ``Ts``:

1. **Levels.** ``points`` sample periods log-spaced over ``[max(low, Ts_min), high]``
   (:func:`sample_periods`); ``Ts_min``, the computer's shortest period, cuts the range from
   below and is then active at the fastest level.
2. **Proposals, once.** The continuous counterpart's front of stiffness against drag under the
   problem's constraints (:func:`~teleop_design.synthesis.digital.continuous_counterpart`),
   computed by the problem's method: every proposal meets ``max_drag`` there.
3. **At each level.** The proposals, stiffest first, are evaluated exactly in the sampled-data
   loop run at that period (the controller's computation delay the same fraction of the
   period, :func:`~teleop_design.synthesis.digital.at_sample_period`) and pulled back along
   their ray where they fail (:func:`~teleop_design.synthesis.digital.accept_proposals`); the
   stiffest accepted design is the level's point. A proposal whose own stiffness at that
   period does not exceed the best accepted one is not tried: the pull-back only lowers its
   gains, and the stiffness with them (``k_is`` grows with a common scale of the gains on the
   problems of the paper; this is where the method looks, not what it reports).

Every point is evaluated exactly at its own period, and carries it
(:attr:`~teleop_design.synthesis.result.FrontPoint.sample_period`); its objectives are
``intersystem_stiffness`` (N/m), ``sample_rate`` (Hz) and, beside them, the slew ``drag``
(N·s/m). The front is their non-dominated set: a level whose design is no stiffer than a slower
level's adds nothing. A level where no proposal is accepted has no point.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..errors import TeleopError
from ..models.digital import period_text
from .digital import accept_proposals, at_sample_period
from .pareto import hypervolume, knee
from .result import Evaluation, Front, FrontPoint, FrontStatus
from .spec import SENSE, DesignSpec
from .values import objectives

__all__ = ["sample_periods", "rate_front", "rate_reference"]

_REFERENCE_FACTOR = 1.1  # the rate's reference: 10 % above the fastest rate of the levels


def sample_periods(spec: DesignSpec, points: int) -> np.ndarray:
    """The levels of the sample period, s: ``points`` values log-spaced over
    ``[max(low, Ts_min), high]`` (one where the two ends meet), shortest first.

    Raises
    ------
    ValueError
        ``spec`` has no sample period as a variable.
    """
    sp = spec.sample_period
    if sp is None:
        raise ValueError("the problem's sample period is not a design variable")
    low = sp.low if spec.constraints.Ts_min is None else max(sp.low, spec.constraints.Ts_min)
    if low >= sp.high:
        return np.array([float(sp.high)])
    return np.geomspace(low, sp.high, int(points))


def rate_reference(spec: DesignSpec, periods: Sequence[float]) -> tuple[float, float]:
    """The hypervolume reference point, in ``spec.objectives``' order: no stiffness (0 N/m),
    and a rate 10 % above the fastest of ``periods`` (Hz). It depends only on the problem."""
    ref = {"intersystem_stiffness": 0.0,
           "sample_rate": _REFERENCE_FACTOR / float(np.min(periods))}
    return ref[spec.objectives[0]], ref[spec.objectives[1]]


def rate_front(
    spec: DesignSpec,
    proposed: Front,
    evaluate: Callable[[DesignSpec, Mapping[str, float]], Evaluation],
    *,
    points: int,
    progress: Callable[[float], None] | None = None,
    seconds: float = 0.0,
    refine: bool = True,
) -> Front:
    """The front of stiffness against sample rate from the continuous counterpart's front
    ``proposed`` (module docstring).

    Parameters
    ----------
    spec
        A problem with the sample period as a variable.
    proposed
        The front of :func:`~teleop_design.synthesis.digital.continuous_counterpart` of
        ``spec`` (stiffness against drag, the problem's constraints).
    evaluate
        :func:`~teleop_design.synthesis.evaluate.evaluate` (passed in, as to
        :func:`~teleop_design.synthesis.digital.accept_proposals`).
    points
        How many sample periods (:func:`sample_periods`).
    progress
        Called with the fraction done (0 to 1).
    seconds
        Wall time already spent on ``proposed``, s (added to the front's).
    refine
        Add periods where the recommendation is decided (:func:`_refine`): around the knee,
        and between the fastest kept period and the next faster one (where the stiffness
        stops growing), so that the knee does not depend on ``points``.

    Returns
    -------
    Front
        Status ``OK`` with at least one point; the counterpart's own status and message where
        it proposed nothing; ``FAILED`` where no proposal is accepted at any period.
    """
    t0 = time.perf_counter()
    periods = sample_periods(spec, points)
    reference = rate_reference(spec, periods)
    senses = [SENSE[o] for o in spec.objectives]
    extra: dict[str, object] = dict(proposed.extra)
    extra["sample_periods"] = tuple(float(x) for x in periods)
    if not proposed.points:
        extra["digital"] = ("the continuous counterpart proposed no design: "
                            f"{proposed.message}")
        return Front(proposed.method, tuple(spec.objectives), (), 0.0, reference,
                     proposed.status, proposed.message, proposed.evaluations,
                     seconds + time.perf_counter() - t0, extra)
    count = proposed.evaluations
    pulled = 0
    tried: dict[float, FrontPoint | None] = {}

    def level(Ts: float) -> None:
        nonlocal count, pulled
        best, used, moved = _stiffest(at_sample_period(spec, Ts), proposed.points, evaluate)
        count += used
        pulled += moved
        tried[Ts] = None if best is None else _point(best, Ts)

    for i, Ts in enumerate(periods):
        level(float(Ts))
        if progress is not None:
            progress(0.8 * (i + 1) / len(periods))
    added = _refine(spec, tried, level, len(periods)) if refine and len(periods) > 1 else 0
    if progress is not None:
        progress(1.0)
    found = [p for p in tried.values() if p is not None]
    kept = _nondominated(found, spec.objectives)
    extra["digital"] = _account(len(proposed.points), periods, len(found), pulled, added,
                                len(found) - len(kept))
    extra["refined_periods"] = added
    elapsed = seconds + time.perf_counter() - t0
    if not found:
        message = (f"the {proposed.method} method failed: none of the "
                   f"{len(proposed.points)} designs proposed on the continuous counterpart meets "
                   f"every constraint in the sampled-data loop at any of the {len(periods)} "
                   f"sample periods from {period_text(periods[0])} to "
                   f"{period_text(periods[-1])}, even pulled back along its ray (try a "
                   f"shorter design.variables.Ts.low, or looser constraints)")
        return Front(proposed.method, tuple(spec.objectives), (), 0.0, reference,
                     FrontStatus.FAILED, message, count, elapsed, extra)
    pts = kept
    v = np.array([[p.objectives[o] for o in spec.objectives] for p in pts], float)
    hv = hypervolume(v, senses, np.asarray(reference, float))
    return Front(proposed.method, tuple(spec.objectives), pts, float(hv), reference,
                 FrontStatus.OK, "", count, elapsed, extra)


def _stiffest(at: DesignSpec, proposals: Sequence[FrontPoint],
              evaluate: Callable[[DesignSpec, Mapping[str, float]], Evaluation]
              ) -> tuple[Evaluation | None, int, int]:
    """The stiffest design the sampled-data loop of ``at`` accepts among ``proposals``
    (each pulled back where it fails), the model evaluations made and how many were pulled
    back. Proposals are tried stiffest first (their stiffness at this period); one no
    stiffer than the best accepted is not tried."""
    system = at.scenarios[0].system
    ranked = []
    for p in proposals:
        try:
            k = float(objectives(system, p.gains, ("intersystem_stiffness",))
                      ["intersystem_stiffness"])
        except TeleopError:
            continue
        if math.isfinite(k):
            ranked.append((k, p))
    ranked.sort(key=lambda kp: -kp[0])
    best: Evaluation | None = None
    used = moved = 0
    for k, p in ranked:
        if best is not None and k <= best.objectives["intersystem_stiffness"]:
            break
        evs, pulled, count = accept_proposals(at, [p.gains], evaluate)
        used += count + 1
        moved += pulled
        if evs and (best is None or evs[0].objectives["intersystem_stiffness"]
                    > best.objectives["intersystem_stiffness"]):
            best = evs[0]
    return best, used, moved


_TIE_RTOL = 1e-6  # stiffnesses this close are one design's, at two periods


def _nondominated(found: Sequence[FrontPoint], names: Sequence[str]) -> tuple[FrontPoint, ...]:
    """The points of ``found`` that no slower point matches in stiffness, sorted by the first
    objective: a faster point must be stiffer than every slower one by more than
    :data:`_TIE_RTOL` (the same design accepted at several periods is kept at the slowest)."""
    keep: list[FrontPoint] = []
    top = -math.inf
    for p in sorted(found, key=lambda q: -float(q.sample_period or 0.0)):  # slowest first
        k = float(p.objectives["intersystem_stiffness"])
        if not math.isfinite(top) or k > top + _TIE_RTOL * max(abs(top), abs(k)):
            keep.append(p)
            top = k
    return tuple(sorted(keep, key=lambda q: float(q.objectives[names[0]])))


def _point(ev: Evaluation, Ts: float) -> FrontPoint:
    """The front point of the design accepted at period ``Ts``: its sampled-data objectives
    with the rate ``1/Ts`` (Hz)."""
    objs = {**{k: float(v) for k, v in ev.objectives.items()}, "sample_rate": 1.0 / Ts}
    return FrontPoint(dict(ev.gains), objs, ev.constraints,
                      tuple(c.name for c in ev.constraints if c.active), sample_period=Ts)


_REFINE_RATIO = 1.01  # periods are refined until neighbours are within 1 % of each other
_REFINE_MAX = 12  # at most this many periods added


def _refine(spec: DesignSpec, tried: dict[float, FrontPoint | None],
            level: Callable[[float], None], points: int) -> int:
    """Add periods (geometric midpoints) where the recommendation is decided, until the knee
    stays at the same period or neighbours are within :data:`_REFINE_RATIO`; at most
    :data:`_REFINE_MAX`. Returns how many were added.

    Two brackets are refined: around the knee (its neighbours on the front), and the
    plateau's start, between the fastest period the front keeps and the next faster period
    tried (whose design was no stiffer, or which had none): the front's fast end sets the
    scale of the rate axis in which the knee is found, so it must not depend on the sampling
    either. With no knee, the widest step between kept periods is halved instead."""
    senses = [SENSE[o] for o in spec.objectives]
    added = 0
    last: float | None = None
    while added < _REFINE_MAX:
        kept = _nondominated([p for p in tried.values() if p is not None], spec.objectives)
        if len(kept) < 2:
            return added
        periods = sorted(tried)
        fast = min(float(p.sample_period) for p in kept)  # type: ignore[arg-type]
        want: list[float] = []
        faster = [t for t in periods if t < fast]
        if faster and fast / faster[-1] > _REFINE_RATIO:
            want.append(math.sqrt(fast * faster[-1]))
        v = np.array([[p.objectives[o] for o in spec.objectives] for p in kept], float)
        i = knee(v, senses)
        if i is None:
            # no knee among the kept points (too few to show the bend): the widest step
            # between kept periods is halved
            ks = sorted(float(p.sample_period) for p in kept)  # type: ignore[arg-type]
            r, a, b = max((b / a, a, b) for a, b in zip(ks[:-1], ks[1:]))
            if r > _REFINE_RATIO:
                want.append(math.sqrt(a * b))
        else:
            Ts = float(kept[i].sample_period)  # type: ignore[arg-type]
            if last is not None and abs(math.log(Ts / last)) < math.log(_REFINE_RATIO) \
                    and not want:
                return added
            last = Ts
            j = periods.index(Ts)
            for nb in (periods[j - 1] if j > 0 else None,
                       periods[j + 1] if j + 1 < len(periods) else None):
                if nb is not None and max(nb, Ts) / min(nb, Ts) > _REFINE_RATIO:
                    want.append(math.sqrt(nb * Ts))
        want = [t for t in want if t not in tried]
        if not want:
            return added
        for t in want[: _REFINE_MAX - added]:
            level(t)
            added += 1
    return added


def _account(proposed: int, periods: np.ndarray, found: int, pulled: int, added: int = 0,
             dropped: int = 0) -> str:
    more = f" and {added} added where the knee and the plateau lie" if added else ""
    out = (f"{proposed} designs proposed on the continuous counterpart (stiffness against "
           f"drag); at each of {len(periods)} sample periods from {period_text(periods[0])} "
           f"to {period_text(periods[-1])}{more}, the stiffest the sampled-data loop accepts, "
           f"pulled back along its ray where it fails ({pulled} pull-backs in all): {found} "
           f"periods with a design")
    if dropped:
        out += (f", {dropped} of them dropped: no stiffer than a slower period's "
                f"(the stiffness no longer grows with the rate there)")
    return out
