"""Exact delays: characteristic roots, crossings along a gain, and delay margins.

A loop with a pure-delay channel is the retarded delay-differential system::

    dx/dt = A x(t) + Σ_k A_k x(t − τ_k)

(:meth:`~teleop_design.models.ClosedLoop.realize` gives it in this form), with the
characteristic matrix ``M(s) = s I − A − Σ_k A_k e^(−s τ_k)``. Its characteristic roots are
the zeros of ``det M(s)``: infinitely many, finitely many right of any vertical line.

Roots
    The infinitesimal generator of the solution semigroup is discretized by Chebyshev
    collocation on ``[−τ_max, 0]`` (Breda, Maset and Vermiglio, SIAM J. Sci. Comput. 27,
    2005); its eigenvalues approximate the rightmost roots, and each is refined by Newton's
    method on ``M(s) v = 0, wᴴ v = 1`` (the exact characteristic equation). Every root ``s``
    with ``Re s ≥ α`` lies in the disk ``|s| ≤ R(α) = ρ(|A| + Σ_k |A_k| e^(−α τ_k))`` (ρ the
    Perron root of the entrywise absolute values), and a collocation with ``N`` nodes resolves
    the roots with ``|s| τ_max ≤ 0.7 N`` to better than 1e-3 relative (measured on the
    Lambert-W roots of ``dx/dt = −a x(t − T)``), so the number of nodes is chosen as
    ``N = ceil(1.5 R(α) τ_max) + 8`` for ``α`` the real part of the leftmost wanted root:
    every root right of it is then seen and refined.

Delay margin
    For one delay ``dx/dt = A x + A_d x(t − τ)``, a root ``s = jω`` needs ``jω`` to be an
    eigenvalue of ``A + z A_d`` and ``−jω`` one of ``A + z⁻¹ A_d`` with ``z = e^(−jωτ)`` on
    the unit circle, so ``det(z (A ⊕ A) + z² (A_d ⊗ I) + I ⊗ A_d) = 0``: a quadratic eigenvalue
    problem of size ``n²`` (Chen, Gu and Nett, Automatica 31, 1995), linearised and solved
    by QZ. Its unit-modulus eigenvalues give every crossing frequency and the delays
    ``τ = (θ + 2πm)/ω`` at which roots are on the axis, each refined by Newton's method.
    Where a delay is added to some delayed terms and others stay (channels of different
    delay, or one direction only), the crossings are the frequencies where an eigenvalue of
    the low-rank loop ``V(jω) M₀(jω)⁻¹ U`` has modulus one; these are bracketed on an
    adaptive frequency grid over ``[0, ρ(|A| + Σ|A_k|)]`` (no root can lie on the axis
    beyond that bound) and refined by Newton's method.

Crossings along a gain
    A gain ``k`` enters ``A`` and every ``A_k`` affinely, ``M(s, k) = M₀(s) − k U C(s)``
    with ``U`` of rank ``r`` (1 for a single gain, 2 for a tied pair), so a root ``jω`` at a
    real ``k`` needs ``1/k`` to be a real eigenvalue of ``C(jω) M₀(jω)⁻¹ U``. Over a finite
    gain range ``|k| ≤ K`` no crossing lies beyond ``ω = ρ(|A₀| + Σ|A_k,0| + K (|A₁| +
    Σ|A_k,1|))``; below it the zeros are bracketed on an adaptive grid and refined. (With a
    delay there are infinitely many crossings as ``|k| → ∞``, so the range must be finite.)

All frequencies are rad/s, delays s. Every matrix is balanced by one diagonal similarity
first (the model's states span 1 to 5000 rad/s), which leaves ``det M(s)`` unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray
from scipy.optimize import brentq

from .._args import check_count
from .._threads import with_single_blas_thread
from ..errors import RequestError
from ..models.closed_loop import ClosedLoop
from ..models.system import GAIN_UNITS, Effector, System, Teleoperator
from ..params import PARAM_INFO
from .crossings import Crossing, StabilityLimits
from .locus import sort_branches

__all__ = [
    "DelayRoots", "characteristic_roots", "delay_spectrum",
    "DelayCrossing", "delay_crossings",
    "DelayMargin", "matrix_delay_margin", "delay_margin",
    "delay_limits", "DelayLocus", "delay_locus",
]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]
Terms = Sequence[tuple[float, Array]]
Directions = Literal["both", "to_slave", "to_master"]
DIRECTIONS: tuple[str, ...] = ("both", "to_slave", "to_master")
MarginMethod = Literal["kronecker", "sweep", "spectrum"]

_NODE_FACTOR = 1.5  # nodes per unit of R(α) τ_max (resolves |s| τ_max ≤ 0.7 N, see above)
_NODE_EXTRA = 8
_MIN_NODES = 10
MAX_NODES = 2000
"""The most collocation nodes ``max_nodes`` may allow (an eigenvalue problem of n·N rows)."""
_KRONECKER_MAX = 16  # states; the unit-circle problem has size 2n², beyond this the sweep is faster


# ============================================================================ roots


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
    loop: ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    count: int | None = None,
    max_nodes: int = 200,
) -> DelayRoots:
    """Rightmost characteristic roots of a closed loop with its exact delays.

    Parameters
    ----------
    loop
        The closed loop (``Teleoperator(...).closed_loop(gains)``).
    gains
        Gain values (default: the loop's nominal gains).
    count, max_nodes
        See :func:`characteristic_roots`; ``count`` defaults to the model order.

    Raises
    ------
    RequestError
        A bad ``count`` (``key="count"``), or a delay too long for the loop's rates to
        resolve with ``max_nodes`` nodes (``key="channel.T"``; see
        :func:`characteristic_roots`, ``strict``).
    """
    if not isinstance(loop, ClosedLoop):
        raise RequestError(
            f"delay_spectrum needs a ClosedLoop (system.closed_loop(gains)), got "
            f"{type(loop).__name__}",
            key="loop",
        )
    r = loop.realize(gains)
    return characteristic_roots(r.A, r.delayed, count=count, max_nodes=max_nodes, strict=True)


# ============================================================================ one delay


@dataclass(frozen=True)
class DelayCrossing:
    """Roots on the imaginary axis of ``dx/dt = A x + A_d x(t − τ)`` as ``τ`` varies.

    A pair ``±jω`` is a root at ``τ = tau + m · period`` for every integer ``m ≥ 0``.

    Attributes
    ----------
    omega
        Crossing frequency, rad/s (``> 0``).
    tau
        Smallest delay (s, ``≥ 0``) with the root ``jω``.
    period
        ``2π/ω``, s.
    direction
        ``"unstable"`` when the pair moves into the right half-plane as ``τ`` increases
        (the same for every ``m``), ``"stable"`` when it leaves it.
    """

    omega: float
    tau: float
    period: float
    direction: Literal["unstable", "stable"]


@with_single_blas_thread
def delay_crossings(A: Array, A_d: Array) -> tuple[DelayCrossing, ...]:
    """Every imaginary-axis crossing of ``dx/dt = A x + A_d x(t − τ)``, ``τ ≥ 0``.

    The unit-circle eigenvalues of the quadratic eigenvalue problem of the module docstring
    give the candidates; each is refined by Newton's method on ``(ω, τ)``. A root at ``s = 0``
    (``A + A_d`` singular) is there for every delay and is not a crossing.

    Raises
    ------
    RequestError
        Matrices of the wrong shape or with non-finite entries.
    """
    A, terms = _check_terms(A, [(0.0, A_d)])
    A_d = terms[0][1]
    A, terms, _ = _balance(A, [(1.0, A_d)])
    A_d = terms[0][1]
    return tuple(_kronecker_crossings(A, A_d))


# ============================================================================ margin


@dataclass(frozen=True)
class DelayMargin:
    """The smallest extra pure delay that destabilizes.

    Attributes
    ----------
    margin
        Extra delay, s: ``0.0`` if unstable without it, ``None`` if no delay destabilizes.
    omega
        Frequency of the roots on the imaginary axis at the margin, rad/s (``None`` with
        the margin ``0.0`` or ``None``).
    total_delay
        The largest exact delay of the delayed channels at the margin (their own delay
        plus the margin), s.
    method
        ``"kronecker"`` (one delay, the unit-circle eigenvalue problem), ``"sweep"``
        (several delays, bracketed on a frequency grid) or ``"spectrum"`` (unstable at zero
        extra delay, seen from the rightmost roots).
    """

    margin: float | None
    omega: float | None
    total_delay: float | None
    method: MarginMethod


@with_single_blas_thread
def matrix_delay_margin(
    A: Array,
    shifted: Terms,
    fixed: Terms = (),
    *,
    method: Literal["auto", "kronecker", "sweep"] = "auto",
) -> DelayMargin:
    """Smallest ``Δ ≥ 0`` making ``dx/dt = A x + Σ_j B_j x(t − σ_j) + Σ_i A_i x(t − τ_i − Δ)``
    unstable.

    For ``dx/dt = A x + A_d x(t − τ)`` pass ``shifted=[(0.0, A_d)]``: the margin is the
    delay margin ``τ*``.

    Parameters
    ----------
    A
        Undelayed matrix, 1/s.
    shifted
        ``(τ_i, A_i)``: the terms the extra delay ``Δ`` is added to (``τ_i`` their present
        delay, s).
    fixed
        ``(σ_j, B_j)``: delayed terms that keep their delay.
    method
        ``"kronecker"`` needs a single shifted delay and no fixed delay; ``"sweep"`` works
        always; ``"auto"`` takes the first where it applies and the model has at most 16
        states (the eigenvalue problem has size ``2n²``).

    Returns
    -------
    DelayMargin
        ``margin=0.0`` if unstable at ``Δ = 0``; ``None`` if no ``Δ`` destabilizes (also
        where every shifted term is zero).

    Raises
    ------
    RequestError
        Bad matrices, or ``"kronecker"`` where it does not apply.
    """
    if method not in ("auto", "kronecker", "sweep"):
        raise RequestError(f"method must be 'auto', 'kronecker' or 'sweep', got {method!r}")
    A, sh = _check_terms(A, shifted)
    _, fx = _check_terms(A, fixed)
    base = max([t for t, _ in sh] + [0.0])
    sh = [(t, M) for t, M in sh if np.any(M)]
    fx_pos = [(t, M) for t, M in fx if t > 0 and np.any(M)]
    A = A + sum((M for t, M in fx if t == 0), np.zeros_like(A))
    single = len({t for t, _ in sh}) == 1 and not fx_pos
    if method == "kronecker" and not single:
        raise RequestError(
            "the 'kronecker' method needs one shifted delay and no fixed delayed term"
        )
    roots = characteristic_roots(A, sh + fx_pos, count=1, strict=True)
    if not roots.spectral_abscissa < 0:
        return DelayMargin(0.0, None, base, "spectrum")
    if not sh:  # nothing the extra delay acts on
        return DelayMargin(None, None, None, "spectrum")
    A_b, terms_b, _ = _balance(A, sh + fx_pos)
    sh_b, fx_b = terms_b[: len(sh)], terms_b[len(sh):]
    if single and (method == "kronecker" or (method == "auto" and A.shape[0] <= _KRONECKER_MAX)):
        A_d = sum((M for _, M in sh_b), np.zeros_like(A_b))
        best: tuple[float, float] | None = None
        for c in _kronecker_crossings(A_b, A_d):
            m = max(0, math.ceil((base - c.tau) / c.period - 1e-12))
            tau = c.tau + m * c.period
            if tau <= base:  # on the axis at the present delay: not stable after all
                tau += c.period
            if best is None or tau < best[0]:
                best = (tau, c.omega)
        if best is None:
            return DelayMargin(None, None, None, "kronecker")
        return DelayMargin(best[0] - base, best[1], best[0], "kronecker")
    found = _sweep_margin(A_b, sh_b, fx_b)
    if found is None:
        return DelayMargin(None, None, None, "sweep")
    delta, omega = found
    return DelayMargin(delta, omega, base + delta, "sweep")


@with_single_blas_thread
def delay_margin(
    system: System,
    gains: Mapping[str, float],
    *,
    directions: Directions = "both",
    method: Literal["auto", "kronecker", "sweep"] = "auto",
) -> DelayMargin:
    """Smallest extra pure delay, in series with the channels, that destabilizes.

    The extra delay enters through :attr:`Channel.extra_delay` of the chosen channels
    (both, or the one to the slave or to the master), on top of whatever each channel
    already is (none, lag, Padé, or a pure delay).

    Parameters
    ----------
    system
        A :class:`Teleoperator`.
    gains
        Gain values (missing gains are 0).
    directions
        ``"both"`` (the same extra delay each way), ``"to_slave"`` or ``"to_master"``.
    method
        See :func:`matrix_delay_margin`.

    Raises
    ------
    RequestError
        An effector (it has no channel), or an unknown direction.
    """
    if isinstance(system, Effector):
        raise RequestError(
            "an effector has no channel, so it has no delay margin; "
            "use a Teleoperator (the margin is the extra delay between master and slave)",
            key="system",
        )
    if not isinstance(system, Teleoperator):
        raise RequestError(f"delay_margin needs a Teleoperator, got {type(system).__name__}",
                           key="system")
    if not isinstance(directions, str) or directions not in DIRECTIONS:
        raise RequestError(
            f"directions must be one of {', '.join(DIRECTIONS)}, got {directions!r}",
            key="directions",
        )
    chosen = ("to_slave", "to_master") if directions == "both" else (directions,)
    existing = max(system.to_slave.delay, system.to_master.delay)
    probe = 1.0 + 2.0 * existing  # any value above every present delay separates the terms
    changes = {
        name: replace(getattr(system, name), extra_delay=getattr(system, name).extra_delay + probe)
        for name in chosen
    }
    r = replace(system, **changes).closed_loop(gains).realize()
    bases = [getattr(system, name).delay for name in chosen]
    shifted: list[tuple[float, Array]] = []
    fixed: list[tuple[float, Array]] = []
    for tau, M in r.delayed:
        if tau >= probe:
            base = min(bases, key=lambda b: abs(tau - probe - b))
            shifted.append((base, M))
        else:
            fixed.append((tau, M))
    return matrix_delay_margin(r.A, shifted, fixed, method=method)


# ============================================================================ along a gain


@dataclass(frozen=True)
class DelayLocus:
    """Rightmost characteristic roots of the delay system along a gain.

    Attributes
    ----------
    vary, unit
        The varied gain(s) and unit.
    gains
        Values of the gain, increasing, shape ``(K,)``.
    roots
        Rightmost roots (rad/s), shape ``(K, count)``; column ``j`` is one branch.
    limits
        The exact crossings and stable intervals in the range.
    """

    vary: str
    unit: str
    gains: Array
    roots: CArray
    limits: StabilityLimits


@with_single_blas_thread
def delay_limits(
    loop: ClosedLoop, vary: str | Sequence[str], low: float, high: float
) -> StabilityLimits:
    """Exact crossings of the delay system along a gain in ``[low, high]``, and the stable
    intervals between them.

    Parameters
    ----------
    loop
        The closed loop with its exact delays (and nominal values of the other gains).
    vary
        A gain of the loop (``"master.Kp"``), or several tied to one value.
    low, high
        A finite range of the gain.

    Raises
    ------
    RequestError
        An unknown gain, an empty or unbounded range, or a gain that changes the loop's
        algebraic part (the second-order effector's force gain).
    """
    names = _names(loop, vary)
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise RequestError(
            f"the range must be finite with low < high, got [{low}, {high}] "
            "(with an exact delay the crossings go on without bound as the gain grows)"
        )
    A0, A1, terms0, terms1 = _standard_affine(loop, names)
    for k in (low, high):
        _check_at(A0, A1, terms0, terms1, k, f"at {'+'.join(names)} = {k:.4g} the loop has")
    found = _gain_crossings(A0, A1, terms0, terms1, low, high)
    bounds = sorted({low, high, *(c.gain for c in found)})
    intervals: list[tuple[float, float]] = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        k = 0.5 * (a + b)
        sa = characteristic_roots(
            A0 + k * A1, [(t, M0 + k * M1) for (t, M0), (_, M1) in zip(terms0, terms1)], count=1
        ).spectral_abscissa
        if sa < 0:
            if intervals and intervals[-1][1] == a:
                intervals[-1] = (intervals[-1][0], b)
            else:
                intervals.append((a, b))
    label = names[0] if len(names) == 1 else "+".join(names)
    base = names[0].rpartition(".")[2]
    unit = GAIN_UNITS.get(base) or PARAM_INFO.get(base, ("",))[0]
    return StabilityLimits(label, unit, float(low), float(high), tuple(found), tuple(intervals))


def _check_at(A0: Array, A1: Array, terms0: Terms, terms1: Terms, k: float, what: str) -> None:
    tau_max = max([t for t, _ in terms0] + [0.0])
    if tau_max > 0:
        Ak, tk, _ = _balance(A0 + k * A1, [(t, M0 + k * M1) for (t, M0), (_, M1)
                                           in zip(terms0, terms1)])
        _check_resolvable(_radius(Ak, tk, 0.0), tau_max, 200, what)


def resolvable_top(loop: ClosedLoop, vary: str | Sequence[str], low: float, high: float) -> float | None:
    """The largest ``k ≤ high`` (halving from ``high``) at which the delay system along ``vary``
    is within the stated limit of the collocation (``R(0) τ_max ≤ 128``, see
    :func:`characteristic_roots`), or ``None`` if none above ``low`` is.

    A search range of :func:`delay_limits` (a gain margin, the contact range's ``Ke``) is cut
    to it, and the result says how far it searched.
    """
    names = _names(loop, vary)
    A0, A1, terms0, terms1 = _standard_affine(loop, names)
    k = float(high)
    for _ in range(80):
        if k <= low:
            return None
        try:
            _check_at(A0, A1, terms0, terms1, k, "")
            return k
        except RequestError:
            k = 0.5 * k if low >= 0 else low + 0.5 * (k - low)
    return None


@with_single_blas_thread
def delay_locus(
    loop: ClosedLoop,
    vary: str | Sequence[str],
    low: float,
    high: float,
    *,
    gains: Array | None = None,
    points: int = 60,
    count: int = 6,
) -> DelayLocus:
    """Rightmost roots of the delay system along a gain, with its exact crossings.

    Parameters
    ----------
    loop, vary, low, high
        As :func:`delay_limits`.
    gains
        Explicit gain values (default: ``points`` values spread over the range, with the
        crossings added).
    points
        Number of default values.
    count
        Rightmost roots kept at each value.
    """
    limits = delay_limits(loop, vary, low, high)
    names = _names(loop, vary)
    A0, A1, terms0, terms1 = _standard_affine(loop, names)
    if gains is None:
        if low > 0 and high / low > 20:
            ks = np.geomspace(low, high, points)
        else:
            ks = np.linspace(low, high, points)
        ks = np.unique(np.r_[ks, [c.gain for c in limits.crossings]])
    else:
        ks = np.sort(np.asarray(gains, dtype=float))
        if ks.ndim != 1 or ks.size == 0 or not np.all(np.isfinite(ks)):
            raise RequestError("explicit gains must be a non-empty 1-D array of finite numbers")
    rows = []
    for k in ks:
        r = characteristic_roots(
            A0 + k * A1, [(t, M0 + k * M1) for (t, M0), (_, M1) in zip(terms0, terms1)],
            count=count,
        )
        rows.append(r.roots[:count])
    width = min(len(r) for r in rows)
    roots = sort_branches(np.array([r[:width] for r in rows]))
    return DelayLocus(limits.vary, limits.unit, ks, roots, limits)


# ============================================================================ internals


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


# ---------------------------------------------------------------------------- one delay


def _kronecker_crossings(A: Array, A_d: Array) -> list[DelayCrossing]:
    n = A.shape[0]
    sc = max(np.linalg.norm(A, 2), np.linalg.norm(A_d, 2), 1e-300)
    As, Ads = A / sc, A_d / sc
    eye = np.eye(n)
    Q2 = np.kron(Ads, eye)
    Q1 = np.kron(As, eye) + np.kron(eye, As)
    Q0 = np.kron(eye, Ads)
    m = n * n
    L0 = np.block([[Q1, Q0], [-np.eye(m), np.zeros((m, m))]])
    L1 = sla.block_diag(Q2, np.eye(m))
    z = sla.eigvals(-L0, L1)
    z = z[np.isfinite(z)]
    z = z[np.abs(np.abs(z) - 1.0) <= 1e-4]
    out: list[DelayCrossing] = []
    for zc in z:
        zc = zc / abs(zc)
        lam = np.linalg.eigvals(A + zc * A_d)
        for L in lam:
            if abs(L.imag) <= 1e-9 * sc or abs(L.real) > 1e-4 * abs(L):
                continue
            zz, w = (zc, L.imag) if L.imag > 0 else (np.conj(zc), -L.imag)
            theta = (-np.angle(zz)) % (2 * np.pi)
            refined = _refine_crossing(A, [], [(0.0, A_d)], float(w), float(theta / w))
            if refined is None:
                continue  # no root of the delay system there: a spurious eigenvalue
            w_r, tau_r, direction = refined
            period = 2 * np.pi / w_r
            tau_r = tau_r % period
            if any(
                abs(w_r - c.omega) <= 1e-9 * w_r
                and min(abs(tau_r - c.tau), period - abs(tau_r - c.tau)) <= 1e-9 * period
                for c in out
            ):
                continue
            out.append(DelayCrossing(w_r, tau_r, period, direction))
    out.sort(key=lambda c: c.omega)
    return out


def _refine_crossing(
    A: Array, fixed: Terms, shifted: Terms, omega: float, delta: float
) -> tuple[float, float, Literal["unstable", "stable"]] | None:
    """Newton on ``Re s(Δ) = 0``, ``s(Δ)`` the root near ``jω`` of the system with the
    shifted delays ``τ_i + Δ``: returns ``(ω, Δ, direction)``, or ``None`` where no root of
    the delay system stays near ``jω``.

    ``ds/dΔ = −wᴴ (∂M/∂Δ) v / (wᴴ M'(s) v)`` with ``v``, ``w`` the right and left null
    vectors; its real part's sign is the crossing direction.
    """
    s = complex(0.0, omega)
    v: CArray | None = None
    best: tuple[float, float, float, float] | None = None  # (|Re s|/|s|, ω, Δ, Re ds/dΔ)
    for _ in range(30):
        terms = list(fixed) + [(t + delta, M) for t, M in shifted]
        if v is None:
            v = _null_vector(A, terms, s)
        s, v, ok = _newton(A, terms, s, v)
        if not ok or abs(s.imag - omega) > 1e-2 * omega or abs(s.imag) < 1e-12 * abs(s):
            break
        M, dM = _M(A, terms, s)
        U, _, Vh = np.linalg.svd(M)
        w, vr = U[:, -1], Vh[-1].conj()
        dMd = sum((s * np.exp(-s * (t + delta)) * Mi for t, Mi in shifted), np.zeros_like(M))
        den = w.conj() @ dM @ vr
        dsd = -(w.conj() @ dMd @ vr) / den if den != 0 else 0.0
        rel = abs(s.real) / abs(s)
        if best is None or rel < best[0]:
            best = (rel, abs(s.imag), delta, float(np.real(dsd)))
        if rel <= 1e-13 or np.real(dsd) == 0:
            break
        delta -= s.real / np.real(dsd)
    if best is None or best[0] > 1e-9 or best[3] == 0:
        return None
    return best[1], best[2], "unstable" if best[3] > 0 else "stable"


# ---------------------------------------------------------------------------- sweeps


def _low_rank(mats: Sequence[Array]) -> tuple[Array, list[Array]]:
    """``U`` (``n × r``) and ``C_i`` (``r × n``) with ``mats[i] = U C_i``."""
    S = np.hstack(list(mats))
    Uf, sv, Vt = np.linalg.svd(S, full_matrices=False)
    r = int(np.sum(sv > 1e-12 * sv[0])) if sv.size and sv[0] > 0 else 0
    U = Uf[:, :r] * sv[:r]
    n = mats[0].shape[1]
    return U, [Vt[:r, i * n : (i + 1) * n] for i in range(len(mats))]


def _loop_eigs(
    A: Array, fixed: Terms, U: Array, Cs: Sequence[tuple[float, Array]], omegas: Array
) -> CArray:
    """Eigenvalues of ``C(jω) (jωI − A − Σ B_j e^(−jωσ_j))⁻¹ U`` at each ω, shape ``(K, r)``.

    Rows where the matrix is singular (a root of the remaining system on the axis) are NaN.
    """
    n = A.shape[0]
    s = 1j * np.asarray(omegas, dtype=float)
    M = s[:, None, None] * np.eye(n)[None] - A[None]
    for t, B in fixed:
        M = M - np.exp(-s * t)[:, None, None] * B[None]
    rhs = np.broadcast_to(U.astype(complex), (s.size,) + U.shape)
    try:
        X = np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        X = np.full((s.size,) + U.shape, np.nan, complex)
        for i in range(s.size):
            try:
                X[i] = np.linalg.solve(M[i], rhs[i])
            except np.linalg.LinAlgError:
                pass
    r = U.shape[1]
    C = np.zeros((s.size, r, n), complex)
    for t, Ci in Cs:
        C += np.exp(-s * t)[:, None, None] * Ci[None]
    H = C @ X
    if r == 1:
        return H[:, :, 0]
    out = np.full((s.size, r), np.nan, complex)
    ok = np.all(np.isfinite(H), axis=(1, 2))
    if np.any(ok):
        out[ok] = np.linalg.eigvals(H[ok])
    return out


def _zeros(
    eigs: Callable[[Array], CArray],
    key: Callable[[CArray], Array],
    grid: Array,
    max_points: int = 60000,
) -> list[float]:
    """Frequencies where ``key`` of a branch of ``eigs(ω)`` (shape ``(K, r)``) is zero.

    ``key`` maps eigenvalues to [−1, 1]. The grid is halved where linear interpolation of the
    sorted keys misses the midpoint by more than 0.05, or a midpoint's sign differs from both
    ends (two zeros inside), up to 16 times; points where ``eigs`` is not finite are dropped.
    The eigenvalues are then joined into continuous branches (nearest-neighbour matching),
    each sign change of a branch's key is a bracket, and Brent's method refines it on the
    eigenvalue that continues the branch.
    """
    def sk(w: Array) -> tuple[CArray, Array]:
        mu = eigs(w)
        return mu, np.sort(key(mu), axis=1)

    xs = np.unique(grid)
    mus, ys = sk(xs)
    good = np.all(np.isfinite(ys), axis=1)
    xs, mus, ys = xs[good], mus[good], ys[good]
    lo, hi, ylo, yhi = xs[:-1], xs[1:], ys[:-1], ys[1:]
    for _ in range(16):
        if lo.size == 0 or xs.size + lo.size > max_points:
            break
        mid = 0.5 * (lo + hi)
        mm, ym = sk(mid)
        fin = np.all(np.isfinite(ym), axis=1)
        miss = np.abs(ym - 0.5 * (ylo + yhi)) > 0.05
        twice = (np.sign(ym) != np.sign(ylo)) & (np.sign(ym) != np.sign(yhi))
        bad = fin & np.any(miss | twice, axis=1)
        bad &= (hi - lo) > 1e-12 * np.maximum(hi, 1.0)
        xs, mus, ys = np.r_[xs, mid[fin]], np.r_[mus, mm[fin]], np.r_[ys, ym[fin]]
        lo, hi, ylo, yhi, mid, ym = lo[bad], hi[bad], ylo[bad], yhi[bad], mid[bad], ym[bad]
        lo, hi = np.r_[lo, mid], np.r_[mid, hi]
        ylo, yhi = np.r_[ylo, ym], np.r_[ym, yhi]
    o = np.argsort(xs)
    xs, mus = xs[o], sort_branches(mus[o])
    keys = key(mus)
    out: list[float] = []
    for i in range(keys.shape[1]):
        y = keys[:, i]
        out += [float(x) for x in xs[y == 0]]
        for j in np.flatnonzero(y[:-1] * y[1:] < 0):
            root = _refine_zero(eigs, key, float(xs[j]), float(xs[j + 1]), mus[j], i)
            if root is not None:
                out.append(root)
    return out


def _refine_zero(
    eigs: Callable[[Array], CArray],
    key: Callable[[CArray], Array],
    a: float,
    b: float,
    start: CArray,
    branch: int,
    depth: int = 0,
) -> float | None:
    """The zero of ``key`` on branch ``branch`` between ``a`` and ``b``, by Brent's method.

    Brent's method follows the branch by nearest eigenvalue to its value at ``a``; across a
    wide bracket that can jump to a neighbouring branch (then ``key`` has the same sign at both
    ends and the zero would be lost). The bracket is therefore first cut into 32 pieces along
    which the branches are matched step by step, and only the piece where the branch's key
    changes sign is handed to Brent's method, with the branch's value there as reference;
    if that still fails, the piece is cut again (up to 4 times).
    """
    xs = np.linspace(a, b, 33)
    mus = eigs(xs)
    if not np.all(np.isfinite(mus)):
        return None
    mus = sort_branches(np.vstack([start[None, :], mus]))[1:]
    y = key(mus)[:, branch]
    hits = np.flatnonzero(y[:-1] * y[1:] <= 0)
    if hits.size == 0:
        return None
    k = int(hits[0])
    lo, hi, ref = float(xs[k]), float(xs[k + 1]), mus[k, branch]
    if y[k] == 0:
        return lo

    def g(x: float) -> float:
        m = eigs(np.array([x]))[0]
        return float(key(m[np.argmin(np.abs(m - ref))][None, None])[0, 0])

    ga, gb = g(lo), g(hi)
    if ga == 0 or gb == 0:
        return lo if ga == 0 else hi
    if ga * gb < 0:
        return float(brentq(g, lo, hi, xtol=1e-14 * hi, rtol=1e-15))
    if depth >= 4 or hi - lo <= 1e-12 * max(hi, 1.0):
        return None
    return _refine_zero(eigs, key, lo, hi, mus[k], branch, depth + 1)


def _grid(omega_max: float, tau_max: float, features: CArray) -> Array:
    pts = [np.array([0.0]), np.geomspace(max(omega_max, 1e-300) * 1e-7, omega_max, 600)]
    if tau_max > 0:
        k = min(int(math.ceil(omega_max * tau_max * 16 / np.pi)) + 2, 20000)
        pts.append(np.linspace(0.0, omega_max, k))
    for r in features:
        if 0 < r.imag <= omega_max:
            width = max(abs(r.real), 1e-9 * abs(r))
            pts.append(r.imag + width * np.array([-10, -3, -1, -0.3, -0.1, 0, 0.1, 0.3, 1, 3, 10]))
    g = np.concatenate(pts)
    return np.unique(g[(g >= 0) & (g <= omega_max)])


def _sweep_margin(A: Array, shifted: Terms, fixed: Terms) -> tuple[float, float] | None:
    """Smallest Δ ≥ 0 with a root on the axis, from the modulus-one loop eigenvalues."""
    U, Cs_list = _low_rank([M for _, M in shifted])
    Cs = [(t, C) for (t, _), C in zip(shifted, Cs_list)]
    S = np.abs(A) + sum((np.abs(M) for _, M in list(shifted) + list(fixed)), np.zeros_like(A))
    omega_max = 1.01 * _perron(S)
    tau_max = max([t for t, _ in list(shifted) + list(fixed)] + [0.0])
    # Lightly damped poles make sharp features: hints for the grid (delays dropped).
    feats = np.r_[
        np.linalg.eigvals(A),
        np.linalg.eigvals(A + sum((M for _, M in fixed), np.zeros_like(A))),
        np.linalg.eigvals(A + sum((M for _, M in list(fixed) + list(shifted)), np.zeros_like(A))),
    ]

    def eigs(w: Array) -> CArray:
        return _loop_eigs(A, fixed, U, Cs, w)

    def key(mu: CArray) -> Array:
        mu2 = np.abs(mu) ** 2
        return (mu2 - 1.0) / (mu2 + 1.0)

    best: tuple[float, float] | None = None
    for w in _zeros(eigs, key, _grid(omega_max, tau_max, feats)):
        if w <= 0:
            continue
        mu = _loop_eigs(A, fixed, U, Cs, np.array([w]))[0]
        for m in mu[np.abs(np.abs(mu) - 1.0) <= 1e-6]:
            d0 = ((np.angle(m)) % (2 * np.pi)) / w  # z = 1/μ = e^(−jωΔ)
            refined = _refine_crossing(A, fixed, shifted, w, d0)
            if refined is None:
                continue
            w_r, d_r, _ = refined
            d_r = d_r % (2 * np.pi / w_r)
            if best is None or d_r < best[0]:
                best = (d_r, w_r)
    return best


# ---------------------------------------------------------------------------- gain path


def _names(loop: ClosedLoop, vary: str | Sequence[str]) -> list[str]:
    names = [vary] if isinstance(vary, str) else list(vary)
    if not names:
        raise RequestError("name at least one gain to vary")
    for n in names:
        loop.check_gain(n)
    return names


def _standard_affine(
    loop: ClosedLoop, names: Sequence[str]
) -> tuple[Array, Array, list[tuple[float, Array]], list[tuple[float, Array]]]:
    """``A(k) = A0 + k A1`` and ``A_τ(k) = M0 + k M1`` in standard form (``E = I``)."""
    fixed = dict(loop.gains)
    for n in names:
        fixed[n] = 0.0
    A0 = loop.A.at(fixed)
    A1 = sum((loop.A.terms[n] for n in names), np.zeros_like(A0))
    d0 = [(t, M.at(fixed)) for t, M in loop.delayed]
    d1 = [(t, sum((M.terms.get(n, np.zeros_like(A0)) for n in names), np.zeros_like(A0)))
          for t, M in loop.delayed]
    n = loop.n_dynamic
    if n == A0.shape[0]:
        return A0, A1, d0, d1
    if np.any(A1[:, n:]) or any(np.any(M[:, n:]) or np.any(M[:n]) for _, M in d1):
        raise RequestError(
            f"varying {'+'.join(names)} changes the loop's algebraic part (a force gain on a "
            "second-order effector), so the delay system is not affine in it"
        )
    A12, A22 = A0[:n, n:], A0[n:, n:]

    def red(M: Array) -> Array:
        return M[:n, :n] - A12 @ np.linalg.solve(A22, M[n:, :n])

    return red(A0), red(A1), [(t, red(M)) for t, M in d0], [(t, red(M)) for t, M in d1]


def _gain_crossings(
    A0: Array, A1: Array, terms0: Terms, terms1: Terms, low: float, high: float
) -> list[Crossing]:
    K = max(abs(low), abs(high))
    A0b, tb, _ = _balance(A0, list(terms0) + [(0.0, A1)] + list(terms1))
    nt = len(terms0)
    terms0b = tb[:nt]
    A1b = tb[nt][1]
    terms1b = tb[nt + 1 :]
    mats = [A1b] + [M for _, M in terms1b]
    U, Cl = _low_rank(mats)
    out: list[Crossing] = []
    if U.shape[1] == 0:
        return out
    Cs = [(0.0, Cl[0])] + [(t, C) for (t, _), C in zip(terms1b, Cl[1:])]
    S = np.abs(A0b) + sum((np.abs(M) for _, M in terms0b), np.zeros_like(A0b))
    S = S + K * (np.abs(A1b) + sum((np.abs(M) for _, M in terms1b), np.zeros_like(A0b)))
    omega_max = 1.01 * _perron(S)
    tau_max = max([t for t, _ in terms0b] + [0.0])
    feats = np.r_[
        np.linalg.eigvals(A0b),
        np.linalg.eigvals(A0b + sum((M for _, M in terms0b), np.zeros_like(A0b))),
        characteristic_roots(A0b, terms0b, count=A0b.shape[0], max_nodes=60).roots,
    ]

    def at(k: float) -> tuple[Array, list[tuple[float, Array]]]:
        return A0b + k * A1b, [(t, M0 + k * M1) for (t, M0), (_, M1) in zip(terms0b, terms1b)]

    def eigs(w: Array) -> CArray:
        return _loop_eigs(A0b, terms0b, U, Cs, w)

    def key(mu: CArray) -> Array:
        return mu.imag / np.maximum(np.abs(mu), 1e-300)

    cands = [0.0] + _zeros(eigs, key, _grid(omega_max, tau_max, feats))
    seen: list[tuple[float, float]] = []
    for w in cands:
        mu = _loop_eigs(A0b, terms0b, U, Cs, np.array([w]))[0]
        for m in mu:
            if m == 0 or abs(m.imag) > 1e-7 * abs(m):
                continue
            k = 1.0 / m.real
            if not low <= k <= high:
                continue
            Ak, tk = at(k)
            s = complex(0.0, w)
            v = _null_vector(Ak, tk, s)
            if _backward_error(Ak, tk, s, v) > 1e-9:
                continue
            if any(abs(k - k2) <= 1e-9 * max(abs(k), 1e-300) and abs(w - w2) <= 1e-6 * max(w, 1.0)
                   for k2, w2 in seen):
                continue
            seen.append((k, w))
            M, dM = _M(Ak, tk, s)
            Uv, _, Vh = np.linalg.svd(M)
            wl, vr = Uv[:, -1], Vh[-1].conj()
            N1 = A1b + sum((np.exp(-s * t) * M1 for t, M1 in terms1b), np.zeros_like(M))
            dsk = (wl.conj() @ N1 @ vr) / (wl.conj() @ dM @ vr)
            out.append(Crossing(float(k), float(w), "unstable" if dsk.real > 0 else "stable", "delay"))
    out.sort(key=lambda c: (c.gain, c.omega))
    return out
