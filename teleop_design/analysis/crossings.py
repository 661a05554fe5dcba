"""Exact imaginary-axis crossings along a path, and the stable intervals they bound.

Along a gain ``k`` the pencil is ``s E − A0 − k A1``. Where ``A1 = b cᵀ`` has rank one (every
single gain, and parameters such as ``K4`` or ``Ke``), ``det(s E − A(k)) = det(s E − A0)
(1 − k G(s))`` with ``G(s) = cᵀ (s E − A0)⁻¹ b``, and a root ``s = jω`` at a real ``k`` needs
``G(jω)`` real. Since ``G(−jω) = conj G(jω)``, the crossing frequencies are the zeros on the
imaginary axis of ``H(s) = G(s) − G(−s)``, the generalized eigenvalues of a pencil of size
``2n + 1`` built from ``(E, A0, b, c)`` and ``(E, −A0, b, c)``. Each candidate is refined by
Newton's method on ``Im G(jω) = 0`` and gives ``k = 1 / Re G(jω)``; ``ω = 0`` and (for a
descriptor pencil) ``ω = ∞`` are checked directly. No frequency or gain grid is scanned.

Where ``A1`` has higher rank (tied gains, the motor constant), ``A(k)`` has a pair
``±jω`` exactly when the Kronecker sum ``A(k) ⊗ I + I ⊗ A(k)`` is singular: a generalized
eigenvalue problem in ``k`` of size ``n²``. Non-affine paths (masses, the reducer ratio)
are followed by continuation and each change in the count of unstable poles is refined by
bracketing to the same tolerance; their crossings say ``method = "continuation"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from .._args import check_instance
from .._threads import with_single_blas_thread
from ..errors import RequestError
from ._dispatch import digital as _digital
from .path import Path
from .poles import finite_eigvals

__all__ = ["Crossing", "StabilityLimits", "crossings", "stability_limits", "unstable_count"]

Array = NDArray[np.float64]
Direction = Literal["unstable", "stable"]

_REL = 1e-12  # relative tolerance of the refined gain (the promise is 1e-9)


@dataclass(frozen=True)
class Crossing:
    """One crossing of the imaginary axis by a pair of poles (or a real pole at ω = 0).

    Attributes
    ----------
    gain
        Value of the varied quantity at the crossing, in the path's unit.
    omega
        Crossing frequency, rad/s (``inf``: a pole passes through infinity).
    direction
        ``"unstable"`` when, as the value increases through ``gain``, the poles move into the
        right half-plane; ``"stable"`` when they move out of it.
    method
        ``"exact"`` (rank-one pencil), ``"kronecker"`` or ``"continuation"``.
    """

    gain: float
    omega: float
    direction: Direction
    method: str


@dataclass(frozen=True)
class StabilityLimits:
    """The crossings of a path in a range, and the stable intervals between them.

    ``stable_intervals`` are closed-open ``(low, high)`` pairs; ``high`` is ``inf`` for an
    interval that is stable up to the end of an unbounded range.
    """

    vary: str
    unit: str
    low: float
    high: float
    crossings: tuple[Crossing, ...]
    stable_intervals: tuple[tuple[float, float], ...]


@with_single_blas_thread
def unstable_count(path: Path, k: float, tol: float = 0.0) -> int:
    """Number of poles with real part above ``tol`` (rad/s) at ``k``."""
    return int(np.sum(path.poles(k).real > tol))


@with_single_blas_thread
def crossings(path: Path, low: float = 0.0, high: float = np.inf) -> tuple[Crossing, ...]:
    """Every imaginary-axis crossing along ``path`` with ``low <= k <= high``, sorted by gain.

    Raises
    ------
    RequestError
        ``low >= high`` or a bound is not a number.
    """
    check_instance(path, Path, "path", "a Path (teleop_design.analysis.path.path_along)")
    if _sampled(path):  # a digital loop: unit-circle crossings (analysis.sampled.stability)
        sampled_crossings = _digital("sampled_crossings")

        return sampled_crossings(path, low, high)
    _check_range(low, high)
    low = max(low, path.lower)
    if path.A0 is not None and path.A1 is not None:
        rank, b, c = _rank_one(path.A1)
        if rank == 0:
            found: list[Crossing] = []
        elif rank == 1:
            found = _exact_rank_one(path.E, path.A0, b, c, path.n_dynamic)
        elif path.n_dynamic == path.E.shape[0]:
            found = _kronecker(path.A0, path.A1)
        else:
            return _continuation(path, low, high)
    else:
        return _continuation(path, low, high)
    kept = [_infinite_direction(path, c) for c in found if low <= c.gain <= high]
    kept.sort(key=lambda c: (c.gain, c.omega))
    return tuple(_dedupe(kept))


@with_single_blas_thread
def stability_limits(path: Path, low: float = 0.0, high: float = np.inf) -> StabilityLimits:
    """Crossings in ``[low, high]`` and the stable intervals they bound.

    Stability inside each interval between consecutive crossings is decided from the
    eigenvalues at one interior point, so an interval is reported stable only where the
    poles were seen to be in the open left half-plane. A digital loop's path (its poles the
    discrete ones mapped to ``s``) gives its unit-circle limits.
    """
    if _sampled(path):
        sampled_limits = _digital("sampled_limits")

        return sampled_limits(path, low, high)
    cs = crossings(path, low, high)
    low = max(low, path.lower)
    bounds = sorted({low, high, *(c.gain for c in cs)})
    intervals: list[tuple[float, float]] = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        k = _interior(a, b)
        if unstable_count(path, k, tol=0.0) == 0 and np.max(path.poles(k).real) < 0:
            if intervals and intervals[-1][1] == a:
                intervals[-1] = (intervals[-1][0], b)
            else:
                intervals.append((a, b))
    return StabilityLimits(path.name, path.unit, low, high, cs, tuple(intervals))


# --------------------------------------------------------------------------- internals


def _sampled(path: Path) -> bool:
    """Whether ``path`` is a sampled-data loop's (its matrix a transition ``F``)."""
    return bool(getattr(path, "sampled", False))


