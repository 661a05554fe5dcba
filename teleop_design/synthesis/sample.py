"""The variable box sampled: each variable's sample values, and the objectives at many gain
sets in one batch. The grid method and the problem's reference point share them."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import RequestError, TeleopError
from ..models.system import Teleoperator
from .batch import BatchEvaluator
from .evaluate import objectives
from .spec import DesignSpec

__all__ = ["DEFAULT_TOTAL", "grid_axes", "grid_objectives", "batch_criteria"]

Array = NDArray[np.float64]

DEFAULT_TOTAL = 1024
"""About how many points the default resolution of :func:`grid_axes` gives."""


def grid_axes(spec: DesignSpec, resolution: int | Sequence[int] | None = None) -> tuple[Array, ...]:
    """The sample values of each variable, in variable order (gain units: V/m, V/N, V·s/m).

    Parameters
    ----------
    spec
        The design problem.
    resolution
        Values per axis: one integer for every axis, one per variable, or ``None``: 128 for
        one variable; for ``d`` variables ``4r`` values of the first and ``r`` of each other,
        ``r = max(2, ⌊(DEFAULT_TOTAL / 4)^(1/d)⌋)`` (32 × 8 for two).

    Raises
    ------
    RequestError
        A count below 2, or a sequence of the wrong length.
    """
    d = len(spec.variables)
    if resolution is None:
        if d == 1:
            counts = [128]
        else:
            r = max(2, int(math.floor((DEFAULT_TOTAL / 4) ** (1.0 / d) + 1e-9)))
            counts = [4 * r] + [r] * (d - 1)
    elif isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        counts = [int(resolution)] * d
    else:
        try:
            counts = [int(c) for c in resolution]
        except (TypeError, ValueError):
            raise RequestError(
                f"resolution must be an integer or one integer per variable, got {resolution!r}"
            ) from None
        if len(counts) != d:
            raise RequestError(f"resolution needs one count per variable ({d}), got {len(counts)}")
    if any(c < 2 for c in counts):
        raise RequestError(f"every axis needs at least 2 values, got {counts}")
    return tuple(
        np.geomspace(v.low, v.high, c) if v.scale == "log" else np.linspace(v.low, v.high, c)
        for v, c in zip(spec.variables, counts)
    )


def grid_objectives(spec: DesignSpec, gains: Sequence[Mapping[str, float]]) -> Array:
    """The objectives of ``spec`` at each gain set, shape ``(P, 2)``, SI units.

    One batch of :class:`BatchEvaluator` for a teleoperator's stiffness, drag and mass; a
    force bandwidth, or an effector, point by point (:func:`evaluate.objectives`).
    """
    cols = batch_criteria(spec, gains, tuple(spec.objectives))
    return np.column_stack([cols[o] for o in spec.objectives])


def batch_criteria(
    spec: DesignSpec, gains: Sequence[Mapping[str, float]], want: tuple[str, ...]
) -> dict[str, Array]:
    """The criteria ``want`` of the nominal system at each gain set, one array each (SI units;
    NaN where a design cannot be evaluated): the teleoperator's stiffness, drag and mass in one
    batch, the others point by point."""
    system = spec.scenarios[0].system
    P = len(gains)
    out: dict[str, Array] = {}
    batch = [o for o in want if o in ("intersystem_stiffness", "drag", "mass")]
    if batch and isinstance(system, Teleoperator):
        names = tuple(gains[0])
        G = np.array([[g[n] for n in names] for g in gains], dtype=float)
        lf = BatchEvaluator(system.closed_loop(gains[0]), names).evaluate(G)
        table = {"intersystem_stiffness": lf.stiffness, "drag": lf.drag, "mass": lf.mass}
        out.update({o: np.asarray(table[o], dtype=float) for o in batch})
    rest = tuple(o for o in want if o not in out)
    if rest:
        cols = {o: np.full(P, math.nan) for o in rest}
        for i, g in enumerate(gains):
            try:
                vals = objectives(system, g, rest)
            except TeleopError:
                continue
            for o in rest:
                cols[o][i] = vals[o]
        out.update(cols)
    return out
