"""Certificates of a transfer ``G(s) = C (sI − A)⁻¹ B + D``: its H∞ norm (bounded-real
lemma) and its passivity (positive-real, KYP lemma), on a balanced, time- and gain-scaled
realization (``docs/lmi.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from .solver import (
    _EPS,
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
    power_of_two,
    solve_lmi,
    solver_outcome,
    state_scaling,
)

__all__ = ["HinfNorm", "Passivity", "hinf_norm", "positive_real"]


@dataclass(frozen=True)
class HinfNorm:
    """The H∞ norm ``max_ω σ_max(G(jω))`` through the bounded-real lemma.

    When ``CERTIFIED``, ``gamma`` is a certified upper bound (the LMI holds strictly at
    ``(P, gamma)``) within the solver's margin of the norm; ``gamma_lower`` is a lower bound,
    the largest ``σ_max(G(jω))`` at the sample frequencies used for scaling (``0`` and the pole
    magnitudes). Units: output unit per input unit.
    """

    status: CertStatus
    gamma: float
    gamma_lower: float
    P: Array | None
    check: Check | None
    scaling: Scaling
    solver: str
    solve_time: float
    message: str = ""


@dataclass(frozen=True)
class Passivity:
    """Passivity of a square transfer through the positive-real (KYP) lemma.

    ``index`` is the largest ``ν`` the LMI certified: ``G(jω) + G(jω)ᴴ ⪰ 2ν I`` at every
    frequency, with a storage function ``xᵀPx``, ``P ≻ 0``. It is a lower bound on
    ``min_ω λ_min((G + Gᴴ)/2)`` (``min_ω Re G(jω)`` for one port) and close to it; a strictly
    proper transfer has ``index ≤ 0``.

    ``CERTIFIED``: passive within ``tol``, that is ``index ≥ −tol``. ``INFEASIBLE``: not
    passive, with a witness: the frequency ``witness_frequency`` (rad/s) where the smallest
    eigenvalue of ``(G + Gᴴ)/2``, ``witness_value``, is negative (evaluated directly), or an
    unstable ``A``. Units of ``index``, ``tol`` and ``witness_value``: the transfer's.
    """

    status: CertStatus
    index: float
    tol: float
    witness_frequency: float | None
    witness_value: float | None
    P: Array | None
    check: Check | None
    scaling: Scaling
    solver: str
    solve_time: float
    message: str = ""

    @property
    def passive(self) -> bool:
        """Whether passivity is certified."""
        return self.status is CertStatus.CERTIFIED


@dataclass(frozen=True)
class _ScaledIO:
    A: Array
    B: Array
    C: Array
    D: Array
    T: Array
    omega0: float
    gain: float
    beta: float
    peak: float
    """Largest σ_max(G(jω)) (or |G| entry) at the sample frequencies, original units."""


def _io_check(A: object, B: object, C: object, D: object, square: bool) -> tuple[Array, ...]:
    A = _as_square(A, "A")
    n = A.shape[0]
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise RequestError(f"B must be {n} × m with m ≥ 1, got shape {B.shape}")
    if C.ndim != 2 or C.shape[1] != n or C.shape[0] == 0:
        raise RequestError(f"C must be p × {n} with p ≥ 1, got shape {C.shape}")
    if D.shape != (C.shape[0], B.shape[1]):
        raise RequestError(f"D must be {C.shape[0]} × {B.shape[1]}, got shape {D.shape}")
    if square and C.shape[0] != B.shape[1]:
        raise RequestError(
            f"a positive-real test needs as many outputs as inputs, got {C.shape[0]} and {B.shape[1]}"
        )
    for name, M in (("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise RequestError(f"{name} has non-finite entries")
    return A, B, C, D


def _response(A: Array, B: Array, C: Array, D: Array, w: float) -> NDArray[np.complex128]:
    n = A.shape[0]
    return C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D


def _scale_io(A: Array, B: Array, C: Array, D: Array, measure) -> _ScaledIO:
    """Balance, time-scale and gain-scale ``(A, B, C, D)``; ``measure(G(jω))`` sizes the gain."""
    T, w0 = state_scaling([A])
    Ab = (A * T[None, :]) / T[:, None]
    Bb = B / T[:, None]
    Cb = C * T[None, :]
    ws = np.unique(np.r_[0.0, np.abs(np.linalg.eigvals(Ab))])
    peak = 0.0
    for w in ws:
        try:
            G = _response(Ab, Bb, Cb, D, float(w))
        except np.linalg.LinAlgError:
            continue
        if not np.all(np.isfinite(G)):
            continue
        peak = max(peak, float(measure(G)))
    c = power_of_two(peak) if peak > 0 else power_of_two(float(np.linalg.norm(D, 2)))
    nb = float(np.linalg.norm(Bb, 2)) / w0
    nc = float(np.linalg.norm(Cb, 2))
    beta = power_of_two(math.sqrt(nb * c / nc)) if nb > 0 and nc > 0 else 1.0
    return _ScaledIO(Ab / w0, Bb / (w0 * beta), Cb * beta / c, D / c, T, w0, c, beta, peak)


def _sigma_max(G: NDArray[np.complex128]) -> float:
    return float(np.linalg.svd(G, compute_uv=False)[0])


def _herm_min(G: NDArray[np.complex128]) -> float:
    return float(np.linalg.eigvalsh(0.5 * (G + G.conj().T))[0])


# --------------------------------------------------------------------------- fixed-level margins

_LEVELS = (1e-8, 1e-7, 1e-6, 1e-5, 1e-4)
"""Relative offsets tried, in turn, from a solver's optimal level to a certified one."""


