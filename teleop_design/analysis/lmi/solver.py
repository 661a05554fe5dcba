"""The LMI plumbing every certificate shares: solver settings and outcomes, the
power-of-two state scaling, the solve with its fallbacks, and the float64 check of a returned
solution (``docs/lmi.md``).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from ...errors import RequestError
from ..poles import eigvals_scaled

__all__ = [
    "SOLVER", "CertStatus", "SolverOptions", "Scaling", "Check", "power_of_two",
    "state_scaling", "solve_lmi", "solver_outcome",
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


def _unscale(Ph: Array, T: Array, factor: float = 1.0) -> Array:
    """``factor · T⁻¹ P̂ T⁻¹``: a scaled Lyapunov matrix in the original coordinates."""
    return factor * Ph / T[:, None] / T[None, :]
