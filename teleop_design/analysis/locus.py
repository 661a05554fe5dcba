"""Root loci along any gain or parameter, with adaptive steps and sorted branches."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from .._args import check_count, check_real
from .._threads import with_single_blas_thread
from ..errors import RequestError
from ._dispatch import digital as _digital
from .crossings import StabilityLimits, _rank_one, _sampled, stability_limits
from .path import Path
from .poles import finite_eigvals

__all__ = ["RootLocus", "root_locus", "locus_poles", "sort_branches", "locus_zeros"]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]
MAX_POINTS = 100_000
"""The most gains a locus evaluates (explicit or adaptive): an eigenvalue problem each."""


@dataclass(frozen=True)
class RootLocus:
    """Closed-loop poles along a path.

    Attributes
    ----------
    vary, unit
        The varied quantity and its unit.
    gains
        Values of the varied quantity, increasing, shape ``(K,)``.
    poles
        Poles in rad/s, shape ``(K, n)``; column ``j`` is one branch, continuous in the gain.
    start
        Poles at the first value (the "open-loop" poles when the range starts at 0).
    zeros
        Where the branches end as the value grows without bound (finite zeros of the
        rank-one loop), or ``None`` where the path has no such zeros.
    limits
        The exact crossings and stable intervals in the range.
    """

    vary: str
    unit: str
    gains: Array
    poles: CArray
    start: CArray
    zeros: CArray | None
    limits: StabilityLimits


def explicit_gains(gains: object) -> Array:
    """A locus's explicit values as a 1-D float array.

    Raises
    ------
    RequestError
        Not 1 to :data:`MAX_POINTS` finite numbers (``key="gains"``).
    """
    try:
        ks = np.asarray(gains, dtype=float)
    except (TypeError, ValueError):
        ks = np.array([np.nan])
    if ks.ndim != 1 or not 0 < ks.size <= MAX_POINTS or not np.all(np.isfinite(ks)):
        raise RequestError(
            f"explicit gains must be a 1-D array of 1 to {MAX_POINTS} finite numbers",
            key="gains",
        )
    return ks


@with_single_blas_thread
def locus_poles(path: Path, gains: Array) -> CArray:
    """Finite poles at each value of ``gains`` (unsorted within a row), shape ``(K, n)``.

    The matrices of an affine path are formed in one batch and their eigenvalues computed by
    LAPACK's balancing eigensolver in one vectorised call.
    """
    if _sampled(path):  # the discrete poles mapped to s
        log_poles, sampled_locus_poles = _digital("log_poles"), _digital("sampled_locus_poles")

        return log_poles(sampled_locus_poles(path, gains), path.Ts)  # type: ignore[attr-defined]
    gains = np.asarray(gains, dtype=float)
    n = path.n_dynamic
    if path.A0 is not None and path.A1 is not None and n == path.E.shape[0]:
        stack = path.A0[None, :, :] + gains[:, None, None] * path.A1[None, :, :]
    else:
        stack = np.stack([path.standard(k) for k in gains])
    return np.linalg.eigvals(stack)


def sort_branches(poles: CArray) -> CArray:
    """Reorder each row of ``poles`` so that column ``j`` is a continuous branch.

    Consecutive rows are matched by nearest neighbour, vectorised over all rows; where that
    is not one-to-one the row is matched by the optimal assignment (Hungarian method).
    """
    K, n = poles.shape
    if K < 2 or n < 2:
        return poles.copy()
    dist = np.abs(poles[1:, None, :] - poles[:-1, :, None])  # (K-1, prev j, next i)
    match = np.argmin(dist, axis=2)  # for each previous pole, nearest next pole
    ok = np.all(np.sort(match, axis=1) == np.arange(n), axis=1)
    for r in np.flatnonzero(~ok):
        _, match[r] = linear_sum_assignment(dist[r])
    out = np.empty_like(poles)
    out[0] = poles[0]
    idx = np.arange(n)
    for r in range(K - 1):
        idx = match[r][idx]
        out[r + 1] = poles[r + 1, idx]
    return out


@with_single_blas_thread
def locus_zeros(path: Path) -> CArray | None:
    """Finite zeros of the rank-one loop ``cᵀ (sE − A0)⁻¹ b`` (where the branches end)."""
    if _sampled(path):
        sampled_locus_zeros = _digital("sampled_locus_zeros")

        return sampled_locus_zeros(path)  # type: ignore[arg-type]
    if path.A0 is None or path.A1 is None:
        return None
    rank, b, c = _rank_one(path.A1)
    if rank != 1:
        return None
    M = np.block([[path.A0, b[:, None]], [c[None, :], np.zeros((1, 1))]])
    N = sla.block_diag(path.E, np.zeros((1, 1)))
    z = finite_eigvals(M, N)
    z = z[np.abs(z) < 1e12]
    return z[np.lexsort((z.imag, z.real))]


@with_single_blas_thread
def root_locus(
    path: Path,
    low: float = 0.0,
    high: float = np.inf,
    *,
    gains: Array | None = None,
    max_points: int = 3000,
    max_step: float = 0.03,
) -> RootLocus:
    """The root locus along ``path`` over ``[low, high]``.

    Parameters
    ----------
    path
        What varies (see :func:`teleop_design.analysis.path.path_along`).
    low, high
        The range; ``high = inf`` follows the branches until they are close to their end
        (a thousand times past the largest crossing or characteristic value).
    gains
        Explicit values to evaluate instead of the adaptive steps.
    max_points
        Upper bound on the number of adaptive values.
    max_step
        Largest move of any branch between consecutive values, relative to the pole's
        magnitude (with a floor of 1e-3 of the spectral radius).

    Raises
    ------
    RequestError
        An empty or non-numeric range, or bad explicit gains.
    """
    if _sampled(path):  # a digital loop: branches followed in the z-plane
        sampled_root_locus = _digital("sampled_root_locus")

        return sampled_root_locus(path, low, high, gains=gains,  # type: ignore[arg-type]
                                  max_points=max_points, max_step=max_step)
    max_points = check_count(max_points, "max_points", 2, MAX_POINTS)
    max_step = check_real(max_step, "max_step", 0.0, 1.0, open_low=True)
    limits = stability_limits(path, low, high)
    low = limits.low
    if gains is not None:
        ks = explicit_gains(gains)
        ks = np.sort(ks)
        raw = locus_poles(path, ks)
    else:
        ks = _initial_grid(path, low, high, limits)
        raw = locus_poles(path, ks)
        ks, raw = _refine(path, ks, raw, max_points, max_step)
    zeros = locus_zeros(path)
    if gains is None and not np.isfinite(high) and zeros is not None:
        # Follow the branches until each zero near the poles has a branch within 1 % of it.
        for _ in range(8):
            if _ends_at_zeros(raw[-1], raw[0], zeros) or ks.size >= max_points:
                break
            top = ks[-1]
            more = np.geomspace(top, 10 * top, 25)[1:] if top > 0 else np.linspace(top, top + 1, 25)[1:]
            ks = np.concatenate([ks, more])
            raw = np.concatenate([raw, locus_poles(path, more)])
            ks, raw = _refine(path, ks, raw, max_points, max_step)
    poles = sort_branches(raw)
    return RootLocus(path.name, path.unit, ks, poles, poles[0].copy(), zeros, limits)


def _ends_at_zeros(last: CArray, start: CArray, zeros: CArray) -> bool:
    """Whether every zero within the span of the starting poles has a pole within 1 % of it."""
    span = float(np.max(np.abs(start))) if start.size else 0.0
    near = zeros[np.abs(zeros) <= span]
    return all(np.min(np.abs(last - z)) <= 0.01 * max(abs(z), 1e-9) for z in near)


def _characteristic(path: Path, limits: StabilityLimits) -> float:
    scales = [abs(c.gain) for c in limits.crossings if np.isfinite(c.gain) and c.gain != 0]
    if abs(path.nominal) > 0:
        scales.append(abs(path.nominal))
    if path.A0 is not None and path.A1 is not None:
        a1 = np.linalg.norm(path.A1)
        if a1 > 0:
            scales.append(np.linalg.norm(path.A0) / a1)
    return max(scales) if scales else 1.0


def _initial_grid(path: Path, low: float, high: float, limits: StabilityLimits) -> Array:
    kc = _characteristic(path, limits)
    top = high if np.isfinite(high) else max(1e3 * kc, low + kc)
    bottom = low if np.isfinite(low) else -top
    pts = [bottom, top]
    if bottom >= 0:
        start = max(bottom, 1e-6 * kc)
        pts += list(np.geomspace(start, top, 120))
    else:
        pos = np.geomspace(1e-6 * kc, max(top, 1e-6 * kc * 2), 60) if top > 0 else []
        neg = -np.geomspace(1e-6 * kc, -bottom, 60)
        pts += list(pos) + list(neg) + ([0.0] if bottom < 0 < top else [])
    pts += [c.gain for c in limits.crossings if np.isfinite(c.gain)]
    ks = np.unique(np.clip(np.asarray(pts, float), bottom, top))
    return ks


def _refine(path: Path, ks: Array, raw: CArray, max_points: int, max_step: float) -> tuple[Array, CArray]:
    for _ in range(12):
        if ks.size >= max_points:
            break
        srt = sort_branches(raw)
        radius = max(float(np.max(np.abs(srt))), 1e-300)
        floor = 1e-3 * radius
        move = np.abs(np.diff(srt, axis=0)) / (np.abs(srt[:-1]) + floor)
        bad = np.flatnonzero(np.max(move, axis=1) > max_step)
        if bad.size == 0:
            break
        bad = bad[: max_points - ks.size]
        a, b = ks[bad], ks[bad + 1]
        mids = np.where((a > 0) & (b / np.maximum(a, 1e-300) > 4), np.sqrt(np.abs(a * b)), 0.5 * (a + b))
        new = locus_poles(path, mids)
        ks = np.concatenate([ks, mids])
        raw = np.concatenate([raw, new])
        order = np.argsort(ks, kind="stable")
        ks, raw = ks[order], raw[order]
    return ks, raw