class _LevelLMI:
    """An LMI ``M(P, level) ⪯ 0`` of a scaled system, for bounds that are optimal levels.

    ``estimate`` solves for the optimal level (``M ⪯ 0``, ``P ⪰ 0``); ``certify(level)``
    fixes the level and maximizes the margin ``s`` in ``−M ⪰ sI``, ``P ⪰ sI`` (``s ≤ 1``),
    then checks the solution in float64.
    """

    def __init__(self, n: int, N: int, expr, num, sense: str, options: SolverOptions) -> None:
        import cvxpy as cp

        self.n, self.N, self.num, self.options = n, N, num, options
        self.P = cp.Variable((n, n), symmetric=True)
        self.var = cp.Variable()
        M = expr(self.P, self.var)
        objective = cp.Minimize(self.var) if sense == "min" else cp.Maximize(self.var)
        self.est = cp.Problem(objective, [-M >> 0, self.P >> 0])
        self.level = cp.Parameter()
        self.s = cp.Variable()
        M2 = expr(self.P, self.level)
        self.cert = cp.Problem(
            cp.Maximize(self.s),
            [-M2 - self.s * np.eye(N) >> 0, self.P - self.s * np.eye(n) >> 0, self.s <= 1],
        )

    def estimate(self) -> tuple[float | None, float, CertStatus | None, str]:
        status, t, msg = solve_lmi(self.est, self.options)
        out, msg = solver_outcome(status, msg)
        if out in (None, CertStatus.INACCURATE) and self.var.value is not None:
            return float(self.var.value), t, out, msg
        return None, t, out, msg

    def certify(self, level: float) -> tuple[CertStatus, Array | None, Check | None, float, str]:
        self.level.value = level
        status, t, msg = solve_lmi(self.cert, self.options)
        out, msg = solver_outcome(status, msg)
        if out is not None:
            return out, None, None, t, msg
        P = _sym(np.asarray(self.P.value))
        M, size = self.num(P, level)
        chk = _check([(-M, size), (P, float(np.linalg.norm(P, 2)))], P)
        if chk.passed:
            return CertStatus.CERTIFIED, P, chk, t, ""
        return CertStatus.INACCURATE, P, chk, t, (
            f"solution fails the float64 check (min eig {chk.min_eig:.3g})"
        )


def _io_size(s: _ScaledIO, P: Array, level: float) -> float:
    """Sum of the norms of the terms of a KYP-type LMI (for its round-off bound)."""
    return float(
        2 * np.linalg.norm(s.A, 2) * np.linalg.norm(P, 2) + 2 * np.linalg.norm(P @ s.B, 2)
        + 2 * np.linalg.norm(s.C, 2) + 2 * np.linalg.norm(s.D, 2) + 2 * abs(level)
    )


# --------------------------------------------------------------------------- H∞ norm