def _check_range(low: float, high: float) -> None:
    for name, x in (("low", low), ("high", high)):
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
            raise RequestError(f"the range's {name} must be a number, got {x!r}", key=name)
        if isinstance(x, int) and abs(x) > 10**300:
            raise RequestError(f"the range's {name} is too large (use inf), got an integer of "
                               f"{len(str(abs(x)))} digits", key=name)
    if not (np.isfinite(low) or low == -np.inf) or np.isnan(high) or not low < high:
        raise RequestError(f"the range must have low < high, got [{low}, {high}]")


def _interior(a: float, b: float) -> float:
    if np.isinf(a) and np.isinf(b):
        return 0.0  # no crossing on the whole line: any point decides
    if np.isinf(b):
        return max(2.0 * a, a + 1.0) if a >= 0 else (a / 2.0 if a < -1 else 1.0)
    if np.isinf(a):
        return min(2.0 * b, b - 1.0) if b <= 0 else (b / 2.0 if b > 1 else -1.0)
    if a > 0 and b / a > 10:
        return float(np.sqrt(a * b))
    return 0.5 * (a + b)


def _rank_one(A1: Array) -> tuple[int, Array, Array]:
    """Rank of ``A1`` (relative threshold 1e-12) and, for rank one, ``b, c`` with ``A1 = b cᵀ``."""
    if not np.any(A1):
        return 0, np.zeros(0), np.zeros(0)
    U, s, Vt = np.linalg.svd(A1)
    rank = int(np.sum(s > 1e-12 * s[0]))
    return rank, U[:, 0] * s[0], Vt[0]


def _balance(E: Array, A0: Array, b: Array, c: Array) -> tuple[Array, Array, Array, Array]:
    """Diagonal similarity making ``A0 + b cᵀ`` balanced; keeps a diagonal ``E`` unchanged."""
    M = np.abs(A0) + np.abs(np.outer(b, c)) + np.abs(E)
    _, T = sla.matrix_balance(M, permute=False, separate=True)
    d = T[0]
    return E * d[None, :] / d[:, None], A0 * d[None, :] / d[:, None], b / d, c * d


def _G_batch(E: Array, A0: Array, b: Array, c: Array, s: NDArray[np.complex128]) -> tuple[
    NDArray[np.complex128], NDArray[np.complex128]
]:
    """``G(s)`` and ``G'(s) = −cᵀ M⁻¹ E M⁻¹ b`` (``M = sE − A0``) at every ``s``, batched."""
    n, P = A0.shape[0], s.size
    M = s[:, None, None] * E[None] - A0[None]
    both = np.concatenate([M, np.swapaxes(M, 1, 2)])  # M x = b and Mᵀ y = c in one call
    rhs = np.concatenate([np.broadcast_to(b, (P, n)), np.broadcast_to(c, (P, n))]).astype(complex)
    sol = np.linalg.solve(both, rhs[..., None])[..., 0]
    x, y = sol[:P], sol[P:]
    return x @ c, -np.einsum("pi,ij,pj->p", y, E, x)


