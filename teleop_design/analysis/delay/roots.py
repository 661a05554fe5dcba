"""Characteristic roots of a delay system: Chebyshev collocation of the solution operator's
generator, every eigenvalue refined by Newton's method on the exact characteristic equation.

``dx/dt = A x(t) + Σ_k A_k x(t − τ_k)`` has the characteristic matrix
``M(s) = s I − A − Σ_k A_k e^(−s τ_k)``; the nodes grow until the argument principle on
``det M`` shows the roots found are all those right of a line left of them (the rightmost
rule), the collocation keeps only the delayed states' history, and the eigensolver is dense
or shift-and-invert Arnoldi with a structured inverse. The method and its stated limit:
``docs/delay.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from ..._args import check_count
from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.closed_loop import ClosedLoop
from ...models.system import System, as_loop

__all__ = [
    "DelayRoots", "characteristic_roots", "delay_spectrum", "MAX_NODES", "MAX_COUNT_PER_STATE",
    "DEFAULT_MAX_NODES", "RT_LIMIT", "DENSE_ROWS",
]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]
Terms = Sequence[tuple[float, Array]]

_NODE_FACTOR = 1.5  # nodes per unit of R(α) τ_max (resolves |s| τ_max ≤ 0.7 N, docs/delay.md)
_NODE_EXTRA = 8
_BAND = 1.0  # eigenvalues with |λ| τ_max ≤ _BAND N seed Newton's method (docs/delay.md)
_MIN_NODES = 10
MAX_NODES = 2000
"""The most collocation nodes ``max_nodes`` may allow (an eigenvalue problem of n·N rows)."""
DEFAULT_MAX_NODES = 800
"""Default ``max_nodes``: the rightmost roots of the paper's teleoperator up to about 3.5 s."""
RT_LIMIT = 2.0e4
"""The stated limit: ``R(0) τ_max`` at most this (3.9 s at the paper's R ≈ 5165 rad/s).

The completeness check follows ``det M(s)`` along a contour of height ``R``, sampled about
every ``1/(2 τ_max)`` rad/s; beyond the limit it would take millions of samples."""
DENSE_ROWS = 400
"""Collocation matrices with more rows than this are solved by shift-and-invert Arnoldi, unless
``m² N ≤ 3000`` (``m`` delayed states, ``N`` nodes; see :func:`_dense`)."""
_COUNT_BUDGET = 1_500_000  # samples of det M on the completeness contour
Rule = Literal["rightmost", "full"]
Solver = Literal["auto", "dense", "arnoldi"]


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
        Whether every root's Newton iteration converged and the set was shown complete
        within ``max_nodes`` (``check``).
    check
        How the set was shown complete: ``"count"`` (the argument principle on ``det M``
        counts exactly the returned roots right of a line left of them), ``"nodes"``
        (doubling the nodes gave the same roots, where the contour is too long), ``"rule"``
        (the full node rule, ``rule="full"``), ``"no delay"`` (no delay, or none that enters
        ``det M``: no delayed entry lies on a cycle of the loop's graph, so the roots are the
        eigenvalues of the undelayed matrix), or ``"unresolved"``.
    """

    roots: CArray
    spectral_abscissa: float
    residuals: Array
    n_nodes: int
    converged: bool
    check: str = "rule"


@with_single_blas_thread
def characteristic_roots(
    A: Array,
    delayed: Terms = (),
    *,
    count: int | None = None,
    max_nodes: int = DEFAULT_MAX_NODES,
    min_nodes: int = _MIN_NODES,
    strict: bool = False,
    rule: Rule = "rightmost",
    solver: Solver = "auto",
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
        Upper bound on the Chebyshev nodes (10 to 2000); beyond it the result says
        ``converged=False``.
    min_nodes
        Lower bound on the nodes (to check the result with more nodes than it asks for).
    strict
        Raise where the delay is beyond the method's stated limit (``R(0) τ_max`` above
        :data:`RT_LIMIT`, ``docs/delay.md``), or where the rightmost roots still need more
        than ``max_nodes`` nodes, instead of returning ``converged=False``.
    rule
        ``"rightmost"`` (default): nodes grown from ``min_nodes`` until the roots found
        are all the roots right of a line left of them (argument principle on the exact
        ``det M(s)``; where a count is short, the next nodes reach the height of the missing
        roots, else they are doubled; where that contour is too long, until two doublings
        give the same roots); ``"full"``: the node rule ``N = ceil(1.5 R(α) τ_max) + 8`` that resolves
        every root of modulus up to the bound ``R(α)`` (``docs/delay.md``).
    solver
        The eigensolver of the collocation matrix: ``"dense"`` (LAPACK), ``"arnoldi"``
        (shift-and-invert Arnoldi, ARPACK, with shifts along the imaginary axis and the
        structured inverse of ``docs/delay.md``), ``"auto"`` (dense up to
        :data:`DENSE_ROWS` rows, or where few states are delayed). The roots do not depend on it: each is refined by
        Newton's method on the exact characteristic matrix.

    Returns
    -------
    DelayRoots
        ``check`` says how completeness was established.

    Raises
    ------
    RequestError
        Matrices of the wrong shape, non-finite entries, or a negative delay; ``count`` not
        an integer from 1 to ``10 n`` (``key="count"``); a bad ``rule`` or ``solver``; with
        ``strict``, a delay beyond the stated limit (``key="channel.T"``).
    """
    A, terms = _check_terms(A, delayed)
    n = A.shape[0]
    want, max_nodes = _check_counts(n, count, max_nodes, min_nodes)
    if rule not in ("rightmost", "full"):
        raise RequestError(f"rule must be 'rightmost' or 'full', got {rule!r}", key="rule")
    if solver not in ("auto", "dense", "arnoldi"):
        raise RequestError(
            f"solver must be 'auto', 'dense' or 'arnoldi', got {solver!r}", key="solver"
        )
    key = (A.shape, A.tobytes(), tuple((t, M.tobytes()) for t, M in terms), want, max_nodes,
           min_nodes, strict, rule, solver)
    hit = _CACHE.get(key)
    if hit is None:
        hit = _characteristic_roots(A, terms, want, max_nodes, min_nodes, strict, rule, solver)
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = hit
    return DelayRoots(hit.roots.copy(), hit.spectral_abscissa, hit.residuals.copy(),
                      hit.n_nodes, hit.converged, hit.check)


