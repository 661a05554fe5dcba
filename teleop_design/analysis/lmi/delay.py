"""The delay certificate: a Jensen-inequality Lyapunov–Krasovskii functional on the delayed
signals, and the largest delay it certifies (bisection). The functional and its LMI:
``docs/lmi.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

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
    _sym,
    _unscale,
    solve_lmi,
    solver_outcome,
    state_scaling,
)

__all__ = ["DelayCertificate", "DelayBound", "delay_lk_certificate", "delay_lk_bound"]


@dataclass(frozen=True)
class DelayCertificate:
    """A Jensen Lyapunov–Krasovskii certificate for the delays ``taus`` (s).

    Each delayed term is factored ``A_k = B_k C_k`` and the functional weighs the delayed
    signals ``y_k = C_k x`` (``C[k]``)::

        V = xᵀP x + Σ_k ∫_{t−τ_k}^t y_kᵀ Q_k y_k ds + Σ_k τ_k ∫_{−τ_k}^0 ∫_{t+θ}^t ẏ_kᵀ R_k ẏ_k ds dθ

    When ``CERTIFIED``, ``P``, ``Q[k]``, ``R[k]`` (original coordinates and time) prove
    ``dx/dt = A x + Σ A_k x(t − τ'_k)`` asymptotically stable for every ``τ'_k = c τ_k``,
    ``0 ≤ c ≤ 1``. ``delay_independent`` certificates (``R`` absent) hold for every delay.
    """

    status: CertStatus
    taus: tuple[float, ...]
    delay_independent: bool
    P: Array | None
    Q: tuple[Array, ...] | None
    R: tuple[Array, ...] | None
    C: tuple[Array, ...] | None
    check: Check | None
    scaling: Scaling
    solver: str
    solve_time: float
    message: str = ""


@dataclass(frozen=True)
class DelayBound:
    """The largest delay the Jensen Lyapunov–Krasovskii LMI certifies (bisection).

    The delays are ``τ_k = ratios[k] · tau``; every delay set ``c · (τ_k)``, ``0 ≤ c ≤ 1``, is
    certified stable. ``tau = inf`` when a delay-independent certificate exists. The LMI is
    conservative: ``tau`` is a lower bound on the delay margin; ``tau_rejected`` is the
    smallest value the bisection could not certify (not a proof of instability).
    """

    status: CertStatus
    tau: float
    tau_rejected: float
    ratios: tuple[float, ...]
    delay_independent: bool
    certificate: DelayCertificate | None
    n_solves: int
    solve_time: float
    message: str = ""


def _delay_inputs(
    A: object, A_d: object, ratios: Sequence[float] | None
) -> tuple[Array, list[Array], tuple[float, ...]]:
    A = _as_square(A, "A")
    if isinstance(A_d, (list, tuple)) and A_d and np.ndim(A_d[0]) == 2:
        mats = list(A_d)
    else:
        mats = [A_d]
    out = []
    for k, M in enumerate(mats):
        M = _as_square(M, f"A_d[{k}]")
        if M.shape != A.shape:
            raise RequestError(f"A_d[{k}] must be {A.shape[0]} × {A.shape[0]}, got {M.shape}")
        out.append(M)
    if ratios is None:
        r = (1.0,) * len(out)
    else:
        r = tuple(float(x) for x in ratios)
        if len(r) != len(out) or not all(math.isfinite(x) and 0 < x <= 1 for x in r):
            raise RequestError(
                f"ratios must be {len(out)} numbers in (0, 1] (delay over the largest), got {ratios!r}"
            )
    return A, out, r


def _factor(M: Array) -> tuple[Array, Array]:
    """``M = B C`` with ``C`` of orthonormal rows, rank by a relative threshold ``1e-12``."""
    U, sv, Vt = np.linalg.svd(M)
    r = int(np.sum(sv > 1e-12 * sv[0])) if sv.size and sv[0] > 0 else 0
    r = max(r, 1)
    return U[:, :r] * sv[:r], Vt[:r]


class _JensenLMI:
    """The Jensen LKF condition at scaled delays ``τ̂ r_k``, as a margin problem.

    Each delayed matrix is factored ``A_k = B_k C_k``; the functional acts on the delayed
    signals ``y_k = C_k x``. With ``ξ = [x, y_1(t − τ_1), …]``, ``F = [A, B_1, …]`` (so
    ``ẋ = F ξ``), ``E_0 ξ = x`` and ``G_k ξ = y_k(t − τ_k)``::

        Ψ = He(E_0ᵀ P F) + Σ_k [ (C_k E_0)ᵀ Q_k (C_k E_0) − G_kᵀ Q_k G_k
                                 + τ_k² (C_k F)ᵀ R_k (C_k F) − (C_k E_0 − G_k)ᵀ R_k (C_k E_0 − G_k) ]

    ``max s`` s.t. ``−Ψ ⪰ sI``, ``P, Q_k, R_k ⪰ sI``, ``tr P = n``. With ``independent``
    the ``R`` terms are dropped (a delay-independent certificate).
    """

    def __init__(
        self, Ah: Array, Ads: list[Array], ratios: tuple[float, ...], independent: bool,
        options: SolverOptions,
    ) -> None:
        import cvxpy as cp

        n, K = Ah.shape[0], len(Ads)
        self.ratios, self.independent, self.options, self.n, self.K = (
            ratios, independent, options, n, K,
        )
        fac = [_factor(M) for M in Ads]
        self.Bs = [b for b, _ in fac]
        self.Cs = [c for _, c in fac]
        ranks = [c.shape[0] for c in self.Cs]
        N = n + sum(ranks)
        self.F = np.hstack([Ah] + self.Bs)
        eye = np.eye(N)
        self.E0 = eye[:n]
        offs = np.cumsum([n] + ranks)
        self.G = [eye[offs[k] : offs[k + 1]] for k in range(K)]
        self.P = cp.Variable((n, n), symmetric=True)
        self.Q = [cp.Variable((r, r), symmetric=True) for r in ranks]
        self.R = [cp.Variable((r, r), symmetric=True) for r in ranks] if not independent else []
        self.t2 = [cp.Parameter(nonneg=True) for _ in range(K)]
        self.s = cp.Variable()
        Psi = self._psi(self.P, self.Q, self.R, self.t2)
        cons = [-Psi - self.s * np.eye(N) >> 0, self.P - self.s * np.eye(n) >> 0,
                cp.trace(self.P) == n]
        cons += [X - self.s * np.eye(X.shape[0]) >> 0 for X in self.Q + self.R]
        self.prob = cp.Problem(cp.Maximize(self.s), cons)

    def _psi(self, P, Q, R, t2):
        PF = self.E0.T @ P @ self.F
        Psi = PF + PF.T
        for k in range(self.K):
            CE = self.Cs[k] @ self.E0
            Psi = Psi + CE.T @ Q[k] @ CE - self.G[k].T @ Q[k] @ self.G[k]
            if R:
                CF = self.Cs[k] @ self.F
                Dk = CE - self.G[k]
                Psi = Psi + t2[k] * (CF.T @ R[k] @ CF) - Dk.T @ R[k] @ Dk
        return Psi

    def solve(self, tau_hat: float):
        t2 = [(tau_hat * r) ** 2 for r in self.ratios]
        for k in range(self.K):
            self.t2[k].value = t2[k]
        status, t, msg = solve_lmi(self.prob, self.options)
        out, msg = solver_outcome(status, msg)
        if out is not None:
            return out, None, t, msg
        P = _sym(np.asarray(self.P.value))
        Q = [_sym(np.asarray(q.value)) for q in self.Q]
        R = [_sym(np.asarray(r.value)) for r in self.R]
        Psi = self._psi(P, Q, R, t2)
        nF = float(np.linalg.norm(self.F, 2))
        size = 2 * nF * float(np.linalg.norm(P, 2)) + sum(
            2 * float(np.linalg.norm(q, 2)) for q in Q
        ) + sum((t2[k] * nF**2 + 4) * float(np.linalg.norm(R[k], 2)) for k in range(len(R)))
        mats = [(-Psi, size), (P, float(np.linalg.norm(P, 2)))]
        mats += [(X, float(np.linalg.norm(X, 2))) for X in Q + R]
        chk = _check(mats, P)
        s = float(self.s.value)
        sol = (P, Q, R, chk)
        if chk.passed:
            return CertStatus.CERTIFIED, sol, t, ""
        if s < -max(chk.tolerance, 1e-12):
            return CertStatus.INFEASIBLE, sol, t, f"optimal margin {s:.3g} < 0"
        return CertStatus.INACCURATE, sol, t, (
            f"solution fails the float64 check (min eig {chk.min_eig:.3g}, margin {s:.3g})"
        )


def _delay_setup(A: Array, Ads: list[Array]) -> tuple[Array, Array, list[Array], float]:
    T, w0 = state_scaling([A] + Ads)
    Ah = (A * T[None, :]) / T[:, None] / w0
    Adh = [(M * T[None, :]) / T[:, None] / w0 for M in Ads]
    return T, Ah, Adh, w0


def _delay_cert(
    st: CertStatus, sol, lmi: _JensenLMI, tau: float, T: Array, w0: float, t: float, msg: str,
) -> DelayCertificate:
    taus = tuple(tau * r for r in lmi.ratios)
    sc = _scaling(T, w0)
    if st is not CertStatus.CERTIFIED or sol is None:
        return DelayCertificate(st, taus, lmi.independent, None, None, None, None,
                                sol[3] if sol else None, sc, SOLVER, t, msg)
    P, Q, R, chk = sol
    # y_k = Ĉ_k z = (Ĉ_k T⁻¹) x; ∫ dt' = ω0 ∫ dt, and τ̂ ∫∫ |ẏ|²_R̂ dt'² = ω0 τ ∫∫ |ẏ|²_R̂ dt².
    return DelayCertificate(
        st, taus, lmi.independent, _unscale(P, T),
        tuple(w0 * q for q in Q), tuple(w0 * r for r in R) if R else None,
        tuple(c / T[None, :] for c in lmi.Cs), chk, sc, SOLVER, t, msg,
    )


@with_single_blas_thread
def delay_lk_certificate(
    A: Array,
    A_d: Array | Sequence[Array],
    tau: float,
    *,
    ratios: Sequence[float] | None = None,
    options: SolverOptions | None = None,
) -> DelayCertificate:
    """Certify ``dx/dt = A x + Σ A_k x(t − r_k τ)`` stable for every delay in ``[0, τ]``.

    Parameters
    ----------
    A
        Undelayed state matrix, 1/s.
    A_d
        One delayed matrix or a sequence of them, 1/s.
    tau
        Largest delay, s (``r_k τ`` for term ``k``).
    ratios
        ``r_k`` in ``(0, 1]``: each delay over the largest (default all 1).
    options
        Solver settings.
    """
    if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not (
        math.isfinite(tau) and tau > 0
    ):
        raise RequestError(f"tau must be a positive number of seconds, got {tau!r}")
    A, Ads, r = _delay_inputs(A, A_d, ratios)
    T, Ah, Adh, w0 = _delay_setup(A, Ads)
    lmi = _JensenLMI(Ah, Adh, r, False, options or SolverOptions())
    st, sol, t, msg = lmi.solve(float(tau) * w0)
    return _delay_cert(st, sol, lmi, float(tau), T, w0, t, msg)


@with_single_blas_thread
def delay_lk_bound(
    A: Array,
    A_d: Array | Sequence[Array],
    *,
    ratios: Sequence[float] | None = None,
    rtol: float = 1e-3,
    options: SolverOptions | None = None,
) -> DelayBound:
    """The largest delay ``τ`` (s) the Jensen Lyapunov–Krasovskii LMI certifies.

    First tries a delay-independent certificate (``τ = inf``); otherwise brackets ``τ`` by
    doubling or halving from ``1/ω0`` (down to ``1e-6/ω0``, up to ``1e6/ω0``) and bisects
    until the bracket is narrower than ``rtol`` relative. The bound is conservative: the
    exact delay margin may be much larger.

    Parameters
    ----------
    A, A_d, ratios, options
        As for :func:`delay_lk_certificate`.
    rtol
        Relative width of the final bracket.
    """
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise RequestError(f"rtol must be in (0, 1), got {rtol!r}")
    A, Ads, r = _delay_inputs(A, A_d, ratios)
    T, Ah, Adh, w0 = _delay_setup(A, Ads)
    opts = options or SolverOptions()

    ind = _JensenLMI(Ah, Adh, r, True, opts)
    st, sol, total, msg = ind.solve(0.0)
    n_solves = 1
    if st is CertStatus.CERTIFIED:
        cert = _delay_cert(st, sol, ind, math.inf, T, w0, total, "delay-independent")
        return DelayBound(CertStatus.CERTIFIED, math.inf, math.inf, r, True, cert, n_solves,
                          total, "delay-independent certificate")

    lmi = _JensenLMI(Ah, Adh, r, False, opts)
    results: dict[float, tuple] = {}

    def attempt(th: float) -> bool:
        nonlocal total, n_solves
        st, sol, t, msg = lmi.solve(th)
        total, n_solves = total + t, n_solves + 1
        results[th] = (st, sol, msg)
        return st is CertStatus.CERTIFIED

    lo, hi, th = 0.0, math.inf, 1.0
    if attempt(th):
        lo = th
        while hi == math.inf and th < 1e6:
            th *= 4.0
            if attempt(th):
                lo = th
            else:
                hi = th
    else:
        hi = th
        while lo == 0.0 and th > 1e-6:
            th *= 0.25
            if attempt(th):
                lo = th
            else:
                hi = th
    if lo == 0.0:
        st, _, msg = results[hi]
        return DelayBound(st, 0.0, hi / w0, r, False, None, n_solves, total,
                          f"no delay certified, even {hi / w0:.3g} s: {msg}")
    if hi < math.inf:
        while hi - lo > rtol * lo / 2:
            mid = 0.5 * (lo + hi)
            if attempt(mid):
                lo = mid
            else:
                hi = mid
    st, sol, _ = results[lo]
    cert = _delay_cert(st, sol, lmi, lo / w0, T, w0, total, "")
    msg = "" if hi < math.inf else f"certified up to {lo / w0:.3g} s, the search limit"
    return DelayBound(CertStatus.CERTIFIED, lo / w0, hi / w0, r, False, cert, n_solves, total, msg)
