"""The scaled LMI problem of the ``lmi`` method, its float64 check and an independent H∞ norm.

:class:`Problem` holds the closed loop's ``(A, B, C, D)`` affine in ``θ`` on the balanced,
time-scaled system the LMIs are posed on (:func:`scaled_problem`; ``docs/lmi_design.md``,
"Scaling"), as :class:`~teleop_design.models.affine.Affine` keyed by the variable index
``j`` (a term for every ``j``, zeros kept). :func:`certified` checks a solver's point in
float64; :func:`hinf` computes the H∞ norm without any LMI solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...analysis.lmi import SolverOptions, power_of_two, state_scaling
from ...analysis.poles import eigvals_scaled
from ...models.affine import Affine
from .results import LmiScaling
from .setup import ThetaData

__all__ = ["Problem", "scaled_problem", "theta", "sym", "root", "nsd", "certified",
           "abscissa", "sigma_max", "hinf"]

Array = NDArray[np.float64]


def theta(th: Array) -> dict[int, float]:
    """``θ`` as the values of :class:`~teleop_design.models.affine.Affine`'s parameters."""
    return {j: float(t) for j, t in enumerate(th)}


@dataclass(frozen=True)
class Problem:
    """The scaled problem: ``Â(θ), B̂(θ), Ĉ(θ), D̂(θ)``, the scaled decay rate ``α̂ = α/ω0``,
    the margin ``ε`` and the solver's settings."""

    A: Affine
    B: Affine
    C: Affine
    D: Affine
    alpha_hat: float
    eps: float
    options: SolverOptions

    @property
    def n(self) -> int:
        return self.A.const.shape[0]

    @property
    def m(self) -> int:
        return self.B.const.shape[1]

    @property
    def p(self) -> int:
        return self.C.const.shape[0]

    @property
    def q(self) -> int:
        return len(self.A.terms)

    def matrices(self, th: Array) -> tuple[Array, Array, Array, Array]:
        """``(Â, B̂, Ĉ, D̂)`` at ``θ``."""
        v = theta(th)
        return self.A.at(v), self.B.at(v), self.C.at(v), self.D.at(v)


def scaled_problem(data: ThetaData, alpha: float, margin: float, opts: SolverOptions
                   ) -> tuple[Problem, LmiScaling]:
    """The problem on the balanced system (``docs/lmi_design.md``, "Scaling"), and the
    change of variables."""
    At0, Atj = data.A
    Bt0, Btj = data.B
    Ct0, Ctj = data.C
    Dt0, Dtj = data.D
    th0 = data.th0
    A_start = data.at(th0)[0]
    T, w0 = state_scaling([A_start] + [M for M in Atj if np.any(M)])
    Ti = 1.0 / T

    def sA(M: Array) -> Array:
        return (M * T[None, :]) * Ti[:, None] / w0

    def sB(M: Array) -> Array:
        return M * Ti[:, None] / w0

    def sC(M: Array) -> Array:
        return M * T[None, :]

    A_s, B_s, C_s, D_s = data.at(th0)
    peak0, _ = hinf(sA(A_s), sB(B_s), sC(C_s), D_s)
    if not math.isfinite(peak0):
        ws = np.r_[0.0, np.abs(np.linalg.eigvals(sA(A_s)))]
        vals = []
        for w in ws:
            try:
                vals.append(sigma_max(sA(A_s), sB(B_s), sC(C_s), D_s, float(w)))
            except np.linalg.LinAlgError:
                pass
        finite = [x for x in vals if math.isfinite(x)]
        peak0 = max(finite) if finite else 1.0
    c = power_of_two(peak0) if peak0 > 0 else 1.0
    nb = float(np.linalg.norm(sB(B_s), 2))
    nc = float(np.linalg.norm(sC(C_s), 2))
    beta = power_of_two(math.sqrt(nb * c / nc)) if nb > 0 and nc > 0 else 1.0

    def scale_all(M0: Array, Mj: list[Array], f) -> Affine:
        return Affine(f(M0), {j: f(M) for j, M in enumerate(Mj)})

    pr = Problem(
        scale_all(At0, Atj, sA),
        scale_all(Bt0, Btj, lambda M: sB(M) / beta),
        scale_all(Ct0, Ctj, lambda M: sC(M) * beta / c),
        scale_all(Dt0, Dtj, lambda M: M / c),
        float(alpha) / w0,
        float(margin),
        opts,
    )
    low, span = data.low, data.span
    scaling = LmiScaling(T.copy(), float(w0), float(c), float(beta), tuple(low.tolist()),
                         tuple(span.tolist()), float(T.max() / T.min()))
    return pr, scaling


def sym(M: Array) -> Array:
    """``(M + Mᵀ)/2``."""
    return 0.5 * (M + M.T)


def _brl(P: Array, A: Array, B: Array, C: Array, D: Array, g: float) -> Array:
    """The bounded-real matrix ``M`` of ``(A, B, C, D)`` at ``(P, γ)``."""
    PA = P @ A
    m, p = B.shape[1], C.shape[0]
    return np.block([
        [PA + PA.T, P @ B, C.T],
        [B.T @ P, -g * np.eye(m), D.T],
        [C, D, -g * np.eye(p)],
    ])


