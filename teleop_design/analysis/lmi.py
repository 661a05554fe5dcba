"""LMI certificates of stability and performance, solved with cvxpy and Clarabel.

Four certificates, each a semidefinite program whose solution is checked again in float64:

- decay rate: ``P ≻ 0`` with ``AᵀP + PA + 2αP ≺ 0`` proves every pole has ``Re s < −α``
  (Lyapunov); such a ``P`` exists exactly for ``α`` below minus the spectral abscissa, and
  is then had from the Lyapunov equation (no SDP), so the largest certified ``α`` is taken a
  relative ``1e-8 … rtol`` below the exact rate (an SDP bisection is the fallback);
- H∞ norm: the bounded-real lemma ``[[AᵀP + PA, PB, Cᵀ], [BᵀP, −γI, Dᵀ], [C, D, −γI]] ≺ 0``
  with ``P ≻ 0`` proves ``‖G‖∞ < γ``; the smallest ``γ`` is the norm;
- passivity: the positive-real (Kalman–Yakubovich–Popov) lemma
  ``[[AᵀP + PA, PB − Cᵀ], [BᵀP − C, −(D + Dᵀ) + 2νI]] ⪯ 0`` with ``P ≻ 0`` proves
  ``G(jω) + G(jω)ᴴ ⪰ 2νI`` at every frequency; the system is passive when the largest ``ν``
  is ``≥ 0``;
- delay: a Jensen-inequality Lyapunov–Krasovskii functional for
  ``dx/dt = A x + Σ_k A_k x(t − τ_k)``, written on the delayed signals ``y_k = C_k x`` of the
  factorization ``A_k = B_k C_k``:
  ``V = xᵀPx + Σ_k ∫_{t−τ_k}^t y_kᵀQ_k y_k + Σ_k τ_k ∫_{−τ_k}^0 ∫_{t+θ}^t ẏ_kᵀR_k ẏ_k``
  (E. Fridman, *Introduction to Time-Delay Systems*, Birkhäuser 2014, ch. 3; K. Gu,
  V. Kharitonov, J. Chen, *Stability of Time-Delay Systems*, 2003). It proves stability for
  every delay in ``[0, τ]``: the condition is monotone in ``τ`` (a solution at ``τ`` gives one
  at ``τ' < τ`` with ``R_k (τ/τ')²``). Weighing only the delayed signals, not the whole state,
  keeps the teleoperator's fast electrical modes out of the ``ẏᵀRẏ`` term.

Scaling. The teleoperator's states mix amperes, metres and metres per second and its poles
span 1 to 5000 rad/s, so every LMI is posed on a scaled system: a diagonal similarity
``x = T z`` from Osborne balancing, time in units of ``1/ω0`` with ``ω0`` the spectral radius,
and the transfer divided by an estimate of its peak. Every scale factor is a power of two, so
the scaled matrices represent the original ones exactly. Strict LMIs are posed as margins:
the solver maximizes the smallest eigenvalue ``s`` of every matrix required definite, at a
fixed rate, delay or level (an optimal level ``γ`` or ``ν`` is first estimated, then certified
a relative ``1e-8 … 1e-4`` beyond it). A result is ``CERTIFIED`` only if the returned matrices
satisfy the strict inequalities when evaluated again in float64 beyond a round-off bound;
congruence with the exact scaling carries them to the original coordinates. Each solve builds
a fresh Clarabel instance (``warm_start=False``): reusing one made results depend on the order
of the solves. Where Clarabel fails, the solve is retried with more regularization, then
with SCS (``solve_lmi``); whichever solved it, the float64 check decides.

Solver trouble is an outcome, not an exception: an inaccurate or failed solve gives
``CertStatus.INACCURATE`` or ``CertStatus.FAILED`` with the solver's message.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from .._threads import with_single_blas_thread
from ..errors import RequestError
from ..models.closed_loop import ClosedLoop
from ..params import suggest
from .poles import eigvals_scaled

__all__ = [
    "power_of_two",
    "LYAPUNOV",
    "solve_lmi",
    "solver_outcome",
    "state_scaling",
    "CertStatus",
    "SolverOptions",
    "Scaling",
    "Check",
    "DecayCertificate",
    "DecayRate",
    "HinfNorm",
    "Passivity",
    "DelayCertificate",
    "DelayBound",
    "decay_rate_certificate",
    "max_decay_rate",
    "hinf_norm",
    "positive_real",
    "delay_lk_certificate",
    "delay_lk_bound",
    "loop_ports",
    "loop_decay_rate",
    "loop_hinf_norm",
    "loop_passivity",
    "loop_delay_bound",
]

Array = NDArray[np.float64]
SOLVER = "CLARABEL"
_EPS = float(np.finfo(float).eps)


class CertStatus(Enum):
    """Outcome of an LMI certificate."""

    CERTIFIED = "certified"
    """The solver solved the LMI and its solution passes the float64 check."""
    INFEASIBLE = "infeasible"
    """No certificate exists: the solver's optimal margin is negative, or a direct witness."""
    INACCURATE = "inaccurate"
    """The solver's answer is inaccurate, or its solution fails the float64 check."""
    FAILED = "failed"
    """The solver failed (an exception or a numerical error); see the message."""