def _exact_rank_one(E: Array, A0: Array, b: Array, c: Array, n_dyn: int) -> list[Crossing]:
    E, A0, b, c = _balance(E, A0, b, c)
    n = A0.shape[0]
    if n_dyn == n:
        # G(s) − G(−s) = 2s cᵀ (s²I − A0²)⁻¹ b: its zeros in μ = s² are the invariant zeros
        # of (A0², b, cᵀ), and a crossing at jω is a real negative μ = −ω².
        M = np.block([[A0 @ A0, b[:, None]], [c[None, :], np.zeros((1, 1))]])
        N = sla.block_diag(np.eye(n), np.zeros((1, 1)))
        mu = finite_eigvals(M, N)
        scale = max(1.0, float(np.max(np.abs(mu)))) if mu.size else 1.0
        keep = (np.abs(mu.imag) <= 1e-6 * np.maximum(np.abs(mu), 1e-6 * scale)) & (mu.real < 0)
        cand = np.sqrt(-mu[keep].real)
    else:
        Z = np.zeros((n, n))
        M = np.block(
            [
                [A0, Z, b[:, None]],
                [Z, -A0, b[:, None]],
                [c[None, :], c[None, :], np.zeros((1, 1))],
            ]
        )
        N = sla.block_diag(E, E, np.zeros((1, 1)))
        z = finite_eigvals(M, N)
        scale = max(1.0, float(np.max(np.abs(z)))) if z.size else 1.0
        on_axis = np.abs(z.real) <= 1e-5 * np.maximum(np.abs(z), 1e-3 * scale)
        cand = np.abs(z[on_axis].imag)
    cand = np.sort(cand[cand > 0])
    if cand.size:
        cand = cand[np.r_[True, np.diff(cand) > 1e-6 * cand[1:]]]
    # Newton on Im G(jω) = 0 (d/dω Im G(jω) = Re G'(jω)), every candidate at once. The
    # candidates are eigenvalues, accurate to ~1e-8: two steps reach rounding level, so the
    # values from the last evaluation are those at the crossing to that level.
    w = cand.copy()
    g = np.zeros(w.size, complex)
    dg = np.zeros(w.size, complex)
    active = np.ones(w.size, dtype=bool)
    for _ in range(5):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        g[idx], dg[idx] = _G_batch(E, A0, b, c, 1j * w[idx])
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(dg[idx].real != 0, g[idx].imag / dg[idx].real, 0.0)
        done = np.abs(step) <= 1e-12 * np.abs(w[idx])
        w[idx[~done]] -= step[~done]
        active[idx[done]] = False
    ok = ~active & (w > 0) & (np.abs(w - cand) <= 1e-3 * np.maximum(cand, 1.0))
    try:
        g0, dg0 = _G_batch(E, A0, b, c, np.zeros(1, complex))
    except np.linalg.LinAlgError:
        # A pole at s = 0 for every gain (A0 singular and b or c blind to it, as an order-3
        # slave with no structure spring, K4 = 0): no crossing at ω = 0 to find.
        g0 = dg0 = np.full(1, np.nan, complex)
    w, g, dg = np.r_[0.0, w[ok]], np.r_[g0, g[ok]], np.r_[dg0, dg[ok]]
    norm0 = np.linalg.norm(A0)
    bc = np.linalg.norm(b) * np.linalg.norm(c)
    out: list[Crossing] = []
    for wi, gi, dgi in zip(w, g, dg):
        if not (np.isfinite(gi) and np.isfinite(dgi)) or gi.real == 0 or dgi == 0:
            continue
        if abs(gi.imag) > 1e-7 * abs(gi):
            continue
        k = 1.0 / gi.real
        if abs(k) * bc > 1e8 * norm0:
            continue  # far beyond every pole: numerically meaningless
        # 1 − k G(λ) = 0 gives dλ/dk = −G(λ) / (k G'(λ)) = −1 / (k² G'(λ))
        dl = -1.0 / (k * k * dgi)
        out.append(Crossing(float(k), float(wi), "unstable" if dl.real > 0 else "stable", "exact"))
    if n_dyn < n:
        # A pole through infinity where the algebraic block A22 − k b2 c2ᵀ turns singular.
        A22, b2, c2 = A0[n_dyn:, n_dyn:], b[n_dyn:], c[n_dyn:]
        try:
            g_inf = -float(c2 @ np.linalg.solve(A22, b2))
        except np.linalg.LinAlgError:
            g_inf = 0.0
        if g_inf != 0:
            # direction set by _infinite_direction from the poles on either side
            out.append(Crossing(float(1.0 / g_inf), float("inf"), "unstable", "exact"))
    return out


