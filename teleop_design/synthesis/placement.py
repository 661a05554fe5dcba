"""Pole placement: gains that put the dominant closed-loop pair at a requested ωn and ζ.

With fixed structure (a few gains), exact placement of a complex pair needs two free real
gains; with one gain, or bounds in the way, the gains solve the least-squares problem
``min |λ(g) − s*|`` over the bounds, where ``s* = ωn (−ζ + j √(1 − ζ²))`` and ``λ(g)`` is the
closed-loop pole nearest the target (with the exact delay, when the loop has one). The
residual is reported, so an unreachable target is an outcome rather than a failure.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .._threads import with_single_blas_thread
from ..analysis.delay import characteristic_roots
from ..errors import RequestError, TeleopError
from ..models.system import System
from .base import Progress, account, assemble_front, sweep_designs
from .result import Front, FrontStatus
from .spec import DesignSpec, Variable

__all__ = ["PlacementStatus", "Placement", "place_poles", "placement_front"]


class PlacementStatus(Enum):
    """How close the placement came: ``EXACT`` (residual below the tolerance), ``LEAST_SQUARES``."""

    EXACT = "exact"
    LEAST_SQUARES = "least_squares"


@dataclass(frozen=True)
class Placement:
    """Result of :func:`place_poles`.

    Attributes
    ----------
    gains
        The full gain set (variables and fixed gains), keyed like ``"master.Kp"``.
    target
        The requested pole ``s*`` (rad/s, upper half-plane).
    achieved
        The closed-loop pole nearest the target.
    residual
        ``|achieved − target| / |target|``.
    status
        ``EXACT`` when ``residual <= tol``.
    spectral_abscissa
        Of the loop at ``gains`` (rad/s), with the exact delay if any.
    """

    gains: Mapping[str, float]
    target: complex
    achieved: complex
    residual: float
    status: PlacementStatus
    spectral_abscissa: float


@with_single_blas_thread
def place_poles(
    system: System,
    base_gains: Mapping[str, float],
    variables: Sequence[Variable],
    omega_n: float,
    zeta: float,
    *,
    tol: float = 1e-6,
    starts: int = 4,
    rng: np.random.Generator | None = None,
) -> Placement:
    """Gains placing the closed-loop pole nearest ``s*`` at ``s* = ωn(−ζ + j√(1−ζ²))``.

    Parameters
    ----------
    system
        Effector or teleoperator.
    base_gains
        Gains kept fixed (those not set by ``variables``).
    variables
        The gains to choose, with bounds and scale.
    omega_n
        Target natural frequency, rad/s (> 0).
    zeta
        Target damping ratio, 0 <= ζ < 1.
    tol
        Relative residual counted as exact placement.
    starts
        Least-squares starts (the first at the middle of the box, then random in it).
    rng
        Random generator for the extra starts (default ``np.random.default_rng(0)``).

    Raises
    ------
    RequestError
        Non-positive ``omega_n``, ``zeta`` outside [0, 1), or no variables.
    """
    if not (math.isfinite(omega_n) and omega_n > 0):
        raise RequestError(f"omega_n must be positive (rad/s), got {omega_n!r}")
    if not (0 <= zeta < 1):
        raise RequestError(f"zeta must be in [0, 1), got {zeta!r}")
    if not variables:
        raise RequestError("pole placement needs at least one gain to choose")
    rng = np.random.default_rng(0) if rng is None else rng
    target = omega_n * complex(-zeta, math.sqrt(1 - zeta**2))
    logs = np.array([v.scale == "log" for v in variables])
    lo = np.array([math.log(v.low) if lg else v.low for v, lg in zip(variables, logs)])
    hi = np.array([math.log(v.high) if lg else v.high for v, lg in zip(variables, logs)])
    loop = system.closed_loop(base_gains)

    def gains_of(u: NDArray[np.float64]) -> dict[str, float]:
        g = dict(loop.gains)
        for var, x, lg in zip(variables, u, logs):
            for t in var.targets:
                g[t] = float(math.exp(x) if lg else x)
        return g

    def nearest(u: NDArray[np.float64]) -> tuple[complex, float]:
        r = loop.realize(gains_of(u))
        roots = characteristic_roots(r.A, r.delayed, count=min(6, r.A.shape[0])).roots
        i = int(np.argmin(np.abs(roots - target)))
        return complex(roots[i]), float(np.max(roots.real))

    def residual(u: NDArray[np.float64]) -> NDArray[np.float64]:
        lam, _ = nearest(u)
        d = (lam - target) / abs(target)
        return np.array([d.real, d.imag])

    best = _least_squares(residual, lo, hi, starts, tol, rng)
    lam, sa = nearest(best.x)
    res = abs(lam - target) / abs(target)
    status = PlacementStatus.EXACT if res <= tol else PlacementStatus.LEAST_SQUARES
    return Placement(gains_of(best.x), target, lam, float(res), status, sa)


def _least_squares(residual, lo: NDArray[np.float64], hi: NDArray[np.float64], starts: int,
                   tol: float, rng: np.random.Generator):
    """The best of up to ``starts`` bounded least-squares solves (the first from the middle
    of the box, then from random points in it), stopping at one within ``tol``."""
    best = None
    for k in range(max(1, starts)):
        u0 = 0.5 * (lo + hi) if k == 0 else lo + (hi - lo) * rng.random(lo.size)
        sol = least_squares(residual, u0, bounds=(lo, hi), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        if best is None or sol.cost < best.cost:
            best = sol
        if math.sqrt(2 * best.cost) <= tol:
            break
    assert best is not None  # at least one start ran
    return best


# --------------------------------------------------------------------------- the method

_PLACEMENT_ZETA = 0.1
_PLACEMENT_INSIDE = 1.02


@with_single_blas_thread
def placement_front(
    spec: DesignSpec,
    points: int,
    *,
    progress: Progress | None = None,
    rng: np.random.Generator | None = None,
) -> Front:
    """The front of pole placements swept over the target natural frequency (the sweep is
    described in :mod:`~teleop_design.synthesis.front`).

    ``extra`` holds ``"zeta"`` (1), ``"omega_n"`` (rad/s, each target), ``"residual"`` (each
    relative miss; ``nan`` where the target could not be placed), ``"exact"`` (whether each
    was placed exactly), ``"designs"`` (each target's gain set, ``None`` where it could not be
    placed), ``"outcome"`` (what became of each: ``"not placed"``, ``"not evaluated"`` or one
    of :data:`~teleop_design.synthesis.base.FATES`), ``"violated"`` (how many infeasible designs
    violate each constraint) and ``"errors"`` (designs that could not be evaluated). An OK
    front's ``message`` accounts for every target, so it says why the front has fewer
    points than asked.
    """

    t0 = time.perf_counter()
    rng = np.random.default_rng(0) if rng is None else rng
    system = spec.scenarios[0].system
    c = spec.constraints
    zeta = min(max(_PLACEMENT_ZETA, _PLACEMENT_INSIDE * (c.min_damping or 0.0)), 0.99)
    lo, hi = _dominant_range(spec)
    omegas = np.geomspace(lo, hi, points) if points > 1 else np.array([math.sqrt(lo * hi)])
    designs: list[dict[str, float] | None] = []
    residuals, exact = [], []
    count = 0
    for k, w in enumerate(omegas):
        try:
            pl = place_poles(system, spec.base_gains, spec.variables, float(w), zeta, rng=rng,
                             starts=2)
        except TeleopError:
            designs.append(None)
            residuals.append(math.nan)
            exact.append(False)
            continue
        count += 1
        # the variables' values, through the problem's own tie rules (force reflection)
        designs.append(spec.gains({v.name: pl.gains[v.targets[0]] for v in spec.variables}))
        residuals.append(pl.residual)
        exact.append(pl.status is PlacementStatus.EXACT)
        if progress is not None:
            progress(0.9 * (k + 1) / len(omegas))
    swept = sweep_designs(spec, designs, points, "not placed")
    evals, count = list(swept.evaluations), count + swept.evaluated
    if progress is not None:
        progress(1.0)
    extra = {"zeta": zeta, "omega_n": tuple(float(w) for w in omegas),
             "residual": tuple(residuals), "exact": tuple(exact), "designs": tuple(designs),
             "outcome": swept.outcome, "violated": swept.violated, "errors": swept.errors}
    front = assemble_front(spec, "placement", evals, points=points, count=count,
                           seconds=time.perf_counter() - t0, extra=extra, exhaustive=False)
    if front.status is not FrontStatus.OK:
        return front
    return replace(front, message=_placement_message(extra, len(front.points)))


def _placement_message(extra: Mapping[str, Any], on_front: int) -> str:
    """What became of every target (the counts of ``extra``): why the front has the points
    it has."""
    omegas, outcome = extra["omega_n"], extra["outcome"]
    n = len(omegas)
    placed = [r for r in extra["residual"] if math.isfinite(r)]
    n_exact = sum(extra["exact"])
    text = (f"placement: {n} targets, ωn from {omegas[0]:.4g} to {omegas[-1]:.4g} rad/s at "
            f"ζ = {extra['zeta']:.3g}; {len(placed)} placed ({n_exact} exactly")
    if len(placed) > n_exact:
        text += (f", {len(placed) - n_exact} by least squares, the nearest pole up to "
                 f"{100 * max(placed):.2g} % of |s*| off its target")
    text += ")"
    return text + "; " + account(outcome, extra["violated"], on_front)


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