@dataclass(frozen=True)
class SolverOptions:
    """Clarabel settings used for every LMI.

    Parameters
    ----------
    tol
        Absolute and relative duality-gap and feasibility tolerance (Clarabel's
        ``tol_gap_abs``, ``tol_gap_rel``, ``tol_feas``), in scaled units.
    max_iter
        Iteration limit of one solve.
    """

    tol: float = 1e-10
    max_iter: int = 300

    def __post_init__(self) -> None:
        if isinstance(self.tol, bool) or not isinstance(self.tol, (int, float)) or not (
            0 < self.tol < 1
        ):
            raise RequestError(f"solver tol must be a number in (0, 1), got {self.tol!r}")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise RequestError(f"solver max_iter must be a positive integer, got {self.max_iter!r}")

    def as_kwargs(self) -> dict[str, float | int]:
        """Keyword arguments for ``cvxpy.Problem.solve`` with Clarabel."""
        return {
            "tol_gap_abs": self.tol,
            "tol_gap_rel": self.tol,
            "tol_feas": self.tol,
            "max_iter": self.max_iter,
        }


@dataclass(frozen=True)
class Scaling:
    """The change of variables an LMI was posed in; every factor is a power of two.

    States ``x = T z`` with ``T = diag(state)``; scaled time ``t' = omega0 t``; the scaled
    realization is ``Â = T⁻¹AT/omega0``, ``B̂ = T⁻¹B/(omega0 io)``, ``Ĉ = C T io/gain``,
    ``D̂ = D/gain`` (so ``Ĝ(s') = G(omega0 s')/gain``).
    """

    state: Array
    """Diagonal of the state similarity ``T`` (each in the state's own unit)."""
    omega0: float
    """Time scale, rad/s (the spectral radius of the balanced matrix, rounded to 2^k)."""
    gain: float
    """Scale of the transfer (its unit), or 1 where the LMI has no input and output."""
    io: float
    """Split of the remaining scale between ``B̂`` and ``Ĉ`` (1 where there are none)."""
    condition: float
    """``max(state) / min(state)``: how unequal the state scales were."""


@dataclass(frozen=True)
class Check:
    """The float64 check of a returned certificate, in the scaled coordinates.

    ``min_eig`` is the smallest eigenvalue over every matrix the certificate requires to be
    positive definite (the negated LMI and the Lyapunov matrices); ``tolerance`` bounds its
    round-off; the check passes when ``min_eig > tolerance``.
    """

    min_eig: float
    tolerance: float
    condition: float
    """Condition number of the scaled Lyapunov matrix ``P``."""

    @property
    def passed(self) -> bool:
        """Whether the strict inequalities hold beyond round-off."""
        return bool(self.min_eig > self.tolerance)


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


# --------------------------------------------------------------------------- scaling


def power_of_two(x: float) -> float:
    """The power of two nearest ``x`` (1 for a non-positive or non-finite ``x``): scalings by
    powers of two change no digit of the matrices they scale."""
    return float(2.0 ** round(math.log2(x))) if x > 0 and math.isfinite(x) else 1.0


