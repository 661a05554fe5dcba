"""Two-objective Pareto utilities: dominance, hypervolume, knee.

Objectives are given with their senses (``"max"`` or ``"min"``); internally both are turned
into minimisation (a maximised objective is negated).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["to_minimization", "nondominated", "hypervolume", "chord_distance",
           "knee_prominence", "knee",
           "dominated_by"]

Array = NDArray[np.float64]
Sense = Literal["max", "min"]


def to_minimization(values: Array, senses: Sequence[Sense]) -> Array:
    """``values`` (shape ``(P, 2)``) with maximised columns negated."""
    v = np.array(values, dtype=float, copy=True)
    for j, s in enumerate(senses):
        if s == "max":
            v[:, j] = -v[:, j]
    return v


def nondominated(values: Array, senses: Sequence[Sense]) -> NDArray[np.bool_]:
    """Mask of the points no other point dominates (ties kept once)."""
    v = to_minimization(values, senses)
    P = v.shape[0]
    keep = np.ones(P, dtype=bool)
    finite = np.all(np.isfinite(v), axis=1)
    keep &= finite
    for i in np.flatnonzero(finite):
        better_eq = np.all(v <= v[i], axis=1) & finite
        strictly = np.any(v < v[i], axis=1)
        if np.any(better_eq & strictly):
            keep[i] = False
    # drop exact duplicates after the first
    seen: set[tuple[float, ...]] = set()
    for i in np.flatnonzero(keep):
        key = tuple(v[i])
        if key in seen:
            keep[i] = False
        seen.add(key)
    return keep


def dominated_by(a: Array, b: Array, senses: Sequence[Sense], rtol: float = 0.0) -> bool:
    """Whether point ``b`` dominates point ``a`` by more than ``rtol`` (relative) in some objective."""
    va = to_minimization(np.atleast_2d(a), senses)[0]
    vb = to_minimization(np.atleast_2d(b), senses)[0]
    slack = rtol * np.maximum(np.abs(va), np.abs(vb))
    return bool(np.all(vb <= va + slack) and np.any(vb < va - slack))


def hypervolume(values: Array, senses: Sequence[Sense], reference: Array) -> float:
    """Area dominated by the points and bounded by ``reference`` (in the original senses).

    ``reference`` is a point worse than every point considered: below every maximised
    objective and above every minimised one. Points not better than it add nothing.
    """
    v = to_minimization(np.atleast_2d(values), senses)
    r = to_minimization(np.atleast_2d(np.asarray(reference, float)), senses)[0]
    v = v[np.all(np.isfinite(v), axis=1) & np.all(v < r, axis=1)]
    if v.size == 0:
        return 0.0
    v = v[nondominated(v, ("min", "min"))]
    v = v[np.argsort(v[:, 0])]
    area = 0.0
    prev_y = r[1]
    for x, y in v:
        area += (r[0] - x) * (prev_y - y)
        prev_y = y
    return float(area)


def chord_distance(values: Array, senses: Sequence[Sense]) -> Array | None:
    """Signed distance of each point from the chord of the front, over the chord's length.

    The objectives are first normalised to [0, 1] over the front (so units do not matter);
    the chord is the line through the front's two ends (the best point in each objective).
    The distance is positive on the side of the ideal point (best in both) and divided by the
    chord's length, so an L-shaped front has a largest value of 0.5, a quarter circle
    ``(√2 − 1)/2 ≈ 0.207``, a straight front 0 (and a front bent away from the ideal point
    negative values). ``None`` for at most two points or ends that coincide.
    """
    v = to_minimization(np.atleast_2d(values), senses)
    if v.shape[0] <= 2:
        return None
    lo, hi = v.min(axis=0), v.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    u = (v - lo) / span
    a, b = u[np.argmin(u[:, 0])], u[np.argmin(u[:, 1])]
    d = b - a
    norm = float(np.hypot(*d))
    if norm == 0:
        return None

    def side(p0: Array, p1: Array) -> Array:
        return d[0] * (p1 - a[1]) - d[1] * (p0 - a[0])

    toward_ideal = np.sign(side(np.zeros(1), np.zeros(1)))[0]
    return np.asarray(side(u[:, 0], u[:, 1]) * toward_ideal / norm**2, float)


def knee_prominence(values: Array, senses: Sequence[Sense]) -> float | None:
    """How pronounced the knee is: the largest :func:`chord_distance` of a point other than
    the front's two ends (0.5 for an L-shaped front, 0.207 for a quarter circle, 0 for a
    straight one, negative for a front bent away from the ideal point); ``None`` for at most
    two points."""
    dist = chord_distance(values, senses)
    if dist is None:
        return None
    v = to_minimization(np.atleast_2d(values), senses)
    inner = np.ones(dist.size, bool)
    inner[[int(np.argmin(v[:, 0])), int(np.argmin(v[:, 1]))]] = False
    return float(np.max(dist[inner])) if np.any(inner) else None


def knee(values: Array, senses: Sequence[Sense]) -> int | None:
    """Index of the knee: the point farthest from the line through the front's two ends, on
    the side of the ideal point (:func:`chord_distance`); ``None`` when no point lies there
    (a straight or concave front, or at most two points), where a front has no knee.

    The objectives are first normalised to [0, 1] over the front, so units do not matter.
    """
    dist = chord_distance(values, senses)
    if dist is None or not np.any(dist > 0):
        return None
    return int(np.argmax(dist))