@with_single_blas_thread
def hinf_norm(
    A: Array, B: Array, C: Array, D: Array, *, options: SolverOptions | None = None
) -> HinfNorm:
    """The H∞ norm of ``G(s) = C (sI − A)⁻¹ B + D`` by the bounded-real lemma.

    On the scaled system, first minimizes ``γ`` subject to
    ``[[ÂᵀP + PÂ, PB̂, Ĉᵀ], [B̂ᵀP, −γI, D̂ᵀ], [Ĉ, D̂, −γI]] ⪯ 0``, ``P ⪰ 0``; then certifies
    ``γ + δ max(γ, 1)`` for the smallest ``δ`` of ``1e-8 … 1e-4`` for which a strictly feasible
    ``P`` passes the float64 check. ``gamma`` is that certified upper bound.

    Parameters
    ----------
    A, B, C, D
        The realization (n × n, n × m, p × n, p × m), SI units.
    options
        Solver settings.

    Returns
    -------
    HinfNorm
        ``INFEASIBLE`` with ``gamma = inf`` when ``A`` is not Hurwitz (the norm is infinite).
    """
    import cvxpy as cp

    A, B, C, D = _io_check(A, B, C, D, square=False)
    opts = options or SolverOptions()
    s = _scale_io(A, B, C, D, _sigma_max)
    sc = _scaling(s.T, s.omega0, s.gain, s.beta)
    lower = max(s.peak, float(np.linalg.norm(D, 2)))
    sa = _spectral_abscissa(A)
    if sa >= 0:
        return HinfNorm(
            CertStatus.INFEASIBLE, math.inf, lower, None, None, sc, SOLVER, 0.0,
            f"A is not Hurwitz (spectral abscissa {sa:.6g} 1/s): the H∞ norm is infinite",
        )
    n, m, p = A.shape[0], B.shape[1], C.shape[0]

    def expr(P, g):
        return cp.bmat([
            [s.A.T @ P + P @ s.A, P @ s.B, s.C.T],
            [s.B.T @ P, -g * np.eye(m), s.D.T],
            [s.C, s.D, -g * np.eye(p)],
        ])

    def num(P: Array, g: float) -> tuple[Array, float]:
        M = np.block([
            [s.A.T @ P + P @ s.A, P @ s.B, s.C.T],
            [s.B.T @ P, -g * np.eye(m), s.D.T],
            [s.C, s.D, -g * np.eye(p)],
        ])
        return M, _io_size(s, P, g)

    lmi = _LevelLMI(n, n + m + p, expr, num, "min", opts)
    g0, total, out, msg = lmi.estimate()
    if g0 is None:
        return HinfNorm(out or CertStatus.FAILED, math.nan, lower, None, None, sc, SOLVER, total, msg)
    g0 = max(g0, lower / s.gain)
    unit = max(g0, 1.0)
    last = (CertStatus.INACCURATE, "no level certified")
    for d in _LEVELS:
        st, P, chk, t, msg = lmi.certify(g0 + d * unit)
        total += t
        if st is CertStatus.CERTIFIED:
            Porig = _unscale(P, s.T, s.gain / (s.omega0 * s.beta**2))
            return HinfNorm(
                st, (g0 + d * unit) * s.gain, lower, Porig, chk, sc, SOLVER, total,
                f"certified {d * unit / g0 if g0 > 0 else math.inf:.1e} (relative) above "
                "the solver's optimum",
            )
        last = (st, msg)
    return HinfNorm(last[0], math.nan, lower, None, None, sc, SOLVER, total, last[1])


# --------------------------------------------------------------------------- passivity


def _popov_crossings(s: _ScaledIO, nu: float) -> NDArray[np.float64]:
    """Scaled frequencies ω ≥ 0 where ``G + Gᴴ − 2νI`` is singular (Hamiltonian test)."""
    Rm = s.D + s.D.T - 2 * nu * np.eye(s.D.shape[0])
    Ri = np.linalg.inv(Rm)
    Af = s.A - s.B @ Ri @ s.C
    H = np.block([[Af, -s.B @ Ri @ s.B.T], [s.C.T @ Ri @ s.C, -Af.T]])
    ev = np.linalg.eigvals(H)
    scale = max(1.0, float(np.max(np.abs(ev))))
    on_axis = ev[np.abs(ev.real) <= 1e-7 * scale]
    return np.unique(np.abs(on_axis.imag))


