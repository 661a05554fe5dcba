"""The figure loci and what is read off them: bands, first crossings, pole-zero-pole triads.

A branch of a locus is assigned to a band (:data:`~teleop_design.paper.results.ACTUATOR_LOAD_BAND`,
:data:`~teleop_design.paper.results.JITTER_BAND`) by its pole at the start of the locus and then
followed along the branch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..analysis.crossings import Crossing
from ..analysis.locus import RootLocus, root_locus
from ..analysis.path import path_along
from ..errors import RequestError
from ..models.system import Effector, Teleoperator
from ..params import Params
from ..problem_file import Problem
from .results import _COINCIDE, CArray

__all__ = ["figure_locus", "band_crossing", "triads", "triad_separation"]

def _teleoperator(problem: Problem) -> Teleoperator:
    if not isinstance(problem.system, Teleoperator):
        raise RequestError(f"{problem.source}: needs a teleoperator problem")
    return problem.system


def _effector(problem: Problem) -> Effector:
    if not isinstance(problem.system, Effector):
        raise RequestError(f"{problem.source}: needs an effector problem")
    return problem.system


def _locus_request(problem: Problem) -> tuple[str, float, float]:
    if problem.locus is None:
        raise RequestError(f"{problem.source}: the problem has no [locus] table (what to vary)")
    return problem.locus.vary, problem.locus.low, problem.locus.high


def figure_locus(problem: Problem) -> RootLocus:
    """The root locus a figure's problem file asks for (its ``[locus]`` table).

    Raises
    ------
    RequestError
        The problem has no ``[locus]`` table, or the request is invalid.
    """
    vary, low, high = _locus_request(problem)
    return root_locus(path_along(problem.system, problem.gains, vary), low, high)


def _in_band(s: CArray, band: tuple[float, float]) -> NDArray[np.bool_]:
    mag = np.abs(s)
    return (s.imag > 1e-9 * mag) & (mag >= band[0]) & (mag < band[1])


def _band_poles(poles: CArray, band: tuple[float, float]) -> CArray:
    """The complex poles (upper half-plane) whose natural frequency lies in ``band``."""
    poles = np.asarray(poles)
    return poles[_in_band(poles, band)]


def _band_branches(locus: RootLocus, band: tuple[float, float]) -> list[int]:
    """Branches of ``locus`` whose starting pole is complex (upper half) and in ``band``."""
    return [int(j) for j in np.flatnonzero(_in_band(np.asarray(locus.start), band))]


def band_crossing(cs: Sequence[Crossing], band: tuple[float, float],
                  direction: str = "unstable") -> Crossing | None:
    """The first crossing in ``cs`` (by gain) in ``direction`` with ω in ``band`` (rad/s)."""
    hits = [c for c in cs if c.direction == direction and band[0] <= c.omega < band[1]]
    return min(hits, key=lambda c: c.gain) if hits else None


def _first_unstable(cs: Sequence[Crossing]) -> Crossing | None:
    hits = [c for c in cs if c.direction == "unstable"]
    return min(hits, key=lambda c: c.gain) if hits else None


def triad_separation(locus: RootLocus) -> NDArray[np.float64]:
    """For each zero of the locus, how far the nearest pole gets from it along the locus.

    ``sep(z) = max_k min_j |p_j(k) − z| / |z|`` over the computed values ``k``: zero where a
    pole sits on ``z`` at every value (a fixed pole cancelled by the zero). Empty where the
    locus has no zeros.
    """
    if locus.zeros is None or locus.zeros.size == 0:
        return np.zeros(0)
    z = np.asarray(locus.zeros)
    d = np.min(np.abs(locus.poles[:, :, None] - z[None, None, :]), axis=1)  # (K, zeros)
    return np.max(d, axis=0) / np.maximum(np.abs(z), 1.0)


def triads(locus: RootLocus, rel: float = _COINCIDE) -> tuple[complex, ...]:
    """Zeros of the locus on which a pole sits at every computed value (pole-zero-pole triads).

    A triad is a pole that does not move, a zero on it, and the pole that does (paper,
    section 4.1). A zero counts when its :func:`triad_separation` is at most ``rel``.
    """
    if locus.zeros is None:
        return ()
    sep = triad_separation(locus)
    return tuple(complex(z) for z, d in zip(np.asarray(locus.zeros), sep) if d <= rel)


def _closest_zero(points: CArray, zeros: CArray | None) -> float:
    """Largest (over ``points``) relative distance to the nearest zero."""
    if zeros is None or zeros.size == 0 or points.size == 0:
        return math.inf
    return float(max(np.min(np.abs(zeros - p)) / abs(p) for p in points))


def _effector_poles(params: Params, order: int, kf: float) -> CArray:
    """Poles of one effector with Kp = 0 and force gain ``kf``: "the poles of the effector"."""
    return path_along(Effector(params, order), {"Kf": kf}, "Kp").poles(0.0)