def _kronecker(A0: Array, A1: Array) -> list[Crossing]:
    n = A0.shape[0]
    d = np.abs(A0) + np.abs(A1)
    _, T = sla.matrix_balance(d, permute=False, separate=True)
    sc = T[0]
    A0 = A0 * sc[None, :] / sc[:, None]
    A1 = A1 * sc[None, :] / sc[:, None]
    eye = np.eye(n)
    norm0, norm1 = np.linalg.norm(A0), np.linalg.norm(A1)
    P = np.kron(A0, eye) + np.kron(eye, A0)
    Q = np.kron(A1, eye) + np.kron(eye, A1)
    ks = sla.eigvals(P, -Q)
    ks = ks[np.isfinite(ks)]
    out: list[Crossing] = []
    for k0 in ks:
        if abs(k0.imag) > 1e-6 * max(abs(k0), 1.0):
            continue
        k = float(k0.real)
        w = np.linalg.eigvals(A0 + k * A1)
        i = int(np.argmin(np.abs(w.real)))
        # Newton on Re λ(k) = 0 with dλ/dk from the eigenvectors
        for _ in range(20):
            lam, vl, vr = sla.eig(A0 + k * A1, left=True, right=True)
            i = int(np.argmin(np.abs(lam.real) + 1e-300))
            dl = (vl[:, i].conj() @ A1 @ vr[:, i]) / (vl[:, i].conj() @ vr[:, i])
            if dl.real == 0:
                break
            step = lam[i].real / dl.real
            k -= step
            if abs(step) <= 1e-15 * max(abs(k), 1e-300):
                break
        lam = np.linalg.eigvals(A0 + k * A1)
        i = int(np.argmin(np.abs(lam.real)))
        scale = max(1.0, abs(lam[i]))
        if abs(lam[i].real) > 1e-8 * scale or abs(k) * norm1 > 1e8 * norm0:
            continue  # not on the axis, or a value so large the loop is numerically meaningless
        # The Kronecker pencil is ill-conditioned: keep only a real change of stability.
        h = 1e-6 * abs(k) if k else 1e-12
        below = int(np.sum(np.linalg.eigvals(A0 + (k - h) * A1).real > 0))
        above = int(np.sum(np.linalg.eigvals(A0 + (k + h) * A1).real > 0))
        if below == above:
            continue
        d: Direction | None = "unstable" if above > below else "stable"
        if d is not None:
            out.append(Crossing(k, float(abs(lam[i].imag)), d, "kronecker"))
    return out


def _continuation(path: Path, low: float, high: float) -> tuple[Crossing, ...]:
    """Crossings of a non-affine path: count changes along a fine path, refined by bracketing."""
    lo = max(low, path.lower)
    hi = high if np.isfinite(high) else max(1e3 * max(abs(path.nominal), 1.0), 10 * lo)
    if lo > 0:
        ks = np.geomspace(lo, hi, 400)
    else:
        ks = np.concatenate([[lo], np.geomspace(max(hi * 1e-8, 1e-12), hi, 400)])
    counts = [unstable_count(path, k) for k in ks]
    out: list[Crossing] = []
    for a, b, ca, cb in zip(ks[:-1], ks[1:], counts[:-1], counts[1:]):
        if ca == cb:
            continue
        while b - a > _REL * max(abs(a), abs(b)):
            m = 0.5 * (a + b)
            if unstable_count(path, m) == ca:
                a = m
            else:
                b = m
        k = 0.5 * (a + b)
        lam = path.poles(k)
        w = float(abs(lam[np.argmin(np.abs(lam.real))].imag))
        out.append(Crossing(k, w, "unstable" if cb > ca else "stable", "continuation"))
    return tuple(out)


def _infinite_direction(path: Path, c: Crossing) -> Crossing:
    """Direction of a pole through infinity, from the unstable counts on either side."""
    if np.isfinite(c.omega):
        return c
    h = 1e-7 * max(abs(c.gain), 1e-12)
    before, after = unstable_count(path, c.gain - h), unstable_count(path, c.gain + h)
    return Crossing(c.gain, c.omega, "unstable" if after > before else "stable", c.method)


def _dedupe(cs: list[Crossing]) -> list[Crossing]:
    out: list[Crossing] = []
    for c in cs:
        if out and abs(c.gain - out[-1].gain) <= 1e-9 * max(abs(c.gain), 1e-300) and (
            abs(c.omega - out[-1].omega) <= 1e-6 * max(c.omega, 1.0)
        ):
            continue
        out.append(c)
    return out