def _as_square(A: object, name: str) -> Array:
    M = np.asarray(A, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        raise RequestError(f"{name} must be a non-empty square matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise RequestError(f"{name} has non-finite entries")
    return M


def state_scaling(mats: Sequence[Array]) -> tuple[Array, float]:
    """Balance ``Σ|M|`` (Osborne, powers of two) and time-scale by the spectral radius."""
    M = sum((np.abs(m) for m in mats), np.zeros_like(mats[0]))
    _, (T, _) = sla.matrix_balance(M, permute=False, separate=True)
    T = np.asarray(T, dtype=float)
    total = sum(mats[1:], mats[0].copy())
    Mb = (total * T[None, :]) / T[:, None]
    rho = float(np.max(np.abs(np.linalg.eigvals(Mb))))
    if not rho > 0:
        rho = float(np.linalg.norm(np.hstack([(m * T[None, :]) / T[:, None] for m in mats]), 2))
    return T, power_of_two(rho)


def _scaling(T: Array, omega0: float, gain: float = 1.0, io: float = 1.0) -> Scaling:
    return Scaling(T.copy(), float(omega0), float(gain), float(io), float(T.max() / T.min()))


def _sym(M: Array) -> Array:
    return 0.5 * (M + M.T)


def _check(mats: Sequence[tuple[Array, float]], P: Array) -> Check:
    """Smallest eigenvalue of the matrices required positive definite, and a round-off bound.

    Each entry is ``(F, size)`` with ``size`` the sum of the norms of the terms ``F`` was
    formed from; the bound ``10 N ε size`` covers forming ``F`` and its symmetric eigenvalue
    decomposition (Weyl's inequality).
    """
    min_eig = math.inf
    tol = 0.0
    for F, size in mats:
        N = F.shape[0]
        min_eig = min(min_eig, float(np.linalg.eigvalsh(_sym(F))[0]))
        tol = max(tol, 10.0 * N * _EPS * float(size))
    ev = np.linalg.eigvalsh(_sym(P))
    cond = float(ev[-1] / ev[0]) if ev[0] > 0 else math.inf
    return Check(min_eig, tol, cond)


_FALLBACKS = (
    ("CLARABEL", {"static_regularization_constant": 1e-7}),
    ("SCS", {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 20000}),
)
"""Where Clarabel fails (an exception: its KKT factorization broke down), the same problem
is tried again with ten times Clarabel's static regularization, then with SCS (a first-order
method installed with cvxpy): the KKT systems of an ill-conditioned SDP are near singular,
and which pivots break down depends on the last bits of the BLAS kernel."""


def solve_lmi(prob, options: SolverOptions) -> tuple[str | None, float, str]:
    """Solve with Clarabel, retried (module constant ``_FALLBACKS``) where Clarabel fails.

    Returns ``(cvxpy status or None when every attempt failed, solve time, message)``; the
    message names the fallback that solved it, or every failure.
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    attempts = [("CLARABEL", options.as_kwargs())]
    attempts += [(name, {**(options.as_kwargs() if name == "CLARABEL" else {}), **kw})
                 for name, kw in _FALLBACKS]
    errors = []
    for name, kw in attempts:
        try:
            with warnings.catch_warnings():
                # The inaccuracy is reported as CertStatus.INACCURATE instead.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate",
                                        category=UserWarning)
                prob.solve(solver=name, warm_start=False, **kw)
        except cp.error.SolverError as exc:
            errors.append(f"{name}{' (regularized)' if errors else ''}: {exc}")
            continue
        msg = f"solved by {name} after {'; '.join(errors)}" if errors else ""
        return str(prob.status), time.perf_counter() - t0, msg
    return None, time.perf_counter() - t0, "solver error: " + "; ".join(errors)


def solver_outcome(status: str | None, message: str) -> tuple[CertStatus | None, str]:
    """Map a cvxpy status to an outcome; ``None`` where the solution is to be checked."""
    import cvxpy as cp

    if status is None:
        return CertStatus.FAILED, message
    if status == cp.OPTIMAL:
        return None, message
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return (CertStatus.INFEASIBLE if status == cp.INFEASIBLE else CertStatus.INACCURATE), (
            f"solver status {status}"
        )
    if status in (cp.OPTIMAL_INACCURATE, cp.USER_LIMIT):
        return CertStatus.INACCURATE, f"solver status {status}"
    return CertStatus.FAILED, f"solver status {status}"


def _spectral_abscissa(A: Array) -> float:
    return float(np.max(eigvals_scaled(A).real))


# --------------------------------------------------------------------------- decay rate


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


def _unscale(Ph: Array, T: Array, factor: float = 1.0) -> Array:
    """``factor · T⁻¹ P̂ T⁻¹``: a scaled Lyapunov matrix in the original coordinates."""
    return factor * Ph / T[:, None] / T[None, :]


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


# --------------------------------------------------------------------------- I/O scaling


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
    ``P ⪰ 0``. Steps, on the scaled system:

    1. where ``D + Dᵀ = 0`` (a strictly proper port), the strictly-positive-real form
       ``P ≻ 0``, ``AᵀP + PA ≺ 0``, ``PB = Cᵀ``; success certifies an index within round-off
       of zero;
    2. otherwise, or if that fails, the optimal ``ν`` and then ``ν − δ`` (``δ`` from
       ``1e-8`` up to ``rtol/2``, relative to the transfer's scale) with a strictly
       feasible ``P`` that passes the float64 check: a certified lower bound ``index``;
    3. ``index ≥ −tol`` is passive; otherwise a witness frequency, where ``(G + Gᴴ)/2``
       evaluated directly has a negative eigenvalue, shows it is not.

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
    import cvxpy as cp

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
    n, m = B.shape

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

    lmi = _LevelLMI(n, n + m, expr, num, "max", opts)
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


# --------------------------------------------------------------------------- delays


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


# --------------------------------------------------------------------------- closed loops

OutputSpec = str | Mapping[str, float]
"""An output of a loop by name, or a linear combination ``{name: weight}``."""


def _index(names: list[str], name: str, what: str) -> int:
    if name not in names:
        raise RequestError(
            f"unknown {what} {name!r}{suggest(name, names)} ({what}s: {', '.join(names)})"
        )
    return names.index(name)


def loop_ports(
    loop: ClosedLoop,
    inputs: Sequence[str],
    outputs: Sequence[OutputSpec],
    gains: Mapping[str, float] | None = None,
) -> tuple[Array, Array, Array, Array]:
    """``(A, B, C, D)`` of a delay-free loop from the named inputs to the named outputs.

    Parameters
    ----------
    loop
        The closed loop (``loop.inputs``, ``loop.outputs`` name the signals).
    inputs
        Input names, e.g. ``("F_h",)``.
    outputs
        Output names, or ``{name: weight}`` combinations, e.g.
        ``[{"master.x3": 1.0, "slave.x3": -1.0}]`` for the position error (m).
    gains
        Gain values (default: the loop's nominal gains).

    Raises
    ------
    RequestError
        An unknown name, an empty selection, or a loop with an exact delay.
    """
    if loop.has_delay:
        raise RequestError(
            "the loop has an exact delay; this LMI is for delay-free loops "
            "(use loop_delay_bound, or a 'pade' channel)"
        )
    if not inputs or not outputs:
        raise RequestError("select at least one input and one output")
    r = loop.realize(gains)
    in_names = [s.name for s in loop.inputs]
    out_names = [s.name for s in loop.outputs]
    cols = [_index(in_names, name, "input") for name in inputs]
    W = np.zeros((len(outputs), len(out_names)))
    for i, spec in enumerate(outputs):
        items = {spec: 1.0} if isinstance(spec, str) else dict(spec)
        if not items:
            raise RequestError(f"output {i} is an empty combination")
        for name, w in items.items():
            W[i, _index(out_names, name, "output")] += float(w)
    return r.A, r.B[:, cols], W @ r.C, (W @ r.D)[:, cols]


def _loop_A(loop: ClosedLoop, gains: Mapping[str, float] | None) -> Array:
    if loop.has_delay:
        raise RequestError(
            "the loop has an exact delay; the decay-rate LMI is for delay-free loops "
            "(use loop_delay_bound)"
        )
    return loop.realize(gains).A


@with_single_blas_thread
def loop_decay_rate(
    loop: ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    rtol: float = 1e-4,
    options: SolverOptions | None = None,
) -> DecayRate:
    """:func:`max_decay_rate` of a delay-free closed loop at the given gains."""
    return max_decay_rate(_loop_A(loop, gains), rtol=rtol, options=options)


@with_single_blas_thread
def loop_hinf_norm(
    loop: ClosedLoop,
    inputs: Sequence[str],
    outputs: Sequence[OutputSpec],
    gains: Mapping[str, float] | None = None,
    *,
    options: SolverOptions | None = None,
) -> HinfNorm:
    """:func:`hinf_norm` of a loop's transfer from ``inputs`` to ``outputs`` (see
    :func:`loop_ports`), in output units per input unit."""
    return hinf_norm(*loop_ports(loop, inputs, outputs, gains), options=options)


@with_single_blas_thread
def loop_passivity(
    loop: ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    input: str = "F_h",
    output: str = "v_h",
    rtol: float = 1e-4,
    options: SolverOptions | None = None,
) -> Passivity:
    """:func:`positive_real` of a one-port of the loop, by default the operator port's
    admittance ``v_h / F_h`` (m/(N·s)) with the slave as the loop has it (free space unless
    the slave's ``Ke``, ``B6``, ``M6`` say otherwise)."""
    return positive_real(*loop_ports(loop, (input,), (output,), gains), rtol=rtol, options=options)


@with_single_blas_thread
def loop_delay_bound(
    loop: ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    rtol: float = 1e-3,
    options: SolverOptions | None = None,
) -> DelayBound:
    """:func:`delay_lk_bound` of a loop with exact delays.

    The loop's delays keep their ratios: the bound ``tau`` is the largest delay (s), the
    others scaled with it (``ratios`` = each delay over the largest).

    Raises
    ------
    RequestError
        The loop has no exact delay.
    """
    if not loop.has_delay:
        raise RequestError(
            "the loop has no exact delay; give a channel model 'delay' or an extra_delay"
        )
    r = loop.realize(gains)
    taus = [tau for tau, _ in r.delayed]
    top = max(taus)
    return delay_lk_bound(
        r.A, [M for _, M in r.delayed], ratios=[t / top for t in taus], rtol=rtol, options=options
    )