def _witness(s: _ScaledIO, nu: float) -> tuple[float, float] | None:
    """A scaled frequency where ``λ_min(He G)/2`` is negative, and that value (scaled).

    ``λ_min`` crosses ``ν/2`` at the imaginary eigenvalues of the Popov function's
    Hamiltonian; between consecutive crossings it is minimized (bounded Brent), and the pole
    magnitudes are tried as well.
    """
    from scipy.optimize import minimize_scalar

    def f(w: float) -> float:
        try:
            return _herm_min(_response(s.A, s.B, s.C, s.D, w))
        except np.linalg.LinAlgError:
            return math.inf

    vals = [(float(w), f(float(w))) for w in np.abs(np.linalg.eigvals(s.A))]
    w = np.zeros(1)
    if nu < 0:
        try:
            w = np.r_[0.0, _popov_crossings(s, 0.5 * nu)]
        except np.linalg.LinAlgError:
            pass
    for a, b in zip(w[:-1], w[1:]):
        res = minimize_scalar(f, bounds=(float(a), float(b)), method="bounded",
                              options={"xatol": 1e-10 * float(b)})
        vals.append((float(res.x), float(res.fun)))
    best = min(vals, key=lambda x: x[1])
    return best if best[1] < 0 else None


def _spr_lossless_feedthrough(s: _ScaledIO, opts: SolverOptions):
    """Strict positive realness when ``D + Dᵀ = 0``: ``P ≻ 0``, ``ÂᵀP + PÂ ≺ 0``, ``PB̂ = Ĉᵀ``.

    The equality holds only to round-off; with ``Q = −(ÂᵀP + PÂ)`` and ``r = PB̂ − Ĉᵀ`` the
    KYP matrix ``[[Q, −r], [−rᵀ, −2ν]]`` is positive definite for every
    ``ν < −‖r‖² / (2 λ_min(Q))``, so the certified index is ``−2 (‖r‖ + δr)² / (λ_min(Q) − δQ)``
    with the round-off bounds ``δ``: a tiny negative number.
    """
    import cvxpy as cp

    n = s.A.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    sv = cp.Variable()
    L = s.A.T @ P + P @ s.A
    prob = cp.Problem(
        cp.Maximize(sv),
        [P - sv * np.eye(n) >> 0, -L - sv * np.eye(n) >> 0, P @ s.B == s.C.T, sv <= 1],
    )
    status, t, msg = solve_lmi(prob, opts)
    out, msg = solver_outcome(status, msg)
    if out is not None:
        return None, t
    Pv = _sym(np.asarray(P.value))
    Q = -(s.A.T @ Pv + Pv @ s.A)
    nP = float(np.linalg.norm(Pv, 2))
    r = Pv @ s.B - s.C.T
    size_Q = 2 * float(np.linalg.norm(s.A, 2)) * nP
    chk = _check([(Q, size_Q), (Pv, nP)], Pv)
    if not chk.passed:
        return None, t
    dr = 10 * n * _EPS * (nP * float(np.linalg.norm(s.B, 2)) + float(np.linalg.norm(s.C, 2)))
    rho = float(np.linalg.norm(r, 2)) + dr
    nu = -2 * rho**2 / (chk.min_eig - chk.tolerance)
    return (nu, Pv, chk), t


def _kyp_lmi(s: _ScaledIO, opts: SolverOptions) -> _LevelLMI:
    """The positive-real LMI of the scaled system, its level ``ν`` to maximize."""
    import cvxpy as cp

    n, m = s.B.shape

    def expr(P, nu):
        return cp.bmat([
            [s.A.T @ P + P @ s.A, P @ s.B - s.C.T],
            [s.B.T @ P - s.C, -(s.D + s.D.T) + 2 * nu * np.eye(m)],
        ])

    def num(P: Array, nu: float) -> tuple[Array, float]:
        M = np.block([
            [s.A.T @ P + P @ s.A, P @ s.B - s.C.T],
            [s.B.T @ P - s.C, -(s.D + s.D.T) + 2 * nu * np.eye(m)],
        ])
        return M, _io_size(s, P, nu)

    return _LevelLMI(n, n + m, expr, num, "max", opts)