def _exact_margin(pr: Problem, P: Array, th: Array, g: float) -> float:
    """Largest eigenvalue of the exact ``M``, ``Λ`` recentred at ``P`` (``+∞`` unless ``P ≻ 0``).

    With ``S = P^(−1/2)`` the congruences ``diag(S, I, I) M diag(S, I, I)`` and ``S Λ S`` have
    the signs of ``M`` and ``Λ`` and are well scaled; ``M ⪯ −ε diag(P, I, I)`` and
    ``Λ ⪯ −ε P`` (the margins the steps impose) read ``⪯ −ε I`` there.
    """
    w = np.linalg.eigvalsh(sym(P))
    if not w[0] > 0:
        return math.inf
    Si, S = root(P)
    A, B, C, D = pr.matrices(th)
    At, Bt, Ct = Si @ A @ S, Si @ B, C @ S
    M = _brl(np.eye(pr.n), At, Bt, Ct, D, g)
    L = At + At.T + 2 * pr.alpha_hat * np.eye(pr.n)
    return max(float(np.linalg.eigvalsh(sym(M))[-1]), float(np.linalg.eigvalsh(sym(L))[-1]))


_RAISE = (0.0, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4)
"""Relative raises of a solver's ``γ`` tried, in turn, until its point passes the check."""


def certified(pr: Problem, P: Array | None, th: Array, g: float) -> float:
    """The smallest ``γ(1 + δ)``, ``δ`` of ``_RAISE``, at which ``(P, θ)`` passes the float64
    check (:func:`_exact_margin` below ``−ε/2``), or ``+inf``.

    A solver's ``γ`` sits on its constraint, so the check at exactly that ``γ`` is decided
    by the last bits of the solve (and of the BLAS kernel). Raising ``γ`` only deepens the
    bounded-real LMI (its ``−γI`` blocks; by a Schur complement ``M`` is monotone in ``γ``)
    and leaves the decay LMI unchanged, so the certified bound is the solver's plus at most
    ``1e-4`` relative, and a decay constraint that truly fails still fails.
    """
    if P is None or not math.isfinite(g):
        return math.inf
    for d in _RAISE:
        gc = g * (1.0 + d) if g > 0 else g + d
        if _exact_margin(pr, P, th, gc) < -0.5 * pr.eps:
            return gc
    return math.inf


def nsd(X):
    """``X ⪯ 0`` with ``X`` symmetrised for cvxpy."""
    return 0.5 * (X + X.T) << 0


def root(P: Array) -> tuple[Array, Array]:
    """``(P^(1/2), P^(−1/2))`` of a symmetric positive definite ``P``."""
    w, V = np.linalg.eigh(sym(P))
    w = np.maximum(w, np.finfo(float).tiny)
    return (V * np.sqrt(w)) @ V.T, (V / np.sqrt(w)) @ V.T


def abscissa(pr: Problem, th: Array) -> float:
    """Spectral abscissa of ``Â(θ)`` (scaled units)."""
    return float(np.max(eigvals_scaled(pr.A.at(theta(th))).real))


# --------------------------------------------------------------------------- H∞ (independent)


def sigma_max(A: Array, B: Array, C: Array, D: Array, w: float) -> float:
    n = A.shape[0]
    G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
    return float(np.linalg.svd(G, compute_uv=False)[0])


def hinf(A: Array, B: Array, C: Array, D: Array, rtol: float = 1e-9) -> tuple[float, float]:
    """H∞ norm and peak frequency of a (well-scaled) stable realization, no LMI solver.

    The two-step algorithm of Bruinsma and Steinbuch (Systems & Control Letters 14, 1990):
    for a level ``γ`` above the current lower bound, the imaginary eigenvalues ``jω_i`` of the
    Hamiltonian ``H(γ)`` are the frequencies where ``σ_max(G(jω)) = γ``; the largest
    ``σ_max`` at the midpoints of consecutive ``ω_i`` raises the lower bound (quadratic
    convergence); with no imaginary eigenvalue, ``γ`` is an upper bound. Returns the lower
    bound, within ``2 rtol`` (relative) of the norm; ``(inf, nan)`` if ``A`` is not Hurwitz.
    """
    ev = np.linalg.eigvals(A)
    if ev.size and float(np.max(ev.real)) >= 0:
        return math.inf, math.nan
    m, p = B.shape[1], C.shape[0]
    cands = np.unique(np.r_[0.0, np.abs(ev), np.abs(ev.imag)])
    vals = [sigma_max(A, B, C, D, float(w)) for w in cands]
    i = int(np.argmax(vals))
    gl, wp = float(vals[i]), float(cands[i])
    sd = float(np.linalg.svd(D, compute_uv=False)[0]) if D.size else 0.0
    if sd > gl:
        gl, wp = sd, math.inf
    if gl == 0.0:
        return 0.0, 0.0
    for _ in range(60):
        g = (1.0 + 2.0 * rtol) * gl
        R = D.T @ D - g * g * np.eye(m)
        S = D @ D.T - g * g * np.eye(p)
        Ri = np.linalg.inv(R)
        Si = np.linalg.inv(S)
        H = np.block([
            [A - B @ Ri @ D.T @ C, -g * B @ Ri @ B.T],
            [g * C.T @ Si @ C, -A.T + C.T @ D @ Ri @ B.T],
        ])
        lam = np.linalg.eigvals(H)
        scale = max(1.0, float(np.max(np.abs(lam))))
        ws = np.sort(np.abs(lam[np.abs(lam.real) <= 1e-8 * scale].imag))
        if ws.size == 0:
            break
        pts = np.unique(np.r_[0.0, ws])
        mids = 0.5 * (pts[:-1] + pts[1:]) if pts.size > 1 else pts
        new = [(sigma_max(A, B, C, D, float(w)), float(w)) for w in mids]
        best = max(new)
        if best[0] <= gl * (1.0 + rtol):
            break
        gl, wp = best
    return gl, wp