_CACHE: dict[tuple[Any, ...], DelayRoots] = {}
_CACHE_SIZE = 32
"""The last results of :func:`characteristic_roots`, keyed by its exact inputs (the bytes of
every matrix): an analysis asks for the same loop's roots several times (its stability, the
margins, a crossing sweep's grid). The computation is deterministic, so a hit is the result
a recomputation gives, bit for bit."""


def _characteristic_roots(
    A: Array, terms: list[tuple[float, Array]], want: int, max_nodes: int, min_nodes: int,
    strict: bool, rule: Rule, solver: Solver,
) -> DelayRoots:
    """:func:`characteristic_roots` on checked arguments."""
    n = A.shape[0]
    A0 = A + sum((M for t, M in terms if t == 0), np.zeros_like(A))
    terms = _on_cycles(A0, [(t, M) for t, M in terms if t > 0 and np.any(M)])
    if n == 0:
        return DelayRoots(np.zeros(0, complex), -math.inf, np.zeros(0), 0, True, "no delay")
    A0, terms, _ = _balance(A0, terms)
    if not terms:
        w = np.linalg.eigvals(A0)
        w = w[np.lexsort((-w.imag, -w.real))][: min(want, n)]
        w = _complete_pairs(w, np.linalg.eigvals(A0))
        res = np.array([_backward_error(A0, [], s, _null_vector(A0, [], s)) for s in w])
        return DelayRoots(w, float(np.max(w.real)), res, 0, True, "no delay")
    tau_max = max(t for t, _ in terms)
    R0 = _radius(A0, terms, 0.0)
    if strict:
        _check_resolvable(R0, tau_max, max_nodes, "the loop has")
    if rule == "full":
        return _full_rule(A0, terms, want, R0, tau_max, min_nodes, max_nodes, solver, strict)
    N = max(min_nodes, _MIN_NODES)
    previous: CArray | None = None
    short = 0
    roots, res, ok, check = np.zeros(0, complex), np.zeros(0), False, "unresolved"
    ceiling = max_nodes  # lowered to the full rule's nodes once a count says roots are missing
    while True:
        roots, res, ok, next_re = _roots_at(A0, terms, N, want, solver)
        grown = 2 * N  # the next nodes, unless a count says how high the missing roots lie
        check = "unresolved"
        # Fewer roots than wanted are accepted only once two doublings found no new one (a
        # nilpotent delay coupling leaves finitely many roots).
        short = short + 1 if previous is not None and _same(previous, roots) else 0
        if roots.size and (roots.size >= want or short >= 2):
            alpha = _count_line(roots, next_re)
            contour = _Contour(A0, terms, alpha, _radius(A0, terms, alpha), _COUNT_BUDGET)
            got = contour.count
            if got is not None:
                if got == int(np.sum(roots.real > alpha)):
                    check = "count"
                    break
                # Every root right of α has |s| ≤ R(α), which the full rule's nodes resolve:
                # beyond them more nodes only repeat the eigensolver's miss (issue 7's hangs).
                ceiling = min(max_nodes, max(N, _nodes(_radius(A0, terms, alpha), tau_max)))
                grown = _nodes_for_missing(contour, got, roots, N, tau_max)
                if got > 2 * want:
                    # α lies far left of the want-th root: more nodes move it right, and
                    # the roots right of the final line may need far fewer than these
                    grown = min(grown, 2 * N)
            elif short >= 1:
                check = "nodes"
                break
        previous = roots
        if N >= ceiling:
            break
        N = min(grown, ceiling)
    converged = ok and check != "unresolved" and roots.size > 0
    if strict and not converged and N >= ceiling:
        raise RequestError(
            f"the rightmost characteristic roots of this exact delay of {tau_max:.4g} s are not "
            f"resolved with the limit of {N} collocation nodes"
            + ("" if N >= max_nodes else " (the argument principle counts roots the eigensolver "
               "does not find)")
            + "; model the delay with a 'pade' channel",
            key="channel.T",
        )
    sa = float(np.max(roots.real)) if roots.size else math.nan
    return DelayRoots(roots, sa, res, N, bool(converged), check)


