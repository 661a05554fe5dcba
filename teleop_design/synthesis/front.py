"""Pareto fronts: :func:`pareto_front` dispatches to the design methods; the pieces they
share are in :mod:`teleop_design.synthesis.base`.

Sweeps (``placement`` and ``lmi``)
    Each method gives one design per value of its own parameter; every design is evaluated
    by :func:`~teleop_design.synthesis.evaluate.evaluate`, and the front is the non-dominated
    set of the feasible ones.

    - ``placement``: :func:`~teleop_design.synthesis.placement.place_poles` puts the dominant
      pair at ``ωn`` with a fixed ``ζ = max(0.1, 1.02 · min_damping)`` (0.1 without a damping
      constraint; 2 % inside a higher bound, so the placed pair is not on it: placed at the
      bound itself, the other poles fall below it). ``ωn`` runs geometrically over
      ``[ω_lo, ω_hi]``: the smallest and largest natural frequency of the rightmost complex
      pair of roots at those corners and the centre of the variable box where the loop is
      stable (at all of them if fewer than two are).
    - ``lmi``: :func:`~teleop_design.synthesis.lmi.lmi_design` (H∞ from the operator's
      force to the position mismatch, decay rate ``α``) for ``α`` evenly spaced over
      ``[0, 0.95 α_top]``, ``α_top`` the best decay rate its start search finds in the box.
      About seconds per ``α``.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .._args import check_instance
from .._threads import with_single_blas_thread
from ..errors import RequestError
from .base import Progress
from .result import Front
from .spec import METHODS, DesignSpec

__all__ = ["pareto_front"]


@with_single_blas_thread
def pareto_front(
    spec: DesignSpec,
    *,
    method: str | None = None,
    points: int | None = None,
    progress: Progress | None = None,
    rng: np.random.Generator | None = None,
    workers: int = 1,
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
        on it (:func:`~teleop_design.synthesis.sample.grid_axes`, about 1000 points), so neither
        does the grid's worst-case cost.
    progress
        Called with the fraction done (0 to 1).
    rng
        Random generator for the methods that draw (multi-start); default
        ``np.random.default_rng(0)``.
    workers
        Processes that verify the points (an integer from 1 to 256): ``nlp`` checks its
        candidates in that many forked workers where the platform forks (Linux; elsewhere in
        this process). ``grid``, ``placement`` and ``lmi`` compute in this process. The front
        does not depend on it.

    Under a digital controller (``docs/digital.md``) the method proposes designs on the
    continuous counterpart and each is evaluated, and pulled back where it fails, in the
    sampled-data loop (:mod:`~teleop_design.synthesis.digital`). With the sample period a
    design variable the front is the stiffest design at each of ``points`` sample periods
    (:mod:`~teleop_design.synthesis.rate`), each point carrying its period.

    Returns
    -------
    Front
        Every point verified by :func:`~teleop_design.synthesis.evaluate.evaluate`; an
        infeasible problem or a failed method is a status with a message, not an exception.

    Raises
    ------
    RequestError
        An unknown method or a bad number of points.
    """
    check_instance(spec, DesignSpec, "spec", "a DesignSpec (problem_file.parse_design)")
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
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) \
            or not 1 <= workers <= 256:
        raise RequestError(f"workers must be an integer from 1 to 256, got {workers!r}",
                           key="workers")
    rng = np.random.default_rng(0) if rng is None else rng
    system = spec.scenarios[0].system
    if spec.sample_period is not None:
        front = _rate_front(spec, method, n, progress=progress, rng=rng, workers=int(workers))
        return replace(front, gain_units={g: system.gain_unit(g) for g in system.gain_names})
    if getattr(system, "digital", False):
        front = _digital_front(spec, method, n, progress=progress, rng=rng, workers=int(workers))
        return replace(front, gain_units={g: system.gain_unit(g) for g in system.gain_names})
    if method == "grid":
        from .grid import grid_front

        front = grid_front(spec, n, progress=progress)
    elif method == "nlp":
        from .nlp import nlp_front

        front = nlp_front(spec, n, progress=progress, rng=rng, workers=int(workers))
    elif method == "placement":
        from .placement import placement_front

        front = placement_front(spec, n, progress=progress, rng=rng)
    else:
        from .lmi import lmi_front

        front = lmi_front(spec, n, progress=progress)
    system = spec.scenarios[0].system
    return replace(front, gain_units={g: system.gain_unit(g) for g in system.gain_names})


def _rate_front(spec: DesignSpec, method: str, points: int, *,
                progress: Progress | None, rng: np.random.Generator, workers: int) -> Front:
    """The front of stiffness against sample rate: the continuous counterpart's front of
    stiffness against drag by ``method``, then the stiffest accepted design at each of
    ``points`` sample periods (:func:`~teleop_design.synthesis.rate.rate_front`)."""
    import time

    from .digital import continuous_counterpart
    from .evaluate import evaluate
    from .rate import rate_front

    t0 = time.perf_counter()
    first = None if progress is None else (lambda f: progress(0.4 * float(f)))
    rest = None if progress is None else (lambda f: progress(0.4 + 0.6 * float(f)))
    proposed = pareto_front(continuous_counterpart(spec), method=method, points=points,
                            progress=first, rng=rng, workers=workers)
    return rate_front(spec, proposed, evaluate, points=points, progress=rest,
                      seconds=time.perf_counter() - t0)


def _digital_front(spec: DesignSpec, method: str, points: int, *,
                   progress: Progress | None, rng: np.random.Generator, workers: int) -> Front:
    """The front of a digital problem by ``method``: proposals on the continuous counterpart,
    each evaluated exactly in the sampled-data loop and pulled back along its ray where it
    fails (:mod:`~teleop_design.synthesis.digital`)."""
    import time

    from .base import assemble_front
    from .digital import accept_proposals, continuous_counterpart
    from .evaluate import evaluate

    t0 = time.perf_counter()

    def part(lo: float, hi: float) -> Progress | None:
        if progress is None:
            return None
        return lambda f: progress(lo + (hi - lo) * float(f))

    proposed = pareto_front(continuous_counterpart(spec), method=method, points=points,
                            progress=part(0.0, 0.6), rng=rng, workers=workers)
    extra = dict(proposed.extra)
    if not proposed.points:
        extra["digital"] = ("the continuous counterpart proposed no design: "
                            f"{proposed.message}")
        return replace(proposed, extra=extra)
    evaluations, pulled, count = accept_proposals(
        spec, [p.gains for p in proposed.points], evaluate, part(0.6, 1.0))
    n = len(proposed.points)
    extra["digital"] = (
        f"{n} designs proposed on the continuous counterpart, each evaluated in the "
        f"sampled-data loop; {pulled} pulled back along their ray to meet every constraint, "
        f"{n - len(evaluations)} dropped")
    return assemble_front(spec, method, evaluations, points=points,
                          count=proposed.evaluations + count,
                          seconds=time.perf_counter() - t0, extra=extra, exhaustive=False)