@with_single_blas_thread
def positive_real(
    A: Array,
    B: Array,
    C: Array,
    D: Array,
    *,
    rtol: float = 1e-4,
    options: SolverOptions | None = None,
) -> Passivity:
    """Passivity of the square transfer ``G(s) = C (sI − A)⁻¹ B + D`` (KYP lemma).

    With ``A`` Hurwitz, ``G`` is passive when ``ν* = min_ω λ_min((G + Gᴴ)/2) ≥ 0``, and
    ``ν*`` is the largest ``ν`` with ``[[AᵀP + PA, PB − Cᵀ], [BᵀP − C, −(D + Dᵀ) + 2νI]] ⪯ 0``,
    ``P ⪰ 0``. On the scaled system: the strictly-positive-real form first where
    ``D + Dᵀ = 0``; otherwise the optimal ``ν``, then ``ν − δ`` (``δ`` from ``1e-8`` up to
    ``rtol/2``) certified in float64, a lower bound ``index``; ``index ≥ −tol`` is passive,
    otherwise a witness frequency shows it is not (``docs/lmi.md``).

    Parameters
    ----------
    A, B, C, D
        A realization with as many inputs as outputs (an impedance or admittance), SI.
    rtol
        ``tol = rtol × max|G|`` at the sample frequencies (0 and the pole magnitudes). A port
        whose ``Re G`` touches zero (an admittance with a spring to ground at ``ω = 0``, a
        mass at ``ω → ∞``) has no strict certificate at ``ν = 0``; it is certified at
        ``ν ≥ −tol``, i.e. passive once a series element of admittance ``tol`` is added.
    options
        Solver settings.

    Returns
    -------
    Passivity
        ``CERTIFIED`` (passive), ``INFEASIBLE`` (not passive: a witness, or ``A`` unstable),
        ``INACCURATE`` or ``FAILED``. A pole on the imaginary axis is outside the strict
        lemma: ``FAILED`` with a message.
    """

    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise RequestError(f"rtol must be in (0, 1), got {rtol!r}")
    A, B, C, D = _io_check(A, B, C, D, square=True)
    opts = options or SolverOptions()
    s = _scale_io(A, B, C, D, lambda G: float(np.max(np.abs(G))))
    sc = _scaling(s.T, s.omega0, s.gain, s.beta)
    tol = rtol * (s.peak if s.peak > 0 else s.gain)

    def result(status, index, P=None, chk=None, t=0.0, msg="", wit=None) -> Passivity:
        Porig = _unscale(P, s.T, s.gain / (s.omega0 * s.beta**2)) if P is not None else None
        wf, wv = (wit[0] * s.omega0, wit[1] * s.gain) if wit else (None, None)
        return Passivity(status, index, tol, wf, wv, Porig, chk, sc, SOLVER, t, msg)

    sa = _spectral_abscissa(A)
    sa_tol = 1e-10 * s.omega0
    if sa > sa_tol:
        return result(CertStatus.INFEASIBLE, -math.inf,
                      msg=f"A is unstable (spectral abscissa {sa:.6g} 1/s): not passive")
    if sa >= -sa_tol:
        return result(CertStatus.FAILED, math.nan, msg=(
            f"a pole on the imaginary axis (spectral abscissa {sa:.3g} 1/s): the strict "
            "positive-real lemma does not apply"
        ))
    total = 0.0
    if not np.any(s.D + s.D.T):
        spr, t = _spr_lossless_feedthrough(s, opts)
        total += t
        if spr is not None and spr[0] * s.gain >= -tol:
            nu, P, chk = spr
            return result(CertStatus.CERTIFIED, nu * s.gain, P, chk, total,
                          "strictly positive real (PB = Cᵀ to round-off)")
    lmi = _kyp_lmi(s, opts)
    nu0, t, out, msg = lmi.estimate()
    total += t
    if nu0 is None:
        return result(out or CertStatus.FAILED, math.nan, t=total, msg=msg)
    last = (CertStatus.INACCURATE, "no level certified")
    unit = max(s.peak / s.gain, abs(nu0))
    for d in sorted({min(d, 0.5 * rtol) for d in _LEVELS}):
        level = nu0 - d * unit
        st, P, chk, t, msg = lmi.certify(level)
        total += t
        if st is not CertStatus.CERTIFIED:
            last = (st, msg)
            continue
        if level * s.gain >= -tol:
            return result(CertStatus.CERTIFIED, level * s.gain, P, chk, total, "passive")
        wit = _witness(s, level)
        if wit is None:
            return result(CertStatus.INACCURATE, level * s.gain, P, chk, total,
                          "the certified index is negative but no frequency with G + Gᴴ ⋡ 0 "
                          "was found")
        return result(CertStatus.INFEASIBLE, level * s.gain, P, chk, total, "not passive", wit)
    return result(last[0], math.nan, t=total, msg=last[1])