def _nodes_for_missing(
    contour: _Contour, got: int, roots: CArray, N: int, tau_max: float
) -> int:
    """The nodes to try after ``N`` where ``contour`` counts ``got`` roots right of its line,
    more than ``roots`` holds there.

    Where the count below the top of the seeded band (``|Im s| < _BAND N / τ_max``) is short
    of ``got``, the missing roots lie above it: the height ``ω`` that holds them all is
    bracketed by counts below ``ω`` (bisected on ``log ω`` to 10 %), and the nodes are the
    ones whose band reaches ``1.1 |α + jω|`` (at least ``1.25 N``; the caller caps it at
    ``2 N`` where ``got`` is more than twice the roots wanted). Otherwise (a root missed
    inside the band, or a count that cannot be followed) the nodes are doubled. Either way
    the count decides afterwards whether the roots are complete (``docs/delay.md``).
    """
    lo = _BAND * N / tau_max
    c = contour.below(lo)
    if c is None or c >= got:
        return 2 * N
    hi = contour.H
    while hi > 1.1 * lo:
        mid = math.sqrt(lo * hi)
        c = contour.below(mid)
        if c is None:
            return 2 * N
        if c >= got:
            hi = mid
        else:
            lo = mid
    x = max(abs(contour.alpha), float(np.max(np.abs(roots.real))))
    return max(math.ceil(1.25 * N), math.ceil(1.1 * math.hypot(hi, x) * tau_max / _BAND))


def _full_rule(
    A0: Array, terms: Terms, want: int, R0: float, tau_max: float, min_nodes: int,
    max_nodes: int, solver: str, strict: bool,
) -> DelayRoots:
    """The node rule ``N = ceil(1.5 R(α) τ_max) + 8`` (every root up to ``R(α)`` resolved)."""
    N = min(max(_nodes(R0, tau_max), min_nodes), max_nodes)
    short = 0
    previous = -1
    while True:
        roots, res, ok, _ = _roots_at(A0, terms, N, want, solver)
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
    return DelayRoots(roots, sa, res, N, bool(converged), "rule" if converged else "unresolved")


