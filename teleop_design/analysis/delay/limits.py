"""Exact stability limits of a delay system along a gain (or tied gains): the crossings in a
finite range and the stable intervals between them, and the rightmost roots along it.

``M(s, k) = M₀(s) − k U C(s)`` with ``U`` of low rank, so a root ``jω`` at a real ``k`` needs
``1/k`` to be a real eigenvalue of ``C(jω) M₀(jω)⁻¹ U``; those are found on a frequency sweep
up to a bound beyond which no crossing lies (``docs/delay.md``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.closed_loop import ClosedLoop
from ...models.system import GAIN_UNITS, System, as_loop, gain_unit
from ...params import PARAM_INFO
from ..crossings import Crossing, StabilityLimits
from ..locus import sort_branches
from .roots import (
    _M,
    Array,
    CArray,
    Terms,
    _backward_error,
    _balance,
    _check_resolvable,
    _null_vector,
    _perron,
    _radius,
    characteristic_roots,
)
from .sweep import _grid, _loop_eigs, _low_rank, _zeros

__all__ = ["DelayLocus", "delay_limits", "delay_locus", "gain_crossings", "resolvable_top"]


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
    system: System | ClosedLoop,
    vary: str | Sequence[str],
    low: float,
    high: float,
    *,
    gains: Mapping[str, float] | None = None,
    known: tuple[float, bool] | None = None,
    roots0: CArray | None = None,
) -> StabilityLimits:
    """Exact crossings of the delay system along a gain in ``[low, high]``, and the stable
    intervals between them.

    The count of roots right of the axis is constant between two consecutive crossings, so
    each interval is decided once: unstable where a crossing at one of its ends moves a root
    into it (a simple root crossing the axis transversally: ``"unstable"`` at its lower end,
    ``"stable"`` at its upper end), else by ``known``, else by the rightmost root at its
    middle (:func:`characteristic_roots`, its argument-principle count).

    Parameters
    ----------
    system
        A system closed with ``gains``, or a closed loop with its exact delays (its nominal
        gains, changed by ``gains``, the values of the other gains): see
        :func:`~teleop_design.models.as_loop`.
    vary
        A gain of the loop (``"master.Kp"``), or several tied to one value.
    low, high
        A finite range of the gain.
    gains
        Gain values.
    known
        ``(k, stable)``: the loop's stability at one gain ``k``, established by the caller
        from its own certified roots (the margins: the nominal gains); the interval that
        holds ``k`` strictly inside, or at its end where that end is ``low`` or ``high``
        (a loop stable at ``k`` has no root on the axis there, so ``k`` is no crossing),
        takes it instead of a root computation.
    roots0
        The rightmost roots (rad/s) of the loop at a value 0 of the varied gain, where the
        caller has them (the free-space loop of a contact range): they place the fine
        frequencies of the crossing sweep instead of a root computation of their own.

    Raises
    ------
    RequestError
        An unknown gain, an empty or unbounded range, or a gain that changes the loop's
        algebraic part (the second-order effector's force gain).
    """
    names, (A0, A1, terms0, terms1), rated = _crossings(system, vary, low, high, gains, True,
                                                        roots0)
    found = [c for c, _ in rated]
    bounds = sorted({low, high, *(c.gain for c in found)})
    into_above = {c.gain for c, sure in rated if sure and c.direction == "unstable"}
    into_below = {c.gain for c, sure in rated if sure and c.direction == "stable"}
    intervals: list[tuple[float, float]] = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        if a in into_above or b in into_below:
            continue  # a root just crossed into the right half-plane: unstable throughout
        if known is not None and (a < known[0] < b or known[0] == a == low
                                  or known[0] == b == high):
            stable = bool(known[1])
        else:
            k = 0.5 * (a + b)
            stable = bool(characteristic_roots(
                A0 + k * A1, [(t, M0 + k * M1) for (t, M0), (_, M1) in zip(terms0, terms1)],
                count=1,
            ).spectral_abscissa < 0)
        if stable:
            if intervals and intervals[-1][1] == a:
                intervals[-1] = (intervals[-1][0], b)
            else:
                intervals.append((a, b))
    label = names[0] if len(names) == 1 else " = ".join(names)
    base = names[0].rpartition(".")[2]
    unit = gain_unit(system, names[0]) if base in GAIN_UNITS else PARAM_INFO.get(base, ("",))[0]
    return StabilityLimits(label, unit, float(low), float(high), tuple(found), tuple(intervals))


@with_single_blas_thread
def gain_crossings(
    system: System | ClosedLoop,
    vary: str | Sequence[str],
    low: float,
    high: float,
    *,
    gains: Mapping[str, float] | None = None,
) -> tuple[Crossing, ...]:
    """The exact crossings of :func:`delay_limits` alone, without the stable intervals.

    The same crossings, computed the same way (sorted by gain, then frequency); what is left
    out is the rightmost root at the middle of each interval between them, which decides
    the intervals' stability. A caller that knows the loop stable at one gain of the range
    and needs only the first crossing beyond it that destabilizes (a gain margin) has its
    answer here.

    Parameters
    ----------
    system, vary, low, high, gains
        As :func:`delay_limits`.

    Raises
    ------
    RequestError
        As :func:`delay_limits`.
    """
    return tuple(_crossings(system, vary, low, high, gains)[2])


def _crossings(
    system: System | ClosedLoop, vary: str | Sequence[str], low: float, high: float,
    gains: Mapping[str, float] | None, rated: bool = False, roots0: CArray | None = None,
) -> tuple[list[str], tuple[Array, Array, list[tuple[float, Array]], list[tuple[float, Array]]],
           list[Any]]:
    """The checks of :func:`delay_limits`, the loop in standard affine form and its
    crossings in ``[low, high]`` (with ``rated``, ``(crossing, transversal)`` pairs: see
    :func:`_gain_crossings`)."""
    loop = as_loop(system, gains)
    names = _names(loop, vary)
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise RequestError(
            f"the range must be finite with low < high, got [{low}, {high}] "
            "(with an exact delay the crossings go on without bound as the gain grows)"
        )
    affine = _standard_affine(loop, names)
    for k in (low, high):
        _check_at(*affine, k, f"at {' = '.join(names)} = {k:.4g} the loop has")
    found = _gain_crossings(*affine, low, high, roots0)
    return names, affine, found if rated else [c for c, _ in found]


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
    system: System | ClosedLoop,
    vary: str | Sequence[str],
    low: float,
    high: float,
    *,
    gains: Array | None = None,
    at: Mapping[str, float] | None = None,
    points: int = 60,
    count: int = 6,
) -> DelayLocus:
    """Rightmost roots of the delay system along a gain, with its exact crossings.

    Parameters
    ----------
    system, vary, low, high
        As :func:`delay_limits`.
    gains
        Explicit values of the varied gain (default: ``points`` values spread over the
        range, with the crossings added).
    at
        The values of the other gains (``gains`` of :func:`delay_limits`).
    points
        Number of default values.
    count
        Rightmost roots kept at each value.
    """
    loop = as_loop(system, at)
    # the system, not the loop, names the gains' units (a loop does not carry its controls')
    limits = delay_limits(system, vary, low, high, gains=at)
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
            f"varying {' = '.join(names)} changes the loop's algebraic part (a force gain on a "
            "second-order effector), so the delay system is not affine in it"
        )
    A12, A22 = A0[:n, n:], A0[n:, n:]

    def red(M: Array) -> Array:
        return M[:n, :n] - A12 @ np.linalg.solve(A22, M[n:, :n])

    return red(A0), red(A1), [(t, red(M)) for t, M in d0], [(t, red(M)) for t, M in d1]


def _gain_crossings(
    A0: Array, A1: Array, terms0: Terms, terms1: Terms, low: float, high: float,
    roots0: CArray | None = None,
) -> list[tuple[Crossing, bool]]:
    """The crossings in ``[low, high]``, sorted by gain then frequency, each with whether it
    is transversal: a simple root (the second smallest singular value of ``M(jω)`` above
    ``1e-6`` of the largest) whose real part moves with the gain at a rate of at least
    ``1e-6`` of the rate of the root itself, so that its direction is decided. ``roots0``:
    the rightmost roots at gain 0 if known (the sweep's fine frequencies; a balancing is a
    similarity, so they are the balanced loop's too)."""
    K = max(abs(low), abs(high))
    A0b, tb, _ = _balance(A0, list(terms0) + [(0.0, A1)] + list(terms1))
    nt = len(terms0)
    terms0b = tb[:nt]
    A1b = tb[nt][1]
    terms1b = tb[nt + 1 :]
    mats = [A1b] + [M for _, M in terms1b]
    U, Cl = _low_rank(mats)
    out: list[tuple[Crossing, bool]] = []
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
        characteristic_roots(A0b, terms0b, count=A0b.shape[0], max_nodes=60).roots
        if roots0 is None else np.asarray(roots0, complex),
    ]

    def at(k: float) -> tuple[Array, list[tuple[float, Array]]]:
        return A0b + k * A1b, [(t, M0 + k * M1) for (t, M0), (_, M1) in zip(terms0b, terms1b)]

    def eigs(w: Array) -> CArray:
        return _loop_eigs(A0b, terms0b, U, Cs, w)

    def key(mu: CArray) -> Array:
        return mu.imag / np.maximum(np.abs(mu), 1e-300)

    def wanted(mu: CArray) -> Array:
        # a crossing at |k| ≤ K needs the real eigenvalue μ = 1/k, |μ| ≥ 1/K: a zero of the key
        # where the branch is four times smaller at both ends of its grid interval is no
        # crossing in the range (nor its refinement worth the cost: at 3 s of delay, 9935
        # brackets of which 15 are crossings)
        return ~(np.abs(mu) < 0.25 / K)

    cands = [0.0] + _zeros(eigs, key, _grid(omega_max, tau_max, feats), wanted=wanted)
    seen: list[tuple[float, float]] = []
    mus = _loop_eigs(A0b, terms0b, U, Cs, np.array(cands))
    for w, mu in zip(cands, mus):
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
            Uv, sv, Vh = np.linalg.svd(M)
            wl, vr = Uv[:, -1], Vh[-1].conj()
            N1 = A1b + sum((np.exp(-s * t) * M1 for t, M1 in terms1b), np.zeros_like(M))
            dsk = (wl.conj() @ N1 @ vr) / (wl.conj() @ dM @ vr)
            # 1e-6: the crossing is refined to a backward error of 1e-9 or better, so a rate
            # (and a second singular value) this far above rounding has a trustworthy sign
            simple = sv.size < 2 or sv[-2] > 1e-6 * sv[0]
            sure = bool(simple and np.isfinite(dsk) and abs(dsk.real) >= 1e-6 * abs(dsk))
            out.append((Crossing(float(k), float(w), "unstable" if dsk.real > 0 else "stable",
                                 "delay"), sure))
    out.sort(key=lambda c: (c[0].gain, c[0].omega))
    return out
