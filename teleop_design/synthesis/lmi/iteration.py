"""The monotone iteration of the ``lmi`` method (``docs/lmi_design.md``, "The iteration").

A start meeting the decay rate (:func:`decay_start`), a certificate at it
(:func:`start_certificate`), then steps of the Young relaxation (:func:`_step`), each
followed by an extrapolation along the step and a projected-gradient search at fixed
``θ``, every accepted point checked in float64 (:func:`iterate`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from ...analysis.lmi import CertStatus, power_of_two, solve_lmi, solver_outcome
from .problem import Problem, abscissa, certified, nsd, root, sym, theta
from .results import LmiStatus

__all__ = ["Run", "decay_start", "start_certificate", "iterate"]

Array = NDArray[np.float64]

_SIGMA_RANGE = (1e-4, 1e4)
_EXTRAPOLATE = 30
"""Most doublings of a step tried along its direction (each one fixed-``θ`` LMI)."""
_PROX = 1e-3
"""``ρ``, the proximal weight on ``‖ΔP‖_F²`` in recentred coordinates (``γ`` is about 1)."""
_PROX_FIXED = 1e-6
"""``ρ`` of the fixed-``θ`` searches: enough to keep ``P`` from drifting (see :func:`_step`),
too little to hold it where ``γ`` would fall."""
_P_MIN = 1e-6
"""``p_min``: ``P ⪰ p_min I`` (scaled, where ``γ`` is about 1 and ``P`` of order 1) keeps the
certificate definite by a margin; it does not bind at the optima seen (1e-12 to 1e-4 give
the same bounds on the paper's teleoperator)."""

# --------------------------------------------------------------------------- SDP steps


def _young(inner, dPU, W, sigma: float):
    """``[[inner, E ΔP U, Wᵀ], [Uᵀ ΔP Eᵀ, −σ⁻¹I, 0], [W, 0, −σI]]`` (``E`` embeds ``n`` rows).

    With ``ΔN = U W`` (``U`` an orthonormal basis of the columns every ``∂N/∂θ_j`` can
    reach: the actuators' directions), ``He(E ΔP ΔN) = He((Uᵀ ΔP Eᵀ)ᵀ W) ⪯
    σ E ΔP U Uᵀ ΔP Eᵀ + σ⁻¹ Wᵀ W`` (Young), and this matrix ``⪯ 0`` is its Schur complement.
    """
    import cvxpy as cp

    k = inner.shape[0]
    n, r = dPU.shape
    EdPU = dPU if k == n else cp.vstack([dPU, np.zeros((k - n, r))])
    Z = np.zeros((r, r))
    return cp.bmat([
        [inner, EdPU, W.T],
        [EdPU.T, -(1.0 / sigma) * np.eye(r), Z],
        [W, Z, -sigma * np.eye(r)],
    ])


def _basis(mats: Sequence[Array]) -> Array:
    """Orthonormal basis (columns) of the column spaces of ``mats`` (relative rank 1e-12)."""
    stack = np.hstack([M for M in mats if M.size])
    if not stack.size or not np.any(stack):
        return np.zeros((stack.shape[0], 0))
    U, sv, _ = np.linalg.svd(stack, full_matrices=False)
    r = int(np.sum(sv > 1e-12 * sv[0]))
    return U[:, :r]




def _step(
    pr: Problem,
    Pk: Array,
    thk: Array,
    sigma: float,
    *,
    fixed: bool = False,
    prox: bool = True,
) -> tuple[str, Array | None, Array | None, float, float, str, Array | None]:
    """One SDP around ``(P_k, θ_k)``: the step ``Y_k`` of ``docs/lmi_design.md``.

    Posed in recentred coordinates ``x = S x̃`` with ``S = P_k^(−1/2)``, where the current
    Lyapunov matrix is ``P̃_k = I`` (``P̃ = Sᵀ P S``): congruence by ``diag(S, I, I)`` maps
    each constraint of the problem to the same form (the margins are relative to ``P``), so
    only the Young relaxation depends on the coordinates, and it is exact at the current
    point in any.

    ``fixed`` keeps ``θ = θ_k`` (an LMI in ``P`` alone, no relaxation). ``prox`` adds the
    proximal term ``ρ ‖ΔP̃‖²``: without it a fixed-``θ`` solve lets ``P`` drift along
    directions that do not change ``γ`` (to eigenvalues of 1e12 on the paper's teleoperator
    with Padé delays, condition 1e15), where no float64 check can tell a certificate from
    round-off and the iteration stalls at a point that depends on the BLAS kernel.
    Returns ``(state, P, θ, value, solver time, message, gradient)`` with ``P`` in the scaled
    coordinates, ``state`` ``"ok"``, ``"infeasible"`` or ``"failed"``, and with ``fixed`` the
    gradient of the optimal ``γ`` in ``θ`` from the duals (else ``None``).
    """
    import cvxpy as cp

    n, m, p, q = pr.n, pr.m, pr.p, pr.q
    eps = pr.eps
    Si, S = root(Pk)  # Si = P_k^(1/2), S = P_k^(−1/2)
    Pk_inv = S @ S
    I_n = np.eye(n)
    Pt = cp.Variable((n, n), symmetric=True)
    th = thk if fixed else cp.Variable(q)
    val = cp.Variable()

    def tA(M):
        return Si @ M @ S

    vk = theta(thk)
    Ak, Bk = tA(pr.A.at(vk)), Si @ pr.B.at(vk)
    dP = Pt - I_n
    if not fixed:
        U = _basis([tA(M) for M in pr.A.terms.values()] + [Si @ M for M in pr.B.terms.values()])
        if U.shape[1] == 0:
            fixed = True  # nothing depends on θ
    if fixed:
        PA, PB = Pt @ Ak, Pt @ Bk
    else:
        sym_th = {j: th[j] for j in range(q)}
        dA = tA(pr.A.expr(sym_th)) - Ak
        dB = Si @ pr.B.expr(sym_th) - Bk
        PA = Pt @ Ak + dA
        PB = Pt @ Bk + dB
        dPU = dP @ U
        WA = U.T @ dA
    Lam = PA + PA.T + 2 * pr.alpha_hat * Pt
    Cth = (pr.C.at(vk) if fixed else pr.C.expr(sym_th)) @ S
    Dth = pr.D.at(vk) if fixed else pr.D.expr(sym_th)
    # Margins ε diag(P, I, I) and ε P: in recentred coordinates ε diag(P̃, I, I), ε P̃.
    M = cp.bmat([
        [PA + PA.T + eps * Pt, PB, Cth.T],
        [PB.T, -(val - eps) * np.eye(m), Dth.T],
        [Cth, Dth, -(val - eps) * np.eye(p)],
    ])
    LamE = Lam + eps * Pt
    if fixed:
        cons = [nsd(M), nsd(LamE)]
    else:
        WN = cp.hstack([WA, U.T @ dB, np.zeros((U.shape[1], p))])
        cons = [nsd(_young(M, dPU, WN, sigma)), nsd(_young(LamE, dPU, WA, sigma))]
    cons.append(Pt >> _P_MIN * Pk_inv)
    if not fixed:
        cons += [th >= 0, th <= 1]
    objective = val
    if prox and _PROX > 0:
        # Proximal term (keeps P̃ near I along directions that do not change the bound);
        # the current point has it zero, so the bound still cannot grow.
        objective = val + (_PROX_FIXED if fixed else _PROX) * cp.sum_squares(dP)
    prob = cp.Problem(cp.Minimize(objective), cons)
    status, t, msg = solve_lmi(prob, pr.options)
    out, msg = solver_outcome(status, msg)
    usable = out is None or (out is CertStatus.INACCURATE and Pt.value is not None)
    if not usable or Pt.value is None or val.value is None:
        state = "infeasible" if out is CertStatus.INFEASIBLE else "failed"
        return state, None, None, math.nan, t, msg or f"solver status {status}", None
    th_val = np.array(thk if fixed else np.clip(np.asarray(th.value, float), 0.0, 1.0))
    Ptv = sym(np.asarray(Pt.value, float))
    P = sym(Si @ Ptv @ Si)
    grad = None
    if fixed and cons[0].dual_value is not None and cons[1].dual_value is not None:
        grad = _dual_gradient(pr, Ptv, Si, S, np.asarray(cons[0].dual_value, float),
                              np.asarray(cons[1].dual_value, float))
    return "ok", P, th_val, float(val.value), t, msg, grad


def _dual_gradient(pr: Problem, Ptv: Array, Si: Array, S: Array, ZM: Array, ZL: Array
                   ) -> Array:
    """Envelope theorem: ``∂γ*/∂θ_j = ⟨Z_M, ∂M/∂θ_j⟩ + ⟨Z_Λ, ∂Λ/∂θ_j⟩`` at the optimal
    ``P̃``, with the duals ``Z ⪰ 0`` of ``M ⪯ 0`` and ``Λ ⪯ 0`` (recentred coordinates)."""
    m, p, q = pr.m, pr.p, pr.q
    grad = np.zeros(q)
    for j in range(q):
        Aj, Bj = Si @ pr.A.terms[j] @ S, Si @ pr.B.terms[j]
        Cj, Dj = pr.C.terms[j] @ S, pr.D.terms[j]
        PAj = Ptv @ Aj
        dM = np.block([
            [PAj + PAj.T, Ptv @ Bj, Cj.T],
            [(Ptv @ Bj).T, np.zeros((m, m)), Dj.T],
            [Cj, Dj, np.zeros((p, p))],
        ])
        grad[j] = float(np.sum(ZM * dM) + np.sum(ZL * (PAj + PAj.T)))
    return grad


def _tilde_sizes(pr: Problem, P_old: Array, P_new: Array, th_old: Array, th_new: Array
                 ) -> tuple[float, float]:
    """``‖Uᵀ ΔP̃‖`` and ``‖Uᵀ ΔÑ‖`` of a step in the coordinates recentred at ``P_old``."""
    Si, S = root(P_old)
    U = _basis([Si @ M @ S for M in pr.A.terms.values()] + [Si @ M for M in pr.B.terms.values()])
    dP = S @ P_new @ S - np.eye(pr.n)
    new, old = theta(th_new), theta(th_old)
    dN = np.hstack([Si @ (pr.A.at(new) - pr.A.at(old)) @ S,
                    Si @ (pr.B.at(new) - pr.B.at(old))])
    return float(np.linalg.norm(U.T @ dP, 2)), float(np.linalg.norm(U.T @ dN, 2))


def _sigma0(pr: Problem, Pk: Array) -> float:
    """Initial Young weight: size of a full move in ``θ`` (recentred coordinates); ``P̃_k = I``."""
    Si, S = root(Pk)
    nN = max((float(np.linalg.norm(np.hstack([Si @ a @ S, Si @ b]), 2))
              for a, b in zip(pr.A.terms.values(), pr.B.terms.values())), default=1.0)
    return _clip_sigma(nN if nN > 0 else 1.0)


def _clip_sigma(s: float) -> float:
    lo, hi = _SIGMA_RANGE
    return float(min(max(s, lo), hi))


def start_certificate(pr: Problem, th: Array) -> tuple[Array, float, str, str, float]:
    """``(P, γ, state, message, solver time)``: the best certificate at fixed ``θ``.

    The first solve is recentred at the Lyapunov solution of ``(Â + α̂I)ᵀP + P(Â + α̂I) = −I``
    (well scaled where the identity is not), the second at the first's ``P``; a failed solve
    is retried from the identity. ``γ`` is the lowest certified (:func:`certified`) over
    the solves: a later, inaccurate solve never replaces a certified one.
    """
    import scipy.linalg as sla

    total = 0.0
    Ash = pr.A.at(theta(th)) + pr.alpha_hat * np.eye(pr.n)
    starts = [np.eye(pr.n)]
    try:
        P0 = sym(sla.solve_continuous_lyapunov(Ash.T, -np.eye(pr.n)))
        if np.all(np.isfinite(P0)) and np.linalg.eigvalsh(P0)[0] > 0:
            starts.insert(0, P0 / np.linalg.norm(P0, 2))
    except (np.linalg.LinAlgError, ValueError):
        pass
    msg, best = "no start", None
    for P_init in starts:
        P = P_init
        for _ in range(2):
            state_i, Pn, _, gn, ts, msg_i, _ = _step(pr, P, th, 1.0, fixed=True, prox=False)
            total += ts
            if state_i != "ok":
                msg = msg_i
                break
            gc = certified(pr, Pn, th, gn)
            if not math.isfinite(gc):
                msg = f"the solver's certificate fails the float64 check ({msg_i or 'optimal'})"
                break
            if best is None or gc < best[1]:
                best = (Pn, gc)
            P = Pn
        if best is not None:
            return best[0], best[1], "ok", "", total
    return np.eye(pr.n), math.inf, "failed", msg, total


def _gradient_search(
    pr: Problem, P: Array, th: Array, g: float, sigma: float, t_prev: float
) -> tuple[Array, Array, float, float, float]:
    """``(P, θ, γ, step length, solver time)`` after a projected-gradient line search.

    The gradient is that of the fixed-``θ`` LMI optimum (``_step`` with ``fixed``); the first
    trial moves ``θ`` by ``max(1e-3, t_prev/4)`` in its largest component, then the step
    doubles while ``γ`` keeps falling. Every point returned meets the problem's constraints
    (checked in float64); the point given is returned where nothing better is found.
    """
    total = 0.0
    st, Pf, _, gf, ts, _, grad = _step(pr, P, th, sigma, fixed=True)
    total += ts
    gf = certified(pr, Pf, th, gf) if st == "ok" else math.inf
    if not math.isfinite(gf):
        return P, th, g, t_prev, total
    if gf < g:
        P, g = Pf, gf
    if grad is None or not np.all(np.isfinite(grad)):
        return P, th, g, t_prev, total
    d = -grad
    d[(th <= 0.0) & (d < 0)] = 0.0
    d[(th >= 1.0) & (d > 0)] = 0.0
    top = float(np.max(np.abs(d)))
    if top == 0.0:
        return P, th, g, t_prev, total
    t = max(1e-3, 0.25 * t_prev) / top
    best_t = 0.0
    for _ in range(_EXTRAPOLATE):
        tht = np.clip(th + t * d, 0.0, 1.0)
        st, Pt, _, gt, ts, _, _ = _step(pr, P, tht, sigma, fixed=True)
        total += ts
        gt = certified(pr, Pt, tht, gt) if st == "ok" else math.inf
        if not gt < g:
            break
        P, th, g, best_t = Pt, tht, gt, t * top
        t *= 2.0
    return P, th, g, (best_t or t_prev), total


def _decay_search(pr: Problem, th0: Array, target: float, max_points: int) -> tuple[Array, int]:
    """``θ`` in the box with ``−abscissa(θ) > target``, or the best found, and the count of
    eigenvalue evaluations.

    Tries the start, the start scaled toward the lower bounds (smaller gains, which leave an
    open-loop stable plant stable), the centre, then a grid of at most ``max_points`` points,
    then a local minimisation of the spectral abscissa (Powell, within the bounds) from the
    best of them.
    """
    from scipy.optimize import minimize

    q = th0.size
    count = 0

    def f(th: Array) -> float:
        nonlocal count
        count += 1
        return abscissa(pr, np.clip(th, 0.0, 1.0))

    cands = [th0 * 0.5**k for k in range(1, 8)] + [np.zeros(q), np.full(q, 0.5)]
    levels = max(2, min(11, int(math.floor(max_points ** (1.0 / q) + 1e-9))))
    axis = np.linspace(0.0, 1.0, levels)
    grid = np.stack(np.meshgrid(*([axis] * q), indexing="ij"), -1).reshape(-1, q)
    best, fbest = th0, f(th0)
    for th in [*cands, *grid]:
        v = f(th)
        if v < fbest:
            best, fbest = th, v
        if -fbest > target:
            break
    if -fbest > target:
        return np.array(best, float), count
    res = minimize(f, best, method="Powell", bounds=[(0.0, 1.0)] * q,
                   options={"xtol": 1e-6, "ftol": 1e-12, "maxfev": 200 * q})
    th = np.clip(np.asarray(res.x, float), 0.0, 1.0)
    return (th if f(th) < fbest else np.array(best, float)), count




def decay_start(pr: Problem, th0: Array, max_points: int) -> tuple[Array, int, bool]:
    """``(θ, evaluations, found)``: the start ``θ_0`` if its poles are left of ``−α`` (with
    the margin ``Λ ⪯ −εP`` needs, a little more than ``α``), else the result of the search
    (:func:`_decay_search`); ``found`` whether it meets the decay rate."""
    th = th0.copy()
    n_eval = 0
    target = pr.alpha_hat + 2 * pr.eps  # the margin Λ ⪯ −εP needs a little more than α
    if not -abscissa(pr, th) > target:
        th, n_eval = _decay_search(pr, th0, target, max_points)
        if not -abscissa(pr, th) > target:
            return th, n_eval, False
    return th, n_eval, True


# --------------------------------------------------------------------------- the iteration


@dataclass
class Run:
    """The state of the iteration: the scaled problem (its transfer rescaled as ``γ`` falls),
    its output scale ``c`` (SI per scaled unit), the current certified ``(P, θ, γ)`` (scaled)
    and the record: the certified bounds (SI), each step's solver time and the total."""

    pr: Problem
    c: float
    P: Array | None
    th: Array
    g: float
    hist: list[float] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    solve: float = 0.0
    iters: int = 0

    def record(self) -> None:
        """Add the current bound to the history (SI)."""
        self.hist.append(self.g * self.c)

    def spend(self, seconds: float) -> None:
        """Solver time of the current step."""
        self.solve += seconds
        self.times[-1] += seconds


def iterate(run: Run, max_iter: int, rtol: float) -> tuple[LmiStatus, str]:
    """The monotone iteration from a certified start, then the polish (``docs/lmi_design.md``).

    Stops as ``CONVERGED`` when two steps in a row lower ``γ`` by less than ``rtol``
    (relative) or a step brings no certified decrease (with other Young weights too), as
    ``SOLVER_FAILED`` when no step could be solved, else after ``max_iter`` steps. ``run``
    holds the last certified point.
    """
    sigma = _sigma0(run.pr, run.P)
    small = 0
    t_grad = 0.0
    status, message = LmiStatus.MAX_ITER, f"{max_iter} steps"
    while run.iters < max_iter:
        run.iters += 1
        run.times.append(0.0)
        found, sigma, solved, msg = _young_step(run, sigma)
        if found is None:
            if solved:
                status, message = LmiStatus.CONVERGED, (
                    f"no certified decrease at step {run.iters}, also with other Young weights"
                )
            else:
                status, message = LmiStatus.SOLVER_FAILED, f"step {run.iters}: {msg}"
            break
        Pn, thn, gn = found
        dPn, dNn = _tilde_sizes(run.pr, run.P, Pn, run.th, thn)
        if dPn > 0 and dNn > 0:
            sigma = _clip_sigma(dNn / dPn)
        Pn, thn, gn = _extrapolate(run, Pn, thn, gn, sigma)
        # Projected-gradient search: the gradient of the fixed-θ optimum from the duals, and
        # points θ − t ∇γ (projected on the box) for growing t, accepted only where γ falls.
        Pn, thn, gn, t_grad, ts = _gradient_search(run.pr, Pn, thn, gn, sigma, t_grad)
        run.spend(ts)
        small = small + 1 if run.g - gn <= rtol * run.g else 0
        run.P, run.th, run.g = Pn, thn, gn
        run.record()
        if run.g < 0.25:
            _rescale(run)
        if small >= 2:
            status, message = LmiStatus.CONVERGED, (
                f"relative decrease below {rtol:g} ({run.iters} steps)"
            )
            break
    _polish(run, sigma)
    return status, message


def _young_step(run: Run, sigma: float
                ) -> tuple[tuple[Array, Array, float] | None, float, bool, str]:
    """The step, then retries where it failed or gave no certified decrease: other Young
    weights, then from a fresh certificate at the same gains (fixed θ, recentred).

    Returns ``((P, θ, γ) certified or None, σ, whether any step was solved, message)``; on
    success ``run.P`` is the point the step was posed at (a fresh certificate may have
    replaced it, and lowered ``run.g``: monotone).
    """
    solved, msg = False, ""
    for retry in (1.0, 10.0, 0.1, 0.0):
        P_try, s_try = run.P, _clip_sigma(sigma * retry)
        if retry == 0.0:
            st_f, Pf, _, gf, ts, _, _ = _step(run.pr, run.P, run.th, sigma, fixed=True)
            run.spend(ts)
            gf = certified(run.pr, Pf, run.th, gf) if st_f == "ok" else math.inf
            if not gf <= run.g:
                break
            if gf < run.g:  # a better certificate at the same gains: keep it (monotone)
                run.P, run.g = Pf, gf
                run.record()
            P_try, s_try = Pf, _sigma0(run.pr, Pf)
        state, Pn, thn, gn, ts, msg_s, _ = _step(run.pr, P_try, run.th, s_try)
        run.spend(ts)
        if state != "ok":
            msg = msg_s
            continue
        solved = True
        gn = certified(run.pr, Pn, thn, gn)
        if gn <= run.g:
            run.P = P_try
            return (Pn, thn, gn), s_try, solved, msg
    return None, sigma, solved, msg


def _extrapolate(run: Run, Pn: Array, thn: Array, gn: float, sigma: float
                 ) -> tuple[Array, Array, float]:
    """Points ``θ + 2^k (θ_new − θ)`` along the step (fixed-``θ`` LMIs), accepted only where
    they lower the bound further."""
    th = run.th
    d = thn - th
    k = 1
    while np.any(d != 0) and k <= _EXTRAPOLATE:
        tht = np.clip(th + 2.0**k * d, 0.0, 1.0)
        if np.array_equal(tht, thn):
            break
        state_t, Pt, _, gt, ts, _, _ = _step(run.pr, Pn, tht, sigma, fixed=True)
        run.spend(ts)
        gt = certified(run.pr, Pt, tht, gt) if state_t == "ok" else math.inf
        if not gt < gn:
            break
        Pn, thn, gn = Pt, tht, gt
        k += 1
    return Pn, thn, gn


def _rescale(run: Run) -> None:
    """Rescale the transfer to keep ``γ̂`` near 1: outputs × k (k ≥ 4, a power of two) with
    ``(P, γ) → (kP, kγ)``, which meets the margins again (``k ε ≥ ε``): monotone."""
    k_out = power_of_two(1.0 / run.g)
    run.pr = replace(run.pr, C=run.pr.C.scaled(k_out), D=run.pr.D.scaled(k_out))
    run.c, run.P, run.g = run.c / k_out, run.P * k_out, run.g * k_out


def _polish(run: Run, sigma: float) -> None:
    """The best certificate at the final gains (θ fixed, no relaxation; monotone too)."""
    state, Pp, _, gp, ts, _, _ = _step(run.pr, run.P, run.th, sigma, fixed=True, prox=False)
    run.solve += ts
    gp = certified(run.pr, Pp, run.th, gp) if state == "ok" else math.inf
    if gp <= run.g:
        run.P, run.g = Pp, gp
        run.record()
