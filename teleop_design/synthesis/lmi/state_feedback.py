"""The full state-feedback bound beside the ``lmi`` method (``docs/lmi_design.md``, "The
state-feedback bound"): ``min γ`` over ``u = F x`` with the same decay rate and common
Lyapunov matrix, a lower bound on any structured design's certified ``γ``; and the exact
Riccati infimum without the decay constraint, a lower bound on that."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..._threads import with_single_blas_thread
from ...analysis.lmi import (
    CertStatus,
    OutputSpec,
    SolverOptions,
    power_of_two,
    solve_lmi,
    solver_outcome,
    state_scaling,
)
from ...analysis.lmi.loops import port_selection
from ...analysis.poles import eigvals_scaled
from ...errors import RequestError
from ...models.closed_loop import LoopPlant, close_loop
from .problem import hinf, nsd, root, sym
from .results import StateFeedbackBound
from .setup import check_alpha, control_weights

__all__ = ["state_feedback_bound"]

Array = NDArray[np.float64]

_X_MIN = 1e-12
"""``X ⪰ _X_MIN I`` in the state-feedback LMI (scaled): a structured ``P`` maps into it
(``X = P⁻¹``) unless ``P`` has an eigenvalue above ``1e12``, far beyond any seen (``γ ≈ 1``)."""


def _sf_riccati(A: Array, Bu: Array, Bw: Array, C: Array, Du: Array
                ) -> tuple[float, Array] | None:
    """Infimum of ``‖T_zw‖∞`` over state feedback (no decay constraint), and the Riccati
    solution at 1.001 times it; ``None`` unless ``DuᵀDu ≻ 0`` and the bisection brackets it.

    ``γ`` is achievable iff the Riccati equation ``ÃᵀP + PÃ + P(Bw Bwᵀ/γ² − Bu R⁻¹ Buᵀ)P + Q̃ = 0``
    (``R = DuᵀDu``, ``S = CᵀDu``, ``Ã = A − Bu R⁻¹ Sᵀ``, ``Q̃ = CᵀC − S R⁻¹ Sᵀ``) has a stabilising
    solution ``P ⪰ 0`` (Doyle, Glover, Khargonekar and Francis, IEEE TAC 34(8), 1989, the
    full-information case): its Hamiltonian has no imaginary eigenvalue and its stable
    subspace a graph. Bisection on ``log γ`` to ``1e-7`` relative.
    """
    n = A.shape[0]
    Rm = Du.T @ Du
    if Rm.size == 0 or np.linalg.eigvalsh(sym(Rm))[0] <= 1e-12 * max(1.0, float(np.abs(Rm).max())):
        return None
    Ri = np.linalg.inv(Rm)
    S = C.T @ Du
    At = A - Bu @ Ri @ S.T
    Qt = sym(C.T @ C - S @ Ri @ S.T)
    G = Bu @ Ri @ Bu.T

    def solution(g: float) -> Array | None:
        H = np.block([[At, -(G - Bw @ Bw.T / g**2)], [-Qt, -At.T]])
        ev, V = np.linalg.eig(H)
        scale = max(1.0, float(np.max(np.abs(ev))))
        if np.any(np.abs(ev.real) <= 1e-10 * scale) or np.sum(ev.real < 0) != n:
            return None
        V1, V2 = V[:n, ev.real < 0], V[n:, ev.real < 0]
        if np.linalg.cond(V1) > 1e12:
            return None
        P = sym(np.real(V2 @ np.linalg.inv(V1)))
        w = np.linalg.eigvalsh(P)
        return P if w[0] >= -1e-8 * max(1.0, float(np.abs(w).max())) else None

    hi = max(float(np.linalg.norm(C, 2)), 1e-300)
    for _ in range(200):
        if solution(hi) is not None:
            break
        hi *= 4.0
    else:
        return None
    lo = hi
    for _ in range(200):
        lo /= 4.0
        if solution(lo) is None:
            break
    else:
        return None
    while hi / lo > 1 + 1e-7:
        mid = math.sqrt(lo * hi)
        if solution(mid) is None:
            lo = mid
        else:
            hi = mid
    P = solution(hi * 1.001)
    return (hi, P) if P is not None else None


def _sf_lmi(Ah: Array, Buh: Array, Bwh: Array, Czh: Array, Dzuh: Array, Dzwh: Array,
            full_info: bool, ah: float, eps: float, R: Array, options: SolverOptions):
    """The state-feedback LMI in coordinates ``z = R⁻¹ x`` (``X̃ = R⁻¹ X R⁻ᵀ``).

    Returns ``(status, X, Y, G, γ, solve time, message)`` with ``X``, ``Y = F X`` mapped back
    to the scaled coordinates (``X = R X̃ Rᵀ``, ``Y = Ỹ Rᵀ``).
    """
    import cvxpy as cp

    Ri = np.linalg.inv(R)
    At, But, Bwt, Czt = Ri @ Ah @ R, Ri @ Buh, Ri @ Bwh, Czh @ R
    n, mu = But.shape
    m, p = Bwt.shape[1], Czt.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((mu, n))
    g = cp.Variable()
    AX = At @ X + But @ Y
    Bcl, Dcl, G = Bwt, Dzwh, None
    if full_info:
        G = cp.Variable((mu, m))  # u = F x + G w
        Bcl = Bwt + But @ G
        Dcl = Dzwh + Dzuh @ G
    CX = Czt @ X + Dzuh @ Y
    # Margins ε diag(X, I, I) and ε X: what the structured margins become under X = P⁻¹.
    M = cp.bmat([
        [AX + AX.T + eps * X, Bcl, CX.T],
        [Bcl.T, -(g - eps) * np.eye(m), Dcl.T],
        [CX, Dcl, -(g - eps) * np.eye(p)],
    ])
    L = AX + AX.T + (2 * ah + eps) * X
    Xmin = _X_MIN * (Ri @ Ri.T)
    cons = [nsd(M), nsd(L), X >> Xmin]
    prob = cp.Problem(cp.Minimize(g), cons)
    status, t, msg = solve_lmi(prob, options)
    out, msg = solver_outcome(status, msg)
    if out not in (None, CertStatus.INACCURATE) or X.value is None or g.value is None:
        return out or CertStatus.FAILED, None, None, None, math.nan, t, msg
    Xv = R @ sym(np.asarray(X.value, float)) @ R.T
    Yv = np.asarray(Y.value, float) @ R.T
    Gv = None if G is None else np.asarray(G.value, float)
    return out, sym(Xv), Yv, Gv, float(g.value), t, msg




@with_single_blas_thread
def state_feedback_bound(
    plant: LoopPlant,
    alpha: float,
    *,
    inputs: Sequence[str],
    outputs: Sequence[OutputSpec],
    control_weight: float | Sequence[float] = 0.0,
    output_scale: float | None = None,
    margin: float = 1e-7,
    options: SolverOptions | None = None,
) -> StateFeedbackBound:
    """``min γ`` over static full state feedback ``u = F x`` with every pole left of ``−alpha``.

    The LMI, in ``X = P⁻¹ ≻ 0`` and ``Y = F X``, with the margins the structured ones become
    under ``X = P⁻¹``::

        [[He(A X + Bu Y), Bw, (Cz X + Dzu Y)ᵀ], [·, −γI, Dzwᵀ], [·, ·, −γI]] ⪯ −ε diag(X, I, I)
        He(A X + Bu Y) + 2 alpha X ⪯ −ε X

    (with ``u = F x + G w`` instead when the measurements see ``w`` directly, so that static
    output feedback stays a special case). The optimum is a lower bound on the structured
    bound of :func:`~teleop_design.synthesis.lmi.lmi_design` (``docs/lmi_design.md``). Posed on
    a balanced, time-scaled system (its own diagonal similarity, powers of two) and solved
    twice: first in coordinates where the Riccati solution of the regular problem
    (``riccati_gamma``) is the identity, then recentred at the first solution, the transfer
    rescaled near the optimum.

    Parameters
    ----------
    plant
        The open loop; ``plant.inputs``/``plant.outputs`` name ``inputs``/``outputs``.
    alpha
        Decay rate, 1/s.
    inputs, outputs
        As for :func:`~teleop_design.synthesis.lmi.lmi_design`.
    control_weight
        ``ρ``: the outputs ``ρ u`` are added (output unit per control unit), as in
        :func:`~teleop_design.synthesis.lmi.lmi_design`.
    output_scale
        Scale of the transfer in the LMI (output unit per input unit; default: a power of two
        near the open loop's H∞ norm, or its peak). ``lmi_design`` passes its own.
    margin
        ``ε`` of the strict inequalities, scaled units.
    options
        Clarabel settings.
    """

    check_alpha(alpha)
    if not isinstance(plant, LoopPlant):
        raise RequestError(f"plant must be a LoopPlant, got {plant!r}", key="plant")
    opts = options or SolverOptions(tol=1e-9)
    d = _sf_data(plant, float(alpha), inputs, outputs, control_weight, output_scale)
    best, total, out, msg = _sf_solve(d, _sf_start(d), margin, opts)
    if best is None:
        why = msg or "no solution"
        if not np.any(d.Dzu):
            why += (" (no control weight: the problem is singular, its infimum approached only "
                    "with unbounded gains)")
        return StateFeedbackBound(out or CertStatus.FAILED, math.nan, None, math.nan, math.nan,
                                  total, why, d.gamma_ric)
    return _sf_witness(d, best, total, alpha)


@dataclass(frozen=True)
class _SfData:
    """The state-feedback problem on its balanced, time-scaled system (``h``: scaled)."""

    Ah: Array
    Buh: Array
    Bwh: Array
    Czh: Array
    Dzuh: Array
    Dzwh: Array
    Dzu: Array
    """The (weighted) feedthrough from the controls, SI: zero without a control weight."""
    full_info: bool
    ah: float
    N: Array
    Ti: Array
    w0: float
    c: float
    beta: float
    ric: tuple[float, Array] | None

    @property
    def gamma_ric(self) -> float | None:
        return self.ric[0] if self.ric is not None else None


def _sf_data(plant: LoopPlant, alpha: float, inputs: Sequence[str],
             outputs: Sequence[OutputSpec], control_weight: float | Sequence[float],
             output_scale: float | None) -> _SfData:
    loop = close_loop(plant, {})
    cols, W = port_selection(loop, inputs, outputs)
    A, Bu = plant.A, plant.Bu
    Bw = plant.Bw[:, cols]
    Cz, Dzu, Dzw = W @ plant.Cz, W @ plant.Dzu, (W @ plant.Dzw)[:, cols]
    rho = control_weights(control_weight, plant)
    if np.any(rho):
        Wu = np.diag(rho)[rho != 0]
        Cz = np.vstack([Cz, np.zeros((Wu.shape[0], Cz.shape[1]))])
        Dzu = np.vstack([Dzu, Wu])
        Dzw = np.vstack([Dzw, np.zeros((Wu.shape[0], Dzw.shape[1]))])
    Dyw = plant.Dyw[:, cols]
    n, mu = Bu.shape
    # Its own balancing (the optimal loop is unlike any structured one) and time scale.
    T, w0 = state_scaling([A] + [Bu @ K @ plant.Cy for K in plant.structure.values()])
    Ti = 1.0 / T
    Ah = (A * T[None, :]) * Ti[:, None] / w0
    Bw0 = Bw * Ti[:, None] / w0
    Cz0 = Cz * T[None, :]
    Buh0 = Bu * Ti[:, None] / w0
    N = np.array([power_of_two(1.0 / float(np.linalg.norm(Buh0[:, i]))) if np.any(Buh0[:, i]) else 1.0
                  for i in range(mu)])
    Buh = Buh0 * N[None, :]
    Dzu0 = Dzu * N[None, :]
    full_info = bool(np.any(Dyw))
    ric = None if full_info or np.any(Dzw) else _sf_riccati(Ah, Buh, Bw0, Cz0, Dzu0)
    # Output scale: near the optimum (the Riccati infimum) where known, never above the
    # structured design's (the margins then stay implied by the structured ones).
    if ric is not None:
        c = power_of_two(ric[0])
        if output_scale is not None:
            c = min(c, float(output_scale))
    elif output_scale is not None:
        c = float(output_scale)
    else:
        peak, _ = hinf(Ah, Bw0, Cz0, Dzw)
        c = power_of_two(peak) if math.isfinite(peak) and peak > 0 else 1.0
    nb, nc = float(np.linalg.norm(Bw0, 2)), float(np.linalg.norm(Cz0, 2))
    beta = power_of_two(math.sqrt(nb * c / nc)) if nb > 0 and nc > 0 else 1.0
    Bwh, Czh, Dzuh, Dzwh = Bw0 / beta, Cz0 * beta / c, Dzu0 * beta / c, Dzw / c
    ah = float(alpha) / w0
    return _SfData(Ah, Buh, Bwh, Czh, Dzuh, Dzwh, Dzu, full_info, ah, N, Ti, w0, c, beta, ric)


def _sf_start(d: _SfData) -> Array:
    """``R`` of the first coordinates ``x = R z``: the Riccati solution ``P_s`` at 1.001 ×
    its infimum, as the LMI's ``P``: ``P = β² P_s / (c γ)`` (the bounded-real lemma in this
    scaling), ``X = P⁻¹``, ``R = X^(1/2)``; the identity without it."""
    n = d.Ah.shape[0]
    R = np.eye(n)
    if d.ric is not None:
        g_lev, Ps = d.ric[0] * 1.001, d.ric[1]
        Ps = Ps + 1e-6 * float(np.linalg.norm(Ps, 2)) * np.eye(n)  # definite (unobservable modes)
        R, _ = root(np.linalg.inv(d.beta**2 / (d.c * g_lev) * Ps))
    return R


def _sf_solve(d: _SfData, R: Array, margin: float, opts: SolverOptions):
    """The two solves: ``(best or None, solver time, last status, last message)`` with
    ``best = (status, X, Y, G, γ, message, k)``, ``k`` the output rescaling of its pass."""
    total = 0.0
    best = None
    k = 1.0  # output rescaling of the pass (c / c_pass)
    loose = replace(opts, tol=max(opts.tol, 1e-7))
    for _ in range(2):
        # The second solve is recentred at the first X and its output rescaled to the first
        # γ (never above c: the margins then stay implied by the structured ones).
        for o in (opts, loose):  # a failed solve is retried with a looser tolerance
            out, Xv, Yv, Gv, gv, t, msg = _sf_lmi(d.Ah, d.Buh, d.Bwh, k * d.Czh, k * d.Dzuh,
                                                   k * d.Dzwh, d.full_info, d.ah, margin, R, o)
            total += t
            if Xv is not None:
                break
        if Xv is None or not np.all(np.linalg.eigvalsh(Xv) > 0) or not gv > 0:
            break
        best = (out, Xv, Yv, Gv, gv, msg, k)
        k_new = k / min(1.0, power_of_two(gv))
        R, _ = root(Xv * (k / k_new))  # outputs × k_new/k take X to X k/k_new
        k = k_new
    return best, total, out, msg


def _sf_witness(d: _SfData, best, total: float, alpha: float) -> StateFeedbackBound:
    """The bound with its witness ``F`` checked directly (its poles and its H∞ norm: ``X``
    is far too ill-conditioned at the optimum for a float64 check of the LMI through
    ``P = X⁻¹``)."""
    out, Xv, Yv, Gv, gv, msg, k = best
    Czh, Dzuh, Dzwh, c = k * d.Czh, k * d.Dzuh, k * d.Dzwh, d.c / k
    Buh, Bwh = d.Buh, d.Bwh
    Fh = np.linalg.solve(Xv, Yv.T).T
    F = (d.N[:, None] * Fh) * d.Ti[None, :]
    Acl = d.Ah + Buh @ Fh
    Bcl = Bwh if Gv is None else Bwh + Buh @ Gv
    Dcl = Dzwh if Gv is None else Dzwh + Dzuh @ Gv
    Ccl = Czh + Dzuh @ Fh
    nrm, _ = hinf(Acl, Bcl, Ccl, Dcl)
    dec = -float(np.max(eigvals_scaled(Acl).real)) * d.w0
    ok = dec > alpha and nrm <= gv * (1 + 1e-6)
    # CERTIFIED: the witness F meets the decay rate and the bound gamma, evaluated directly.
    st = CertStatus.CERTIFIED if ok else CertStatus.INACCURATE
    notes = [] if ok else [
        f"the witness F has decay rate {dec:.6g} 1/s and H∞ norm {nrm * c:.6g} against gamma "
        f"{gv * c:.6g}"
    ]
    if msg:
        notes.append(msg)
    if not np.any(d.Dzu):
        notes.append("no control weight: the problem is singular (its infimum, 0, is approached "
                     "only with unbounded gains), so gamma reflects the LMI margins")
    return StateFeedbackBound(st, gv * c, F, nrm * c, dec, total, "; ".join(notes), d.gamma_ric)
