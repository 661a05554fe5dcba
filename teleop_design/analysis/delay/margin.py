"""Delay margins: the smallest extra delay that destabilizes, and every imaginary-axis
crossing of a one-delay system.

One delay: the unit-circle eigenvalues of a quadratic eigenvalue problem of size ``n²``
(Chen, Gu and Nett, 1995); several delays, or an extra delay on some terms only: the
modulus-one eigenvalues of a low-rank loop on a frequency sweep. Both refined by Newton's
method; the derivations are in ``docs/delay.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg as sla

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.system import CHANNELS, Effector, System, Teleoperator
from .._dispatch import digital as _digital
from .roots import (
    _M,
    Array,
    CArray,
    Terms,
    _balance,
    _check_terms,
    _newton,
    _null_vector,
    _perron,
    characteristic_roots,
)
from .sweep import _grid, _loop_eigs, _low_rank, _zeros

__all__ = ["DelayCrossing", "delay_crossings", "DelayMargin", "matrix_delay_margin", "delay_margin"]

Directions = Literal["both", "to_slave", "to_master"]
DIRECTIONS: tuple[str, ...] = ("both", "to_slave", "to_master")
MarginMethod = Literal["kronecker", "sweep", "spectrum", "scan"]
_KRONECKER_MAX = 16  # states; the unit-circle problem has size 2n², beyond this the sweep is faster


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
    gains: Mapping[str, float] | None = None,
    *,
    directions: Directions = "both",
    method: Literal["auto", "kronecker", "sweep"] = "auto",
) -> DelayMargin:
    """Smallest extra pure delay, in series with the channels, that destabilizes.

    The extra delay is added to the chosen channels (both, or the one to the slave or to
    the master), on top of whatever each channel already is (none, lag, Padé, or a pure
    delay): the loop is built with their signals as delayed terms of their own
    (``Teleoperator.closed_loop(gains, delay_terms=...)``), and the terms whose channels are
    the chosen ones are the shifted ones (``docs/delay.md``).

    Parameters
    ----------
    system
        A :class:`Teleoperator` (a closed loop does not know its delay-free channels).
    gains
        Gain values (missing gains are 0).
    directions
        ``"both"`` (the same extra delay each way), ``"to_slave"`` or ``"to_master"``.
    method
        See :func:`matrix_delay_margin`.

    Raises
    ------
    RequestError
        An effector (it has no channel), a closed loop, or an unknown direction.
    """
    if isinstance(system, Effector):
        raise RequestError(
            "an effector has no channel, so it has no delay margin; "
            "use a Teleoperator (the margin is the extra delay between master and slave)",
            key="system",
        )
    if not isinstance(system, Teleoperator):
        raise RequestError(
            f"delay_margin needs a Teleoperator (its channels), got {type(system).__name__}",
            key="system",
        )
    if not isinstance(directions, str) or directions not in DIRECTIONS:
        raise RequestError(
            f"directions must be one of {', '.join(DIRECTIONS)}, got {directions!r}",
            key="directions",
        )
    if system.digital:
        delay_margin_sampled = _digital("delay_margin_sampled")

        return delay_margin_sampled(system, gains, directions=directions)
    chosen = CHANNELS if directions == "both" else (directions,)
    r = system.closed_loop(gains, delay_terms=chosen).realize()
    shifted: list[tuple[float, Array]] = []
    fixed: list[tuple[float, Array]] = []
    for term in r.delayed:
        on = set(term.channels) <= set(chosen)  # a term of its own: all chosen, or none
        (shifted if on else fixed).append((term.tau, term.matrix))
    return matrix_delay_margin(r.A, shifted, fixed, method=method)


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
