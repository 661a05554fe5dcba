"""Characteristic roots of a delay system: Chebyshev collocation of the solution operator's
generator, every eigenvalue refined by Newton's method on the exact characteristic equation.

``dx/dt = A x(t) + Σ_k A_k x(t − τ_k)`` has the characteristic matrix
``M(s) = s I − A − Σ_k A_k e^(−s τ_k)``; the number of collocation nodes follows the node rule
``N = ceil(1.5 R(α) τ_max) + 8`` that resolves every root right of ``Re s = α``. The method,
the node rule and its stated limit: ``docs/delay.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from ..._args import check_count
from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.closed_loop import ClosedLoop
from ...models.system import System, as_loop

__all__ = ["DelayRoots", "characteristic_roots", "delay_spectrum", "MAX_NODES", "MAX_COUNT_PER_STATE"]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]
Terms = Sequence[tuple[float, Array]]

_NODE_FACTOR = 1.5  # nodes per unit of R(α) τ_max (resolves |s| τ_max ≤ 0.7 N, docs/delay.md)
_NODE_EXTRA = 8
_MIN_NODES = 10
MAX_NODES = 2000
"""The most collocation nodes ``max_nodes`` may allow (an eigenvalue problem of n·N rows)."""


@dataclass(frozen=True)
class DelayRoots:
    """The rightmost characteristic roots of a delay system.

    Attributes
    ----------
    roots
        Roots in rad/s, rightmost first (conjugate pairs kept together).
    spectral_abscissa
        Largest real part of any root, rad/s (the system is stable when it is negative).
    residuals
        Relative backward error of each root, ``‖M(s) v‖ / ((|s| + ‖A‖ + Σ‖A_k‖ |e^(−sτ_k)|)
        ‖v‖)`` in the balanced coordinates.
    n_nodes
        Chebyshev nodes of the discretization used (0 when there is no delay).
    converged
        Whether every root's Newton iteration converged and the node rule was met within
        ``max_nodes``.
    """

    roots: CArray
    spectral_abscissa: float
    residuals: Array
    n_nodes: int
    converged: bool


@with_single_blas_thread
def characteristic_roots(
    A: Array,
    delayed: Terms = (),
    *,
    count: int | None = None,
    max_nodes: int = 200,
    min_nodes: int = _MIN_NODES,
    strict: bool = False,
) -> DelayRoots:
    """Rightmost roots of ``det(s I − A − Σ_k A_k e^(−s τ_k)) = 0``.

    Parameters
    ----------
    A
        Undelayed matrix, ``n × n``, 1/s.
    delayed
        ``(τ_k, A_k)`` pairs: delays in s (non-negative) and their ``n × n`` matrices.
    count
        How many rightmost roots to return (default ``n``; a conjugate pair is completed,
        so one more may be returned). Fewer come back where the system has fewer roots (a
        nilpotent delay coupling): when two refinements of the nodes find no new root.
    max_nodes
        Upper bound on the Chebyshev nodes; beyond it the result says ``converged=False``.
    min_nodes
        Lower bound on the nodes (to check the node rule with more nodes than it asks for).
    strict
        Raise where the node rule for the roots right of the axis already needs more than
        ``max_nodes`` (the delay is too long for the loop's rates: ``R(0) τ_max > (max_nodes
        − 8) / 1.5``) instead of returning ``converged=False`` after the work.

    Raises
    ------
    RequestError
        Matrices of the wrong shape, non-finite entries, or a negative delay; ``count`` not
        an integer from 1 to ``10 n`` (``key="count"``); with ``strict``, a delay beyond the
        stated limit (``key="channel.T"``).
    """
    A, terms = _check_terms(A, delayed)
    n = A.shape[0]
    want, max_nodes = _check_counts(n, count, max_nodes, min_nodes)
    A0 = A + sum((M for t, M in terms if t == 0), np.zeros_like(A))
    terms = [(t, M) for t, M in terms if t > 0 and np.any(M)]
    if n == 0:
        return DelayRoots(np.zeros(0, complex), -math.inf, np.zeros(0), 0, True)
    A0, terms, _ = _balance(A0, terms)
    if not terms:
        w = np.linalg.eigvals(A0)
        w = w[np.lexsort((-w.imag, -w.real))][: min(want, n)]
        w = _complete_pairs(w, np.linalg.eigvals(A0))
        res = np.array([_backward_error(A0, [], s, _null_vector(A0, [], s)) for s in w])
        return DelayRoots(w, float(np.max(w.real)), res, 0, True)
    tau_max = max(t for t, _ in terms)
    R0 = _radius(A0, terms, 0.0)
    if strict:
        _check_resolvable(R0, tau_max, max_nodes, "the loop has")
    N = min(max(_nodes(R0, tau_max), min_nodes), max_nodes)
    short = 0
    previous = -1
    while True:
        roots, res, ok = _roots_at(A0, terms, N, want)
        if roots.size >= want:
            needed = _nodes(_radius(A0, terms, min(float(np.min(roots.real)), 0.0)), tau_max)
        else:
            # Fewer roots resolved than wanted: more nodes, unless two refinements found
            # nothing new (a nilpotent delay coupling leaves finitely many roots).
            short = short + 1 if roots.size == previous else 0
            alpha = min(float(np.min(roots.real)), 0.0) if roots.size else 0.0
            needed = (
                _nodes(_radius(A0, terms, alpha), tau_max) if short >= 2 else math.ceil(1.5 * N)
            )
        previous = roots.size
        if needed <= N or N >= max_nodes:
            break
        N = min(needed, max_nodes)
    converged = ok and needed <= N and roots.size > 0
    sa = float(np.max(roots.real)) if roots.size else math.nan
    return DelayRoots(roots, sa, res, N, bool(converged))


@with_single_blas_thread
def delay_spectrum(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    count: int | None = None,
    max_nodes: int = 200,
) -> DelayRoots:
    """Rightmost characteristic roots of a closed loop with its exact delays.

    Parameters
    ----------
    system
        An :class:`Effector` or :class:`Teleoperator` (closed with ``gains``), or a
        :class:`ClosedLoop` (``gains`` change its nominal gains); see
        :func:`~teleop_design.models.as_loop`.
    gains
        Gain values.
    count, max_nodes
        See :func:`characteristic_roots`; ``count`` defaults to the model order.

    Raises
    ------
    RequestError
        Not a system or a loop (``key="system"``), a bad ``count`` (``key="count"``), or a
        delay too long for the loop's rates to resolve with ``max_nodes`` nodes
        (``key="channel.T"``; see :func:`characteristic_roots`, ``strict``).
    """
    r = as_loop(system, gains).realize()
    return characteristic_roots(r.A, r.delayed, count=count, max_nodes=max_nodes, strict=True)


def _check_counts(n: int, count: Any, max_nodes: Any, min_nodes: Any) -> tuple[int, int]:
    """``(roots wanted, max_nodes)`` of :func:`characteristic_roots`, checked."""
    top = MAX_COUNT_PER_STATE * max(n, 1)
    if count is not None and (
        isinstance(count, bool) or not isinstance(count, (int, np.integer))
        or not 1 <= count <= top
    ):
        raise RequestError(
            f"count must be an integer from 1 to {top} ({MAX_COUNT_PER_STATE} per state of the "
            f"loop), got {count!r}",
            key="count",
        )
    want = n if count is None else int(count)
    if want < 1:
        raise RequestError(f"count must be a positive integer, got {count!r}", key="count")
    max_nodes = check_count(max_nodes, "max_nodes", _MIN_NODES, MAX_NODES)
    if not _MIN_NODES <= check_count(min_nodes, "min_nodes", _MIN_NODES, MAX_NODES) <= max_nodes:
        raise RequestError(
            f"need {_MIN_NODES} <= min_nodes <= max_nodes, got {min_nodes!r} and {max_nodes!r}",
            key="min_nodes",
        )
    return want, max_nodes


def _check_terms(A: Any, delayed: Any) -> tuple[Array, list[tuple[float, Array]]]:
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or not np.all(np.isfinite(A)):
        raise RequestError(f"A must be a finite square matrix, got shape {A.shape}")
    out = []
    for item in delayed:
        try:
            tau, M = item
        except (TypeError, ValueError):
            raise RequestError(f"delayed terms must be (tau, matrix) pairs, got {item!r}") from None
        tau = float(tau)
        M = np.asarray(M, dtype=float)
        if not math.isfinite(tau) or tau < 0:
            raise RequestError(f"a delay must be finite and non-negative (s), got {tau!r}")
        if M.shape != A.shape or not np.all(np.isfinite(M)):
            raise RequestError(
                f"a delayed matrix must be finite with A's shape {A.shape}, got {M.shape}"
            )
        out.append((tau, M))
    return A, out


def _balance(A: Array, terms: Terms) -> tuple[Array, list[tuple[float, Array]], Array]:
    """One diagonal similarity balancing ``|A| + Σ|A_k|``, applied to every matrix."""
    S = np.abs(A) + sum((np.abs(M) for _, M in terms), np.zeros_like(A))
    if A.shape[0] == 0:
        return A, list(terms), np.ones(0)
    _, T = sla.matrix_balance(S, permute=False, separate=True)
    d = T[0]
    f = d[None, :] / d[:, None]
    return A * f, [(t, M * f) for t, M in terms], d


def _perron(S: Array) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(S)))) if S.size else 0.0


def _radius(A: Array, terms: Terms, alpha: float) -> float:
    """``R(α)``: every root with ``Re s ≥ α`` has ``|s| ≤ R(α)``."""
    S = np.abs(A) + sum(
        (np.abs(M) * math.exp(min(-alpha * t, 700.0)) for t, M in terms), np.zeros_like(A)
    )
    return _perron(S)


MAX_COUNT_PER_STATE = 10
"""``count`` of :func:`characteristic_roots` is at most this many roots per state."""


def _check_resolvable(R: float, tau_max: float, max_nodes: int, what: str) -> None:
    """Refuse a delay system the collocation cannot resolve within ``max_nodes`` nodes.

    Every root right of the imaginary axis lies in ``|s| ≤ R``; resolving them takes
    ``N = ceil(1.5 R τ_max) + 8`` nodes (module docstring), so the method's stated limit is
    ``R τ_max ≤ (max_nodes − 8) / 1.5`` (128 at the default 200 nodes). Beyond it the roots
    would be guessed from an unresolved discretization, and every analysis built on them
    would spend minutes on generators of size ``n (N + 1)``.

    Raises
    ------
    RequestError
        ``key="channel.T"``: the delay (with the loop's largest rates) is too long.
    """
    need = _NODE_FACTOR * R * tau_max + _NODE_EXTRA
    if math.isfinite(need) and _nodes(R, tau_max) <= max_nodes:
        return
    limit = (max_nodes - _NODE_EXTRA) / _NODE_FACTOR
    raise RequestError(
        f"an exact delay of {tau_max:.4g} s is beyond what the characteristic roots can be "
        f"resolved for: {what} rates up to R = {R:.4g} rad/s, and R·τ = {R * tau_max:.4g} would "
        f"need {need:.3g} collocation nodes, more than the limit of {max_nodes} (R·τ at most "
        f"{limit:.4g}, here a delay of at most {limit / R:.3g} s); model a longer delay with a "
        "'pade' channel",
        key="channel.T",
    )


def _nodes(R: float, tau_max: float) -> int:
    return max(_MIN_NODES, math.ceil(_NODE_FACTOR * R * tau_max) + _NODE_EXTRA)


def _cheb(N: int) -> tuple[Array, Array]:
    """Chebyshev points ``cos(jπ/N)`` and the differentiation matrix (Trefethen, ch. 6)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.r_[2.0, np.ones(N - 1), 2.0] * (-1.0) ** np.arange(N + 1)
    X = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (X + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _lagrange(x: Array, t: float) -> Array:
    """Values at ``t`` of the Lagrange basis on Chebyshev points (barycentric form)."""
    w = (-1.0) ** np.arange(x.size)
    w[0] *= 0.5
    w[-1] *= 0.5
    d = t - x
    hit = np.flatnonzero(np.abs(d) <= 1e-15)
    if hit.size:
        e = np.zeros(x.size)
        e[hit[0]] = 1.0
        return e
    q = w / d
    return q / q.sum()


def _generator(A: Array, terms: Terms, N: int) -> Array:
    """Chebyshev collocation of the infinitesimal generator, nodes ``θ_j = τ_max (x_j − 1)/2``."""
    n = A.shape[0]
    tau_max = max(t for t, _ in terms)
    x, D = _cheb(N)
    G = np.zeros((n * (N + 1), n * (N + 1)))
    top = np.zeros((N + 1, n, n))
    top[0] += A
    for t, M in terms:
        ell = _lagrange(x, 1.0 - 2.0 * t / tau_max)
        top += ell[:, None, None] * M[None]
    G[:n] = np.hstack(list(top))
    G[n:] = np.kron((2.0 / tau_max) * D[1:], np.eye(n))
    return G


def _M(A: Array, terms: Terms, s: complex) -> tuple[CArray, CArray]:
    """``M(s)`` and ``M'(s)``."""
    n = A.shape[0]
    M = s * np.eye(n) - A
    dM = np.eye(n, dtype=complex)
    for t, Ak in terms:
        e = np.exp(-s * t)
        M = M - e * Ak
        dM = dM + t * e * Ak
    return M, dM


def _backward_error(A: Array, terms: Terms, s: complex, v: CArray) -> float:
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite: reported as inf
        M, _ = _M(A, terms, s)
        scale = abs(s) + np.linalg.norm(A, 2) + sum(
            np.linalg.norm(Ak, 2) * abs(np.exp(-s * t)) for t, Ak in terms
        )
        e = float(np.linalg.norm(M @ v) / (max(scale, 1e-300) * np.linalg.norm(v)))
    return e if math.isfinite(e) else math.inf


def _null_vector(A: Array, terms: Terms, s: complex) -> CArray:
    M, _ = _M(A, terms, s)
    _, _, Vh = np.linalg.svd(M)
    return Vh[-1].conj()


def _newton(
    A: Array, terms: Terms, s: complex, v: CArray, maxit: int = 40
) -> tuple[complex, CArray, bool]:
    """Newton's method on ``[M(s) v; wᴴ v − 1] = 0`` (``w`` the normalised start vector)."""
    n = A.shape[0]
    nv = np.linalg.norm(v)
    if not nv > 0 or not np.all(np.isfinite(v)):
        v = _null_vector(A, terms, s)
        nv = 1.0
    v = v / nv
    w = v.copy()
    real = abs(s.imag) == 0
    scale = max(abs(s), 1.0)
    for _ in range(maxit):
        M, dM = _M(A, terms, s)
        J = np.zeros((n + 1, n + 1), complex)
        J[:n, :n] = M
        J[:n, n] = dM @ v
        J[n, :n] = w.conj()
        F = np.r_[M @ v, w.conj() @ v - 1.0]
        try:
            step = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            return s, v, False
        if not np.all(np.isfinite(step)):
            return s, v, False
        v = v + step[:n]
        ds = complex(step[n])
        s = s + (ds.real if real else ds)
        if abs(ds) <= 1e-12 * max(abs(s), 1e-3 * scale):
            return s, v, True  # quadratic convergence: s is now good to about 1e-15
        if abs(s) > 1e6 * scale:
            return s, v, False
    return s, v, False


def _complete_pairs(w: CArray, pool: CArray) -> CArray:
    """Add the missing conjugate of a complex root at the end of ``w`` (from ``pool``)."""
    if w.size and abs(w[-1].imag) > 1e-9 * abs(w[-1]):
        if not np.any(np.abs(w[:-1] - w[-1].conj()) <= 1e-9 * abs(w[-1])):
            j = int(np.argmin(np.abs(pool - w[-1].conj())))
            w = np.r_[w, pool[j]]
    return w


def _roots_at(A: Array, terms: Terms, N: int, want: int) -> tuple[CArray, Array, bool]:
    """Refined rightmost roots from the collocation with ``N`` nodes.

    The resolved eigenvalues (``|λ| τ_max ≤ 0.7 N``) of the upper half-plane are refined
    from the right until ``want`` roots (conjugates counted) are in hand and the next
    eigenvalue lies left of all of them; a Newton iteration that fails is dropped, one that
    converges elsewhere still gives a true root.
    """
    lam = np.linalg.eigvals(_generator(A, terms, N))
    tau_max = max(t for t, _ in terms)
    keep = (np.abs(lam) * tau_max <= 0.7 * N) & (lam.imag >= -1e-9 * np.abs(lam))
    idx = np.flatnonzero(keep)
    idx = idx[np.lexsort((-lam[idx].imag, -lam[idx].real))]
    found: list[tuple[complex, CArray]] = []
    total = 0
    for i in idx:
        if total >= want and lam[i].real < min(z.real for z, _ in found) - 1e-9 * abs(lam[i]):
            break
        s0 = complex(lam[i])
        if abs(s0.imag) <= 1e-9 * abs(s0):
            s0 = complex(s0.real, 0.0)
        v0 = _null_vector(A, terms, s0)
        if s0.imag == 0:
            v0 = (v0.real if np.linalg.norm(v0.real) >= np.linalg.norm(v0.imag) else v0.imag)
            v0 = v0.astype(complex)
        s, v, ok = _newton(A, terms, s0, v0)
        if not ok or not np.isfinite(s) or -s.real * tau_max > 700.0:
            continue  # failed, or so far left that e^(−sτ) overflows: not a wanted root
        if abs(s.imag) <= 1e-12 * abs(s):
            s = complex(s.real, 0.0)
        if s.imag < 0:
            s, v = s.conjugate(), v.conj()
        if any(abs(s - z) <= 1e-8 * max(abs(z), 1e-300) for z, _ in found):
            continue
        found.append((s, v))
        total += 1 if s.imag == 0 else 2
    full: list[complex] = []
    res: list[float] = []
    for s, v in found:
        e = _backward_error(A, terms, s, v)
        full.append(s)
        res.append(e)
        if s.imag != 0:
            full.append(s.conjugate())
            res.append(e)
    roots = np.array(full, complex)
    resid = np.array(res)
    o = np.lexsort((-roots.imag, -roots.real))
    roots, resid = roots[o], resid[o]
    k = min(want, roots.size)
    if 0 < k < roots.size and roots[k - 1].imag > 0:
        k += 1  # keep the pair whole
    roots, resid = roots[:k], resid[:k]
    return roots, resid, bool(np.all(resid <= 1e-10))
