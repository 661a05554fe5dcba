"""The decay-rate certificate: ``P ≻ 0`` with ``AᵀP + PA + 2αP ≺ 0`` (Lyapunov), from the
Lyapunov equation near the exact rate, the SDP as the fallback (``docs/lmi.md``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from .solver import (
    SOLVER,
    Array,
    CertStatus,
    Check,
    Scaling,
    SolverOptions,
    _as_square,
    _check,
    _scaling,
    _spectral_abscissa,
    _sym,
    _unscale,
    solve_lmi,
    solver_outcome,
    state_scaling,
)

__all__ = ["LYAPUNOV", "DecayCertificate", "DecayRate", "decay_rate_certificate", "max_decay_rate"]


@dataclass(frozen=True)
class DecayCertificate:
    """A Lyapunov certificate of the decay rate ``alpha`` (1/s).

    When ``CERTIFIED``, ``P`` (in the original coordinates, unit 1/state²) satisfies
    ``P ≻ 0`` and ``AᵀP + PA + 2αP ≺ 0``: every pole of ``A`` has ``Re s < −alpha`` and
    ``‖x(t)‖`` decays at least like ``e^(−alpha t)``.
    """

    status: CertStatus
    alpha: float
    P: Array | None
    check: Check | None
    scaling: Scaling
    solver: str
    solve_time: float
    """Solver time, s."""
    message: str = ""


@dataclass(frozen=True)
class DecayRate:
    """The largest decay rate the Lyapunov LMI certifies.

    ``alpha`` (1/s) is certified (its certificate is ``certificate``); ``alpha_rejected`` is
    a rate known not certifiable: ``exact`` itself (at it ``A + alpha I`` has a pole on the
    axis) or, after the SDP fallback, the smallest rate its bisection could not certify. The
    Lyapunov condition is exact, so both bracket ``exact = −spectral abscissa`` (reported
    beside it) up to the eigenvalues' error.
    """

    status: CertStatus
    alpha: float
    alpha_rejected: float
    exact: float
    """Minus the spectral abscissa of ``A`` from its eigenvalues, 1/s."""
    certificate: DecayCertificate | None
    n_solves: int
    solve_time: float
    """Total solver time, s."""
    message: str = ""


class _DecayLMI:
    """``max s`` s.t. ``P ⪰ sI``, ``−(ÂᵀP + PÂ + 2α̂P) ⪰ sI``, ``tr P = n`` (scaled)."""

    def __init__(self, Ah: Array, options: SolverOptions) -> None:
        import cvxpy as cp

        n = Ah.shape[0]
        self.Ah, self.options, self.n = Ah, options, n
        self.alpha = cp.Parameter()
        self.P = cp.Variable((n, n), symmetric=True)
        self.s = cp.Variable()
        L = Ah.T @ self.P + self.P @ Ah + 2 * self.alpha * self.P
        eye = np.eye(n)
        self.prob = cp.Problem(
            cp.Maximize(self.s),
            [self.P - self.s * eye >> 0, -L - self.s * eye >> 0, cp.trace(self.P) == n],
        )

    def solve(self, alpha_hat: float) -> tuple[CertStatus, Array | None, Check | None, float, str]:
        self.alpha.value = alpha_hat
        status, t, msg = solve_lmi(self.prob, self.options)
        out, msg = solver_outcome(status, msg)
        if out is not None:
            return out, None, None, t, msg
        P = _sym(np.asarray(self.P.value))
        L = self.Ah.T @ P + P @ self.Ah + 2 * alpha_hat * P
        size = (2 * np.linalg.norm(self.Ah, 2) + 2 * abs(alpha_hat)) * np.linalg.norm(P, 2)
        chk = _check([(-L, size), (P, np.linalg.norm(P, 2))], P)
        s = float(self.s.value)
        if chk.passed:
            return CertStatus.CERTIFIED, P, chk, t, ""
        if s < -max(chk.tolerance, 1e-12):
            return CertStatus.INFEASIBLE, P, chk, t, f"optimal margin {s:.3g} < 0"
        return CertStatus.INACCURATE, P, chk, t, (
            f"solution fails the float64 check (min eig {chk.min_eig:.3g}, margin {s:.3g})"
        )


LYAPUNOV = "lyapunov equation"
"""``solver`` of a decay certificate from the Lyapunov equation (no SDP solver)."""


def _lyapunov_decay(Ah: Array, alpha_hat: float) -> tuple[Array, Check] | None:
    """``P`` from ``(Â + α̂I)ᵀP + P(Â + α̂I) = −I`` (Bartels–Stewart), checked in float64.

    For ``α̂`` below minus the spectral abscissa, ``Â + α̂I`` is Hurwitz and the equation has
    the unique solution ``P = ∫ e^((Â+α̂I)ᵀt) e^((Â+α̂I)t) dt ≻ 0``; then ``−(ÂᵀP + PÂ + 2α̂P)``
    is ``I`` up to the solve's residual, a margin of 1 that round-off cannot flip unless ``P``
    is so large (α̂ so near the abscissa) that ``‖P‖ ε`` approaches 1, which the check sees.
    ``None`` where the solve fails or its ``P`` fails the check.
    """
    n = Ah.shape[0]
    try:
        P = _sym(sla.solve_continuous_lyapunov((Ah + alpha_hat * np.eye(n)).T, -np.eye(n)))
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(P)):
        return None
    L = Ah.T @ P + P @ Ah + 2 * alpha_hat * P
    nP = float(np.linalg.norm(P, 2))
    chk = _check([(-L, (2 * np.linalg.norm(Ah, 2) + 2 * abs(alpha_hat)) * nP), (P, nP)], P)
    return (P, chk) if chk.passed else None


def _decay_setup(A: object) -> tuple[Array, Array, float, Array]:
    A = _as_square(A, "A")
    T, w0 = state_scaling([A])
    Ah = (A * T[None, :]) / T[:, None] / w0
    return A, T, w0, Ah


@with_single_blas_thread
def decay_rate_certificate(
    A: Array, alpha: float, *, options: SolverOptions | None = None
) -> DecayCertificate:
    """Certify that every pole of ``A`` has ``Re s < −alpha``.

    Parameters
    ----------
    A
        State matrix (n × n), 1/s.
    alpha
        Decay rate to certify, 1/s (negative to bound a growth rate).
    options
        Solver settings.

    Below minus the spectral abscissa the certificate is the Lyapunov equation's solution
    (``solver`` is ``LYAPUNOV``), checked in float64; otherwise, or where that check fails,
    the SDP decides.

    Returns
    -------
    DecayCertificate
        ``CERTIFIED`` with ``P ≻ 0``, ``AᵀP + PA + 2 alpha P ≺ 0``; ``INFEASIBLE`` when no
        such ``P`` exists (some pole has ``Re s ≥ −alpha``); ``INACCURATE`` or ``FAILED``
        when the solver cannot tell.
    """
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not math.isfinite(alpha):
        raise RequestError(f"alpha must be a finite number (1/s), got {alpha!r}")
    A, T, w0, Ah = _decay_setup(A)
    if -_spectral_abscissa(Ah) > alpha / w0:
        t0 = time.perf_counter()
        lyap = _lyapunov_decay(Ah, float(alpha) / w0)
        if lyap is not None:
            return DecayCertificate(CertStatus.CERTIFIED, float(alpha), _unscale(lyap[0], T),
                                    lyap[1], _scaling(T, w0), LYAPUNOV, time.perf_counter() - t0)
    opts = options or SolverOptions()
    st, P, chk, t, msg = _DecayLMI(Ah, opts).solve(float(alpha) / w0)
    return DecayCertificate(
        st, float(alpha), _unscale(P, T) if P is not None and st is CertStatus.CERTIFIED else None,
        chk, _scaling(T, w0), SOLVER, t, msg,
    )


@with_single_blas_thread
def max_decay_rate(
    A: Array, *, rtol: float = 1e-4, options: SolverOptions | None = None
) -> DecayRate:
    """The largest decay rate ``alpha`` (1/s) certified, within ``rtol`` below the exact one.

    The Lyapunov condition is exact: a certificate exists for every ``alpha`` below
    ``exact = −max Re λ(A)`` and for none above. So the exact rate is taken from the
    eigenvalues (balanced, LAPACK), and ``alpha = exact − δ u`` (``u = max(|exact|, 1e-8 ω0)``)
    is certified by the Lyapunov equation's solution (``_lyapunov_decay``), for the smallest
    ``δ`` of ``1e-8, 1e-7, …, rtol`` whose ``P`` passes the float64 check. A bisection over the
    SDP instead would reject the rates near ``exact``, where ``P`` is ill-conditioned and the
    solver inaccurate, so its answer would move with the last bits of the solve. Only where
    no ``δ`` passes (a defective or extremely non-normal slowest mode) does it bisect with the
    SDP from ``±(‖Â‖₂ + 1)`` (scaled time) to ``rtol``, counting uncertified points as
    rejections. Either way ``alpha`` is certified and ``alpha ≤ exact`` up to the
    eigenvalues' error.

    Parameters
    ----------
    A
        State matrix, 1/s.
    rtol
        Largest relative distance of ``alpha`` below ``exact``.
    options
        Solver settings (of the SDP fallback).
    """
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise RequestError(f"rtol must be in (0, 1), got {rtol!r}")
    A, T, w0, Ah = _decay_setup(A)
    exact = -_spectral_abscissa(A)
    sc = _scaling(T, w0)
    t0 = time.perf_counter()
    ex_hat = -_spectral_abscissa(Ah)
    unit = max(abs(ex_hat), 1e-8)
    for d in sorted({min(d, rtol) for d in (1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)}):
        a_hat = ex_hat - d * unit
        lyap = _lyapunov_decay(Ah, a_hat)
        if lyap is not None:
            t = time.perf_counter() - t0
            cert = DecayCertificate(CertStatus.CERTIFIED, a_hat * w0, _unscale(lyap[0], T),
                                    lyap[1], sc, LYAPUNOV, t)
            return DecayRate(CertStatus.CERTIFIED, a_hat * w0, exact, exact, cert, 0, t,
                             f"certified {d:.0e} (relative) below the exact rate")
    return _bisect_decay(Ah, T, w0, exact, rtol, options or SolverOptions())


def _bisect_decay(Ah: Array, T: Array, w0: float, exact: float, rtol: float,
                  opts: SolverOptions) -> DecayRate:
    """The SDP bisection of :func:`max_decay_rate`'s fallback."""
    lmi = _DecayLMI(Ah, opts)
    bound = float(np.linalg.norm(Ah, 2)) + 1.0
    lo, hi = -bound, bound
    total, n_solves = 0.0, 0
    best: tuple[float, Array, Check] | None = None
    last_msg = ""
    st, P, chk, t, msg = lmi.solve(lo)
    total += t
    n_solves += 1
    if st is CertStatus.CERTIFIED:
        best = (lo, P, chk)  # type: ignore[assignment]
    else:
        last_msg = msg
    atol = 10 * opts.tol
    while best is not None and hi - lo > max(rtol * max(abs(lo), abs(hi)) / 2, atol):
        mid = 0.5 * (lo + hi)
        st, P, chk, t, msg = lmi.solve(mid)
        total += t
        n_solves += 1
        if st is CertStatus.CERTIFIED:
            lo, best = mid, (mid, P, chk)  # type: ignore[assignment]
        else:
            hi, last_msg = mid, msg
    sc = _scaling(T, w0)
    if best is None:
        return DecayRate(
            st if st is not CertStatus.INFEASIBLE else CertStatus.INACCURATE, -math.inf,
            lo * w0, exact, None, n_solves, total,
            f"no decay rate certified, even {lo * w0:.6g} 1/s: {last_msg}",
        )
    a_hat, P, chk = best
    cert = DecayCertificate(CertStatus.CERTIFIED, a_hat * w0, _unscale(P, T), chk, sc, SOLVER, total)
    return DecayRate(CertStatus.CERTIFIED, a_hat * w0, hi * w0, exact, cert, n_solves, total,
                     "the Lyapunov equation gave no certificate near the exact rate; SDP bisection")