@with_single_blas_thread
def delay_spectrum(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    count: int | None = None,
    max_nodes: int = DEFAULT_MAX_NODES,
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


def _on_cycles(A0: Array, terms: Terms) -> list[tuple[float, Array]]:
    """The delay terms with only their entries that lie on a cycle of the loop's graph.

    ``det M(s)`` is a sum over permutations, and a permutation's term holds the entry
    ``(i, j)`` only where its cycles pass the edge ``j → i`` of the graph of nonzeros of
    ``A0 + Σ A_k`` (the diagonal ``s`` a loop at every state): an off-diagonal entry whose
    ends lie in different strongly connected components enters no term, so zeroing it leaves
    ``det M(s)`` and every root unchanged exactly. Where no delayed entry is left, the delays
    do not enter the characteristic equation (the delayed signal drives nothing that feeds
    back: in free space, one side's position gain zero) and the roots are the eigenvalues of
    ``A0``.
    """
    if not terms:
        return []
    from scipy.sparse.csgraph import connected_components

    P = A0 != 0
    for _, M in terms:
        P = P | (M != 0)
    _, comp = connected_components(P.astype(np.int8), directed=True, connection="strong")
    same = comp[:, None] == comp[None, :]
    out = [(t, np.where(same, M, 0.0)) for t, M in terms]
    return [(t, M) for t, M in out if np.any(M)]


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
    """Refuse a delay system beyond the method's stated limit ``R(0) τ_max ≤ RT_LIMIT``.

    Every root right of the imaginary axis lies in ``|s| ≤ R``; showing that no root there
    is missed follows ``det M(s)`` up to that height (``docs/delay.md``), about
    ``4 R τ_max`` samples. ``max_nodes`` is kept for the message.

    Raises
    ------
    RequestError
        ``key="channel.T"``: the delay (with the loop's largest rates) is too long.
    """
    if math.isfinite(R * tau_max) and R * tau_max <= RT_LIMIT:
        return
    raise RequestError(
        f"an exact delay of {tau_max:.4g} s is beyond what the characteristic roots can be "
        f"resolved for: {what} rates up to R = {R:.4g} rad/s, and R·τ = {R * tau_max:.4g} is "
        f"beyond the stated limit of {RT_LIMIT:.4g} (here a delay of at most "
        f"{RT_LIMIT / R:.3g} s); model a longer delay with a 'pade' channel",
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


def _blocks(
    A: Array, terms: Terms, N: int
) -> tuple[Array, Array, NDArray[np.intp], Array]:
    """The blocks of the collocation ``G`` on the delayed history (``docs/delay.md``).

    Only the states in the columns ``J`` of some ``A_k`` are ever read delayed, so the
    history kept at the nodes ``θ_1 … θ_N`` is ``x_J`` (``m = |J|`` of the ``n`` states); the
    other states' histories are a decoupled block of ``G`` whose eigenvalues are those of
    ``c D₁[:, 1:]`` alone, no root's. Returns ``T₀`` (``n × n``, on ``x(0)``), ``T``
    (``N × n × m``, on the nodes' ``x_J``), ``J`` and ``D₁ = c D[1:]`` (``c = 2/τ_max``).
    """
    tau_max = max(t for t, _ in terms)
    x, D = _cheb(N)
    J = np.flatnonzero(np.any([M != 0 for _, M in terms], axis=(0, 1)))
    T0 = A.copy()
    T = np.zeros((N, A.shape[0], J.size))
    for t, M in terms:
        ell = _lagrange(x, 1.0 - 2.0 * t / tau_max)
        T0 += ell[0] * M
        T += ell[1:, None, None] * M[None][:, :, J]
    return T0, T, J, (2.0 / tau_max) * D[1:]


def _generator(A: Array, terms: Terms, N: int) -> Array:
    """Chebyshev collocation of the infinitesimal generator, nodes ``θ_j = τ_max (x_j − 1)/2``,
    on ``(x(0), x_J(θ_1), …, x_J(θ_N))`` (:func:`_blocks`), ``n + m N`` rows."""
    T0, T, J, D1 = _blocks(A, terms, N)
    n, m = A.shape[0], J.size
    G = np.zeros((n + m * N, n + m * N))
    G[:n, :n] = T0
    G[:n, n:] = np.hstack(list(T)) if N else 0.0
    G[n:, J] = np.kron(D1[:, :1], np.eye(m)).reshape(m * N, m) if m else 0.0
    G[n:, n:] = np.kron(D1[:, 1:], np.eye(m))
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


def _norms(A: Array, terms: Terms) -> tuple[float, list[float]]:
    """``‖A‖₂`` and every ``‖A_k‖₂`` (the scale of :func:`_backward_error`)."""
    return float(np.linalg.norm(A, 2)), [float(np.linalg.norm(Ak, 2)) for _, Ak in terms]


def _backward_error(
    A: Array, terms: Terms, s: complex, v: CArray,
    norms: tuple[float, list[float]] | None = None,
) -> float:
    """``‖M(s) v‖ / ((|s| + ‖A‖ + Σ‖A_k‖ |e^(−sτ_k)|) ‖v‖)`` (``norms`` from :func:`_norms`)."""
    a, ak = _norms(A, terms) if norms is None else norms
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite: reported as inf
        M, _ = _M(A, terms, s)
        scale = abs(s) + a + sum(nk * abs(np.exp(-s * t)) for (t, _), nk in zip(terms, ak))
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
    tau_max = max((t for t, _ in terms), default=0.0)
    for _ in range(maxit):
        if -s.real * tau_max > 700.0:
            return s, v, False  # so far left that e^(−sτ) overflows: not a wanted root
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


def _roots_at(
    A: Array, terms: Terms, N: int, want: int, solver: str = "auto"
) -> tuple[CArray, Array, bool, float | None]:
    """Refined rightmost roots from the collocation with ``N`` nodes.

    The seeded eigenvalues (``|λ| τ_max ≤ _BAND N``) of the upper half-plane are refined
    from the right until ``want`` roots (conjugates counted) are in hand and the next
    eigenvalue lies left of all of them; a Newton iteration that fails is dropped, one that
    converges elsewhere still gives a true root. Also returns the real part of the first
    resolved eigenvalue left of the roots kept (``None`` if there is none): the count line
    goes between them.
    """
    tau_max = max(t for t, _ in terms)
    n = A.shape[0]
    m = int(np.count_nonzero(np.any([M != 0 for _, M in terms], axis=(0, 1))))
    if solver == "dense" or (solver == "auto" and _dense(n, m, N)):
        lam = np.linalg.eigvals(_generator(A, terms, N))
    else:
        lam = _arnoldi_eigs(A, terms, N, want)
    keep = (np.abs(lam) * tau_max <= _BAND * N) & (lam.imag >= -1e-9 * np.abs(lam))
    idx = np.flatnonzero(keep)
    idx = idx[np.lexsort((-lam[idx].imag, -lam[idx].real))]
    found: list[tuple[complex, CArray]] = []
    total = 0
    next_re: float | None = None
    for i in idx:
        if total >= want and lam[i].real < min(z.real for z, _ in found) - 1e-9 * abs(lam[i]):
            next_re = float(lam[i].real)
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
    norms = _norms(A, terms)
    for s, v in found:
        e = _backward_error(A, terms, s, v, norms)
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
    if 0 < k < roots.size:
        # a root refined from further left than the ones kept: the line goes right of it
        cut = float(roots[k].real)
        next_re = cut if next_re is None else max(next_re, cut)
    roots, resid = roots[:k], resid[:k]
    return roots, resid, bool(np.all(resid <= 1e-10)), next_re


def _dense(n: int, m: int, N: int) -> bool:
    """Whether the dense eigensolver is the cheaper for ``n + m N`` rows (``solver="auto"``).

    The dense solve costs about ``(n + m N)³``; the Arnoldi sweep of the band about ``m N²``
    (shifts in proportion to the ``m N`` eigenvalues of the band, each an ``N × N`` LU and
    solves). On the paper's teleoperator at 1 s (``n = 10``, ``m`` = 2, 5, 10 delayed
    states, 410 to 1210 rows) the two cross near ``m² N = 3000``; up to :data:`DENSE_ROWS`
    rows the dense one was never slower.
    """
    return n + m * N <= DENSE_ROWS or m * m * N <= 3000


def _same(a: CArray, b: CArray) -> bool:
    """The same roots, each to 1e-10 relative (both Newton-refined to about 1e-15)."""
    if a.size != b.size:
        return False
    return all(np.min(np.abs(b - z)) <= 1e-10 * max(abs(z), 1.0) for z in a)


def _count_line(roots: CArray, next_re: float | None) -> float:
    """The line ``Re s = α`` of the completeness count: halfway between the leftmost root
    kept and the next eigenvalue left of it (or a little left where there is none)."""
    lo = float(np.min(roots.real))
    gap = 1e-3 * max(1.0, float(np.max(np.abs(roots))))
    if next_re is None or not next_re < lo:
        return lo - gap
    return 0.5 * (lo + max(next_re, lo - 10 * gap))


def _det_phase(A: Array, terms: Terms, s: CArray) -> CArray:
    """``det M(s) / |det M(s)|`` at every point of ``s`` (in chunks)."""
    n = A.shape[0]
    out = np.empty(s.size, complex)
    d = np.arange(n)
    nz = [(t, np.nonzero(Ak), Ak[np.nonzero(Ak)]) for t, Ak in terms]
    for a in range(0, s.size, 20000):
        z = s[a:a + 20000]
        # built in place: −A, then s on the diagonal and −e^(−sτ) A_k on A_k's nonzeros only
        M = np.empty((z.size, n, n), complex)
        M[:] = -A
        M[:, d, d] += z[:, None]
        for t, (i, j), v in nz:
            M[:, i, j] -= np.exp(-z * t)[:, None] * v[None, :]
        out[a:a + 20000] = np.linalg.slogdet(M)[0]
    return out


def _count_right(
    A: Array, terms: Terms, alpha: float, R: float, budget: int = _COUNT_BUDGET
) -> int | None:
    """Roots of ``det M`` with ``Re s > α`` (the argument principle), or ``None`` where the
    contour would take more than ``budget`` samples or cannot be followed (see
    :class:`_Contour`)."""
    return _Contour(A, terms, alpha, R, budget).count


class _Contour:
    """The argument principle on ``det M`` right of ``Re s = α``: :attr:`count` roots.

    Every such root lies in ``|s| ≤ R``; the contour is the rectangle
    ``[α, R'] × [−R', R']`` (``R' = 1.02 R + 1``), and since ``det M(s̄)`` is the conjugate of
    ``det M(s)`` the half from ``R'`` up, across and down to ``α`` turns by ``π`` per root.
    Each side is sampled about every ``1/(2 τ_max)`` rad/s, and halved wherever the phase
    turns by more than 0.5 rad between two samples (``docs/delay.md``). :attr:`count` is
    ``None`` where the contour would take more than ``budget`` samples or cannot be
    followed. :meth:`below` counts the roots of the same half-plane with ``|Im s| < ω``,
    reusing the refined samples of the two vertical sides.
    """

    def __init__(self, A: Array, terms: Terms, alpha: float, R: float, budget: int) -> None:
        self.A, self.terms, self.alpha, self.budget = A, terms, alpha, budget
        tau_max = max(t for t, _ in terms)
        self.H = H = 1.02 * R + 1.0
        self.right = right = max(H, alpha + 1.0)
        self.count: int | None = None
        self.s = np.zeros(0, complex)
        self.f = np.zeros(0, complex)
        if not (math.isfinite(H) and math.isfinite(alpha)):
            return
        h = 0.5 / tau_max
        # (start, end, samples) of each side in order. Only the left side meets e^(−sτ)
        # turning at full speed near the roots; on the others |e^(−sτ)| decays or is constant
        # and |s| > R, so a coarse start is refined where needed.
        sides = [
            (complex(right, 0.0), complex(right, H), 256),
            (complex(right, H), complex(alpha, H), 256),
            (complex(alpha, H), complex(alpha, 0.0), max(256, math.ceil(H / h))),
        ]
        if sum(m for _, _, m in sides) >= budget:
            return
        s = np.r_[_path(sides), complex(alpha, 0.0)]
        self.count, self.s, self.f = _winding(A, terms, s, _det_phase(A, terms, s), budget)

    def below(self, omega: float) -> int | None:
        """Roots with ``Re s > α`` and ``|Im s| < ω`` (``0 < ω < R'``), or ``None``."""
        if self.count is None or not 0.0 < omega < self.H:
            return None
        s, f, a, r = self.s, self.f, self.alpha, self.right
        up = (s.real == r) & (s.imag < omega)  # the right side, upwards
        down = (s.real == a) & (s.imag < omega)  # the left side, downwards
        top = np.r_[_path([(complex(r, omega), complex(a, omega), 256)]), complex(a, omega)]
        path = np.r_[s[up], top, s[down]]
        phase = np.r_[f[up], _det_phase(self.A, self.terms, top), f[down]]
        return _winding(self.A, self.terms, path, phase, self.budget)[0]


def _path(sides: Sequence[tuple[complex, complex, int]]) -> CArray:
    """Samples of a polyline: each side from its start (included) to its end (excluded)."""
    return np.concatenate([np.linspace(0.0, 1.0, m + 1)[:-1] * (b - a) + a for a, b, m in sides])


def _winding(
    A: Array, terms: Terms, s: CArray, f: CArray, budget: int
) -> tuple[int | None, CArray, CArray]:
    """Half-turns of ``det M`` along the polyline through ``s`` (``f`` its phase there), every
    step halved until the phase turns by at most 0.5 rad; ``None`` where it cannot be
    followed within ``budget`` samples. Also the refined samples and phases."""
    for _ in range(40):
        if not np.all(np.isfinite(f)) or np.any(f == 0):
            return None, s, f
        step = np.angle(f[1:] / f[:-1])
        bad = np.flatnonzero(np.abs(step) > 0.5)
        if bad.size == 0:
            return int(round(float(np.sum(step)) / math.pi)), s, f
        if s.size + bad.size > budget:
            return None, s, f
        mid = 0.5 * (s[bad] + s[bad + 1])
        fm = _det_phase(A, terms, mid)
        s = np.insert(s, bad + 1, mid)
        f = np.insert(f, bad + 1, fm)
    return None, s, f


def _arnoldi_eigs(A: Array, terms: Terms, N: int, want: int) -> CArray:
    """Eigenvalues of the collocation matrix near the imaginary axis in the seeded band
    ``|λ| ≤ _BAND N / τ_max``, by shift-and-invert Arnoldi (ARPACK) at shifts ``σ = jω``.

    ``(G − σ I)⁻¹`` is applied with one ``N × N`` scalar LU and one ``n × n`` solve per shift:
    the last ``N`` block rows of ``G − σ I`` are ``(D₁ − σ) ⊗ I_m`` on the history ``x_J``
    (:func:`_blocks`, ``docs/delay.md``). Each shift finds the ``k`` eigenvalues nearest it,
    so every eigenvalue within the ``k``-th one's distance; the next shift is placed that far
    up.
    """
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

    n = A.shape[0]
    tau_max = max(t for t, _ in terms)
    T0, T, J, D1 = _blocks(A, terms, N)
    m = J.size
    size = n + m * N
    band = _BAND * N / tau_max
    k = min(max(2 * want + 8, 24), size - 2)

    def matvec(v: CArray) -> CArray:
        X = v[n:].reshape(N, m)
        out = np.empty(size, complex)
        out[:n] = T0 @ v[:n] + np.einsum("jab,jb->a", T, X)
        out[n:] = (D1[:, :1] * v[J][None, :] + D1[:, 1:] @ X).ravel()
        return out

    found: list[CArray] = []
    omega = 0.0
    v0 = np.ones(size, complex) / math.sqrt(size)
    while omega <= band:
        sigma = complex(0.0, omega)
        E = D1[:, 1:] - sigma * np.eye(N)
        lu = sla.lu_factor(E)
        g = sla.lu_solve(lu, D1[:, 0])
        K = T0 - sigma * np.eye(n)
        K[:, J] -= np.einsum("j,jab->ab", g, T)
        Klu = sla.lu_factor(K)

        def solve(y: CArray, lu=lu, g=g, Klu=Klu) -> CArray:
            Z = sla.lu_solve(lu, y[n:].reshape(N, m), check_finite=False)
            x0 = sla.lu_solve(Klu, y[:n] - np.einsum("jab,jb->a", T, Z), check_finite=False)
            out = np.empty(size, complex)
            out[:n] = x0
            out[n:] = (Z - g[:, None] * x0[J][None, :]).ravel()
            return out

        Gop = LinearOperator((size, size), matvec=matvec, dtype=complex)
        Sop = LinearOperator((size, size), matvec=solve, dtype=complex)
        try:
            lam = eigs(Gop, k=k, sigma=sigma, OPinv=Sop, which="LM", v0=v0,
                       return_eigenvectors=False, tol=1e-8, maxiter=2000)
        except ArpackNoConvergence as e:
            lam = e.eigenvalues
        lam = np.asarray(lam, complex)
        found.append(lam)
        r = float(np.max(np.abs(lam - sigma))) if lam.size else 0.0
        omega += max(r, 1e-3 * band, 1e-12)
    return np.concatenate(found) if found else np.zeros(0, complex)
