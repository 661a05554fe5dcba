"""Structured static gains that minimise an H∞ norm under a decay rate, by iterated LMIs.

The ``lmi`` design method. The loop is closed by ``u = K y`` with ``K = Σ g_i K_i``
(:func:`~teleop_design.models.closed_loop.close_loop`), so the closed loop
``x' = A(θ) x + B(θ) w``, ``z = C(θ) x + D(θ) w`` is affine in the design variables ``θ``.
The problem, with ``He X = X + Xᵀ`` and a small margin ``ε``::

    minimise γ  over θ ∈ [0, 1]^q (the gains normalised by their bounds), P = Pᵀ, γ
    subject to  M(P, θ, γ) + ε diag(P, I, I) ⪯ 0,   Λ(P, θ) + ε P ⪯ 0,   P ⪰ p_min I
    M = [[He(P A(θ)), P B(θ), C(θ)ᵀ], [·, −γI, D(θ)ᵀ], [·, ·, −γI]],   Λ = He(P A(θ)) + 2αP

``P ≻ 0`` makes both strict: ``M ≺ 0`` is the bounded-real lemma, so ``‖G_θ‖∞ < γ``;
``Λ ≺ 0`` the Lyapunov decay condition, so every pole has ``Re s < −α``. One ``P`` serves
both (Chilali and Gahinet, IEEE TAC 41(3), 1996), which makes the state-feedback bound below
comparable. The margins are relative to ``P`` (a shift of ``A`` by ``ε/2``), so the problem
keeps its form under any change of state coordinates ``x = S x̃`` (``P̃ = SᵀPS``, congruence
by ``diag(S, I, I)``). The products ``P A(θ)``, ``P B(θ)`` make it a BMI.

Iteration: an inner convex approximation (Dinh, Gumussoy, Michiels and Diehl, "Combining
convex–concave decompositions and linearization approaches for solving BMIs, with
application to static output feedback", IEEE TAC 57(6), 2012; the Young-inequality
relaxation of the sequential LMIs surveyed by Sadabadi and Peaucelle, Annu. Rev. Control 42,
2016). Step ``k`` is posed in coordinates where the current ``P_k = I`` (``S = P_k^(−1/2)``:
this also keeps every step well scaled). There write ``ΔP = P − I`` and
``ΔN = N(θ) − N(θ_k)`` with ``N = [A, B, 0]``. Every ``∂N/∂θ_j`` is ``B_u K_j [C_y, D_yw, 0]``,
so ``ΔN = U W(θ)`` with ``U`` an orthonormal basis of the actuator directions
(``rank ≤`` number of controls) and ``W = UᵀΔN`` affine in ``θ``. Exactly,
``P N(θ) = P N(θ_k) + ΔN + ΔP U W``, so ``M = M_k(P, θ, γ) + He(E ΔP U W)`` with ``M_k``
affine and ``E = [I; 0; 0]``. For any ``σ > 0`` (Young),
``He(E ΔP U W) ⪯ σ E ΔP U Uᵀ ΔP Eᵀ + σ⁻¹ WᵀW``; by a Schur complement::

    Y_k = [[M_k + ε diag(P, I, I), E ΔP U, Wᵀ], [Uᵀ ΔP Eᵀ, −σ⁻¹I, 0], [W, 0, −σI]] ⪯ 0

implies ``M + ε diag(P, I, I) ⪯ 0``; the same for ``Λ`` (with ``ΔA = U W_A``). Only the part
``Uᵀ ΔP`` of a change of ``P`` seen by the actuators is penalised, so ``P`` moves freely
elsewhere. Step ``k`` solves the SDP ``min γ + ρ ‖ΔP‖_F²`` subject to ``Y_k ⪯ 0``, its ``Λ``
twin, ``P ⪰ p_min I`` and the box (``ρ`` a small proximal weight keeping ``P`` near ``P_k``
along directions that do not change ``γ``).

Monotonicity (proof). Suppose ``(P_k, θ_k, γ_k)`` meets the constraints of the problem. At
``(P, θ, γ) = (P_k, θ_k, γ_k)``, ``ΔP = 0`` and ``W = 0``, so ``Y_k`` is
``diag(M(P_k, θ_k, γ_k) + ε diag(P_k, I, I), −σ⁻¹I, −σI) ⪯ 0``, true; the ``Λ`` twin and the
other constraints hold likewise. The current point is therefore feasible for step ``k``,
with objective ``γ_k``, so the step's optimum has ``γ_{k+1} ≤ γ_{k+1} + ρ‖ΔP‖² ≤ γ_k``, and by
the implication above it meets the constraints of the problem again: by induction the bounds
never increase. After each step the iteration also tries points further along the step,
``θ_k + 2^i (θ_{k+1} − θ_k)``, and then along the projected negative gradient of the
fixed-``θ`` optimum ``γ*(θ)`` (from the LMI's dual matrices ``Z``, by the envelope theorem
``∂γ*/∂θ_j = ⟨Z_M, ∂M/∂θ_j⟩ + ⟨Z_Λ, ∂Λ/∂θ_j⟩``), both projected on the box, each with an LMI
in ``P`` alone at fixed ``θ`` (the exact constraints, no relaxation), and keeps one only
where its ``γ`` is lower: such a point meets the constraints of the problem too, so the
induction is unaffected. (The Young step alone moves slowly along gains that act weakly on
``N``; the searches make those directions cheap.) The
``γ_k`` are non-increasing and bounded below (by the state-feedback bound, and by 0), so they
converge; the relaxation is exact at the current point and shares its first derivatives, so
a fixed point is a stationary point of the BMI problem (Dinh et al., Theorem 3). The proof
holds for any ``σ_k > 0``, so ``σ`` is adapted (``‖UᵀΔN‖ / ‖UᵀΔP‖`` of the last step, which
makes Young's bound tight for a step of that shape). In floating point a solver returns
points a little off its constraints, so every new point is checked again in float64 (the
exact ``M`` and ``Λ``, recentred at its ``P``, must have every eigenvalue below ``−ε/2``) at
the solver's ``γ`` raised by the least of ``0, 1e-8, …, 1e-4`` (relative) that passes (a
raise deepens ``M`` only, so a failing decay condition still fails: :func:`_certified`), and
accepted only if that certified ``γ`` did not grow: the recorded history is monotone by
construction as well.

Start. From the base gains (clipped into the bounds). If a pole is not left of ``−α``, the
search (:func:`_decay_search`, eigenvalues only) tries the base gains scaled down toward
their lower bounds, the box's centre and corner, a grid, then a local minimisation of the
spectral abscissa; if none meets the decay rate, the outcome is ``INFEASIBLE_START`` with the
best decay rate found (a search: not a proof that none exists). At the start an LMI in ``P``
alone gives ``(P_0, γ_0)``. The iteration stops as ``CONVERGED`` when two steps in a row lower
``γ`` by less than ``rtol`` (relative) or bring no certified decrease, and a last LMI in ``P``
at the final gains tightens the certificate (monotone too).

Scaling. The LMIs are posed on a balanced system: a diagonal similarity ``x = T z`` from
Osborne balancing of ``|A(θ_0)| + Σ_j |∂A/∂θ_j|``, time in units of ``1/ω0`` with ``ω0`` the
spectral radius (:func:`~teleop_design.analysis.lmi.state_scaling`), the transfer divided by
``c``, a power of two near its H∞ norm at the start, and the input/output balanced by ``β``;
every factor a power of two. The variables are ``θ_j = (g_j − low_j)/(high_j − low_j)``.
The verified norm is computed without the solver (Hamiltonian bisection, :func:`_hinf`).

Beside it, :func:`state_feedback_bound`: ``min γ`` over ``u = F x`` (every state measured, no
structure) with the same decay rate, the same common Lyapunov matrix and the margins the
structured ones become, through ``X = P⁻¹``, ``Y = F X`` (Bernussou, Peres and Geromel,
Systems & Control Letters 13, 1989; Boyd, El Ghaoui, Feron and Balakrishnan, *Linear Matrix
Inequalities in System and Control Theory*, SIAM 1994, §7.2). Every structured ``(P, θ, γ)``
feasible above gives a feasible ``(X, Y, γ) = (P⁻¹, K(θ) C_y P⁻¹, γ)`` there (a congruence by
``diag(P⁻¹, I, I)``), so its optimum is a lower bound on the structured ``γ``: the best any
controller with all states could be certified to reach by the same conditions.

Outcomes, never exceptions, for infeasible or failed solves: :class:`LmiStatus`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from .._threads import with_single_blas_thread
from ..analysis.lmi import (
    CertStatus,
    OutputSpec,
    SolverOptions,
    power_of_two,
    solve_lmi,
    solver_outcome,
    state_scaling,
)
from ..analysis.poles import eigvals_scaled
from ..errors import RequestError
from ..models.channel import Channel
from ..models.closed_loop import Affine, ClosedLoop, LoopPlant, close_loop
from ..models.system import Effector, Teleoperator
from ..params import suggest
from .base import Progress, assemble_front, evaluate_all, reference_point
from .result import Front, FrontStatus
from .spec import DesignSpec, Variable

__all__ = [
    "LmiStatus",
    "LmiScaling",
    "StateFeedbackBound",
    "LmiDesign",
    "lmi_design",
    "state_feedback_bound",
    "MISMATCH",
    "lmi_front",
]

Array = NDArray[np.float64]

MISMATCH: OutputSpec = {"x_h": 1.0, "x_e": -1.0}
"""The default performance output of a teleoperator: handle minus slave load position (m).

``x_h − x_e`` rather than ``master.x3 − slave.x3``: it is the mismatch between where the
operator's hand is and where the tool is, the motion the task sees, and it is measured at
the same ports as the project's criteria (``../shared/docs/model.md`` section 3: the
intersystem stiffness ``F_h/x_h`` counts "everything in the path, the structures included").
The drive mismatch ``x3`` omits the structures' deflection, which no controller removes;
pass ``outputs=[{"master.x3": 1.0, "slave.x3": -1.0}]`` to design for it instead."""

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
_X_MIN = 1e-12
"""``X ⪰ _X_MIN I`` in the state-feedback LMI (scaled): a structured ``P`` maps into it
(``X = P⁻¹``) unless ``P`` has an eigenvalue above ``1e12``, far beyond any seen (``γ ≈ 1``)."""


class LmiStatus(Enum):
    """Outcome of :func:`lmi_design`."""

    CONVERGED = "converged"
    """The bound stopped decreasing (relative decrease below ``rtol``): a stationary point."""
    MAX_ITER = "max_iter"
    """The iteration limit was reached; the gains are the last (certified) iterate."""
    INFEASIBLE_START = "infeasible_start"
    """No gains in the bounds with every pole left of ``−alpha`` were found by the search for a
    start (eigenvalues on a grid and a local search); the gains are the best found."""
    SOLVER_FAILED = "solver_failed"
    """A solve failed or returned a point failing the float64 check; see ``message``. Where an
    earlier iterate exists, the gains are that certified iterate."""


@dataclass(frozen=True)
class LmiScaling:
    """The change of variables the LMIs were posed in (every factor a power of two).

    States ``x = diag(state) z``; scaled time ``t' = omega0 t``; scaled transfer
    ``β G / output`` from ``w/β``; variables ``g_j = low_j + span_j θ_j``.
    """

    state: Array
    """Diagonal of ``T`` (each in its state's unit)."""
    omega0: float
    """Time scale, rad/s (spectral radius of the balanced matrix, rounded to 2^k)."""
    output: float
    """Scale of the transfer ``c`` (output unit per input unit) at the end: a power of two near
    the bound (rescaled during the iteration whenever the bound fell below ``c/4``)."""
    balance: float
    """``β``, the input/output balance factor."""
    variable_low: tuple[float, ...]
    variable_span: tuple[float, ...]
    """``high − low`` of each variable (gain units)."""
    condition: float
    """``max(state) / min(state)``."""


@dataclass(frozen=True)
class StateFeedbackBound:
    """The full state-feedback LMI bound (see the module docstring).

    ``gamma`` (output unit per input unit) is the LMI's optimum: no static structured gain
    can be certified below it by the same common-Lyapunov conditions. ``F`` (control units
    per state unit, ``u = F x``) is the solver's witness; ``hinf_norm`` and ``decay_rate``
    are those of ``A + Bu F`` evaluated directly (Hamiltonian, eigenvalues). ``CERTIFIED``
    when the witness meets them (decay rate ``> alpha``, norm ``≤ gamma (1 + 1e-6)``): then
    ``gamma`` is reached by state feedback; that it is the LMI's optimum rests on the solver,
    and ``riccati_gamma`` bounds it from below independently.

    Without a control weight the problem is singular: with every state measured and
    unlimited voltage the mismatch can be made as small as one likes (the infimum is 0,
    approached with unbounded ``F``), so the value then reflects the LMI margins and the
    solver, and the status is often ``INACCURATE`` or ``FAILED``. A control weight
    (``control_weight`` of :func:`lmi_design`) makes it regular.
    """

    status: CertStatus
    gamma: float
    F: Array | None
    hinf_norm: float
    decay_rate: float
    """``−max Re λ(A + Bu F)``, 1/s."""
    solve_time: float
    message: str = ""
    riccati_gamma: float | None = None
    """The exact infimum over state feedback of the H∞ norm *without* the decay constraint
    (Riccati bisection, no LMI solver), where the problem is regular (a control weight on
    every control, no feedthrough from ``w``): a lower bound on ``gamma``, so on any
    structured design; ``None`` otherwise."""


@dataclass(frozen=True)
class LmiDesign:
    """Result of :func:`lmi_design`.

    ``gamma`` is the bound the LMI certifies at ``gains`` with ``certificate``:
    ``P = certificate`` (SI, original coordinates) satisfies ``P ≻ 0``,
    ``[[AᵀP + PA, PB, Cᵀ], [BᵀP, −γI, Dᵀ], [C, D, −γI]] ≺ 0`` and ``AᵀP + PA + 2αP ≺ 0`` for the
    loop's ``(A, B, C, D)`` from ``inputs`` to ``outputs`` at ``gains`` (``loop_ports``).
    ``hinf_norm`` is computed independently of the solver (Hamiltonian bisection of
    Bruinsma and Steinbuch on the closed loop at ``gains``) and is ``≤ gamma``;
    ``decay_rate`` is ``−`` the spectral abscissa from the eigenvalues, ``> alpha``.
    """

    status: LmiStatus
    message: str
    gains: Mapping[str, float]
    """The full gain set (variables and fixed gains), keyed like ``"master.Kp"``."""
    values: Mapping[str, float]
    """Each variable's value, gain units."""
    gamma: float
    """Certified bound at ``gains``, output unit per input unit (``inf`` without a start)."""
    gamma_history: tuple[float, ...]
    """The certified bound at the start and after each accepted step: non-increasing."""
    hinf_norm: float
    """H∞ norm at ``gains``, verified directly (``inf`` if unstable)."""
    peak_frequency: float
    """Where the norm is reached, rad/s."""
    decay_rate: float
    """``−max Re s`` over the closed-loop poles at ``gains``, 1/s."""
    alpha: float
    """The requested decay rate, 1/s."""
    unit: str
    """Unit of ``gamma`` and ``hinf_norm`` (e.g. ``m/N``)."""
    state_feedback: StateFeedbackBound | None
    certificate: Array | None
    start_gains: Mapping[str, float]
    start_gamma: float
    """Certified bound at the start of the iteration (``inf`` without one)."""
    start_decay_rate: float
    """``−max Re s`` at the clipped base gains, 1/s."""
    iterations: int
    """Steps (Young SDPs) of the iteration, accepted or not."""
    start_evaluations: int
    """Eigenvalue evaluations of the search for a start; 0 when the base gains met ``alpha``."""
    solve_time: float
    """Total solver time, s."""
    wall_time: float
    """Total time of the call, s."""
    iteration_times: tuple[float, ...]
    """Solver time of each step (with its retries and extrapolation), s."""
    scaling: LmiScaling
    loop: ClosedLoop
    """The closed loop designed (pure delays replaced by their Padé approximants)."""
    inputs: tuple[str, ...]
    outputs: tuple[OutputSpec, ...]
    notes: tuple[str, ...]
    """Modelling choices made on the way (Padé replacements)."""

    @property
    def start_iterations(self) -> int:
        """Same as ``start_evaluations`` (the name :mod:`~teleop_design.design.front` uses)."""
        return self.start_evaluations


# --------------------------------------------------------------------------- problem data


@dataclass(frozen=True)
class _Affine:
    """Scaled ``M(θ) = M0 + Σ θ_j M_j``."""

    M0: Array
    Mj: tuple[Array, ...]

    def at(self, th: Array) -> Array:
        out = self.M0.copy()
        for t, M in zip(th, self.Mj):
            out = out + float(t) * M
        return out

    def expr(self, th):
        out = self.M0
        for j, M in enumerate(self.Mj):
            if np.any(M):
                out = out + th[j] * M
        return out


@dataclass(frozen=True)
class _Problem:
    A: _Affine
    B: _Affine
    C: _Affine
    D: _Affine
    alpha_hat: float
    eps: float
    options: SolverOptions

    @property
    def n(self) -> int:
        return self.A.M0.shape[0]

    @property
    def m(self) -> int:
        return self.B.M0.shape[1]

    @property
    def p(self) -> int:
        return self.C.M0.shape[0]

    @property
    def q(self) -> int:
        return len(self.A.Mj)


def _sym(M: Array) -> Array:
    return 0.5 * (M + M.T)


def _brl(P: Array, A: Array, B: Array, C: Array, D: Array, g: float) -> Array:
    PA = P @ A
    m, p = B.shape[1], C.shape[0]
    return np.block([
        [PA + PA.T, P @ B, C.T],
        [B.T @ P, -g * np.eye(m), D.T],
        [C, D, -g * np.eye(p)],
    ])


def _exact_margin(pr: _Problem, P: Array, th: Array, g: float) -> float:
    """Largest eigenvalue of the exact ``M``, ``Λ`` recentred at ``P`` (``+∞`` unless ``P ≻ 0``).

    With ``S = P^(−1/2)`` the congruences ``diag(S, I, I) M diag(S, I, I)`` and ``S Λ S`` have
    the signs of ``M`` and ``Λ`` and are well scaled; ``M ⪯ −ε diag(P, I, I)`` and
    ``Λ ⪯ −ε P`` (the margins the steps impose) read ``⪯ −ε I`` there.
    """
    w = np.linalg.eigvalsh(_sym(P))
    if not w[0] > 0:
        return math.inf
    Si, S = _root(P)
    A, B, C, D = pr.A.at(th), pr.B.at(th), pr.C.at(th), pr.D.at(th)
    At, Bt, Ct = Si @ A @ S, Si @ B, C @ S
    M = _brl(np.eye(pr.n), At, Bt, Ct, D, g)
    L = At + At.T + 2 * pr.alpha_hat * np.eye(pr.n)
    return max(float(np.linalg.eigvalsh(_sym(M))[-1]), float(np.linalg.eigvalsh(_sym(L))[-1]))


_RAISE = (0.0, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4)
"""Relative raises of a solver's ``γ`` tried, in turn, until its point passes the check."""


def _certified(pr: _Problem, P: Array | None, th: Array, g: float) -> float:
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


def _nsd(X):
    """``X ⪯ 0`` with ``X`` symmetrised for cvxpy."""
    return 0.5 * (X + X.T) << 0


def _root(P: Array) -> tuple[Array, Array]:
    """``(P^(1/2), P^(−1/2))`` of a symmetric positive definite ``P``."""
    w, V = np.linalg.eigh(_sym(P))
    w = np.maximum(w, np.finfo(float).tiny)
    return (V * np.sqrt(w)) @ V.T, (V / np.sqrt(w)) @ V.T


def _step(
    pr: _Problem,
    Pk: Array,
    thk: Array,
    sigma: float,
    *,
    fixed: bool = False,
    prox: bool = True,
) -> tuple[str, Array | None, Array | None, float, float, str, Array | None]:
    """One SDP around ``(P_k, θ_k)``: the step ``Y_k`` of the module docstring.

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
    Si, S = _root(Pk)  # Si = P_k^(1/2), S = P_k^(−1/2)
    Pk_inv = S @ S
    I_n = np.eye(n)
    Pt = cp.Variable((n, n), symmetric=True)
    th = thk if fixed else cp.Variable(q)
    val = cp.Variable()

    def tA(M):
        return Si @ M @ S

    Ak, Bk = tA(pr.A.at(thk)), Si @ pr.B.at(thk)
    dP = Pt - I_n
    if not fixed:
        U = _basis([tA(M) for M in pr.A.Mj] + [Si @ M for M in pr.B.Mj])
        if U.shape[1] == 0:
            fixed = True  # nothing depends on θ
    if fixed:
        PA, PB = Pt @ Ak, Pt @ Bk
    else:
        dA = tA(pr.A.expr(th)) - Ak
        dB = Si @ pr.B.expr(th) - Bk
        PA = Pt @ Ak + dA
        PB = Pt @ Bk + dB
        dPU = dP @ U
        WA = U.T @ dA
    Lam = PA + PA.T + 2 * pr.alpha_hat * Pt
    Cth = (pr.C.at(thk) if fixed else pr.C.expr(th)) @ S
    Dth = pr.D.at(thk) if fixed else pr.D.expr(th)
    # Margins ε diag(P, I, I) and ε P: in recentred coordinates ε diag(P̃, I, I), ε P̃.
    M = cp.bmat([
        [PA + PA.T + eps * Pt, PB, Cth.T],
        [PB.T, -(val - eps) * np.eye(m), Dth.T],
        [Cth, Dth, -(val - eps) * np.eye(p)],
    ])
    LamE = Lam + eps * Pt
    if fixed:
        cons = [_nsd(M), _nsd(LamE)]
    else:
        WN = cp.hstack([WA, U.T @ dB, np.zeros((U.shape[1], p))])
        cons = [_nsd(_young(M, dPU, WN, sigma)), _nsd(_young(LamE, dPU, WA, sigma))]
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
    Ptv = _sym(np.asarray(Pt.value, float))
    P = _sym(Si @ Ptv @ Si)
    grad = None
    if fixed and cons[0].dual_value is not None and cons[1].dual_value is not None:
        # Envelope theorem: ∂γ*/∂θ_j = ⟨Z_M, ∂M/∂θ_j⟩ + ⟨Z_Λ, ∂Λ/∂θ_j⟩ at the optimal P̃, with
        # the duals Z ⪰ 0 of M ⪯ 0 and Λ ⪯ 0 (recentred coordinates).
        ZM = np.asarray(cons[0].dual_value, float)
        ZL = np.asarray(cons[1].dual_value, float)
        grad = np.zeros(q)
        for j in range(q):
            Aj, Bj = tA(pr.A.Mj[j]), Si @ pr.B.Mj[j]
            Cj, Dj = pr.C.Mj[j] @ S, pr.D.Mj[j]
            PAj = Ptv @ Aj
            dM = np.block([
                [PAj + PAj.T, Ptv @ Bj, Cj.T],
                [(Ptv @ Bj).T, np.zeros((m, m)), Dj.T],
                [Cj, Dj, np.zeros((p, p))],
            ])
            grad[j] = float(np.sum(ZM * dM) + np.sum(ZL * (PAj + PAj.T)))
    return "ok", P, th_val, float(val.value), t, msg, grad


def _tilde_sizes(pr: _Problem, P_old: Array, P_new: Array, th_old: Array, th_new: Array
                 ) -> tuple[float, float]:
    """``‖Uᵀ ΔP̃‖`` and ``‖Uᵀ ΔÑ‖`` of a step in the coordinates recentred at ``P_old``."""
    Si, S = _root(P_old)
    U = _basis([Si @ M @ S for M in pr.A.Mj] + [Si @ M for M in pr.B.Mj])
    dP = S @ P_new @ S - np.eye(pr.n)
    dN = np.hstack([Si @ (pr.A.at(th_new) - pr.A.at(th_old)) @ S,
                    Si @ (pr.B.at(th_new) - pr.B.at(th_old))])
    return float(np.linalg.norm(U.T @ dP, 2)), float(np.linalg.norm(U.T @ dN, 2))


def _sigma0(pr: _Problem, Pk: Array) -> float:
    """Initial Young weight: size of a full move in ``θ`` (recentred coordinates); ``P̃_k = I``."""
    Si, S = _root(Pk)
    nN = max((float(np.linalg.norm(np.hstack([Si @ a @ S, Si @ b]), 2))
              for a, b in zip(pr.A.Mj, pr.B.Mj)), default=1.0)
    return _clip_sigma(nN if nN > 0 else 1.0)


def _clip_sigma(s: float) -> float:
    lo, hi = _SIGMA_RANGE
    return float(min(max(s, lo), hi))


def _start_certificate(pr: _Problem, th: Array) -> tuple[Array, float, str, str, float]:
    """``(P, γ, state, message, solver time)``: the best certificate at fixed ``θ``.

    The first solve is recentred at the Lyapunov solution of ``(Â + α̂I)ᵀP + P(Â + α̂I) = −I``
    (well scaled where the identity is not), the second at the first's ``P``; a failed solve
    is retried from the identity. ``γ`` is the lowest certified (:func:`_certified`) over
    the solves: a later, inaccurate solve never replaces a certified one.
    """
    import scipy.linalg as sla

    total = 0.0
    Ash = pr.A.at(th) + pr.alpha_hat * np.eye(pr.n)
    starts = [np.eye(pr.n)]
    try:
        P0 = _sym(sla.solve_continuous_lyapunov(Ash.T, -np.eye(pr.n)))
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
            gc = _certified(pr, Pn, th, gn)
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
    pr: _Problem, P: Array, th: Array, g: float, sigma: float, t_prev: float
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
    gf = _certified(pr, Pf, th, gf) if st == "ok" else math.inf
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
        gt = _certified(pr, Pt, tht, gt) if st == "ok" else math.inf
        if not gt < g:
            break
        P, th, g, best_t = Pt, tht, gt, t * top
        t *= 2.0
    return P, th, g, (best_t or t_prev), total


def _abscissa(pr: _Problem, th: Array) -> float:
    """Spectral abscissa of ``Â(θ)`` (scaled units)."""
    return float(np.max(eigvals_scaled(pr.A.at(th)).real))


def _decay_search(pr: _Problem, th0: Array, target: float, max_points: int) -> tuple[Array, int]:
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
        return _abscissa(pr, np.clip(th, 0.0, 1.0))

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


# --------------------------------------------------------------------------- H∞ (independent)


def _sigma_max(A: Array, B: Array, C: Array, D: Array, w: float) -> float:
    n = A.shape[0]
    G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
    return float(np.linalg.svd(G, compute_uv=False)[0])


def _hinf(A: Array, B: Array, C: Array, D: Array, rtol: float = 1e-9) -> tuple[float, float]:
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
    vals = [_sigma_max(A, B, C, D, float(w)) for w in cands]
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
        new = [(_sigma_max(A, B, C, D, float(w)), float(w)) for w in mids]
        best = max(new)
        if best[0] <= gl * (1.0 + rtol):
            break
        gl, wp = best
    return gl, wp


# --------------------------------------------------------------------------- set-up


def _rational(system: object, pade_order: int) -> tuple[object, list[str]]:
    """Replace exact delays of a teleoperator's channels by Padé approximants."""
    notes: list[str] = []
    if not isinstance(system, Teleoperator):
        return system, notes
    chans = {}
    for name in ("to_slave", "to_master"):
        ch: Channel = getattr(system, name)
        total = ch.delay
        if total == 0:
            continue
        if ch.model == "lag":
            raise RequestError(
                f"channel {name}: a lag in series with an exact delay of {ch.extra_delay:g} s "
                "has no single rational channel model; give a 'pade' channel instead"
            )
        base = ch.T if ch.model == "pade" else 0.0
        new = Channel("pade", base + (ch.delay if ch.model != "pade" else ch.extra_delay),
                      ch.order if ch.model == "pade" else pade_order)
        chans[name] = new
        notes.append(
            f"channel {name}: exact delay {total * 1e3:.6g} ms replaced by its [{new.order}/"
            f"{new.order}] Padé approximant (T = {new.T * 1e3:.6g} ms)"
        )
    return (replace(system, **chans) if chans else system), notes


def _check_variables(variables: Sequence[Variable], loop: ClosedLoop) -> None:
    if not variables:
        raise RequestError("the LMI design needs at least one gain to choose (variables)")
    seen: dict[str, str] = {}
    for v in variables:
        if not isinstance(v, Variable):
            raise RequestError(f"variables must be Variable objects, got {v!r}")
        if not (math.isfinite(v.low) and math.isfinite(v.high) and v.low < v.high):
            raise RequestError(
                f"variable {v.name!r} needs finite bounds low < high, got {v.low!r}, {v.high!r}"
            )
        if not v.targets:
            raise RequestError(f"variable {v.name!r} sets no gain")
        for t in v.targets:
            loop.check_gain(t)
            if t in seen:
                raise RequestError(f"variable {v.name!r} sets {t!r}, already set by {seen[t]!r}")
            seen[t] = v.name


def _selection(
    loop: ClosedLoop, inputs: Sequence[str], outputs: Sequence[OutputSpec]
) -> tuple[list[int], Array]:
    in_names = [s.name for s in loop.inputs]
    out_names = [s.name for s in loop.outputs]
    if not inputs or not outputs:
        raise RequestError("select at least one input and one output")

    def index(names: list[str], name: str, what: str) -> int:
        if name not in names:
            raise RequestError(
                f"unknown {what} {name!r}{suggest(name, names)} ({what}s: {', '.join(names)})"
            )
        return names.index(name)

    cols = [index(in_names, s, "input") for s in inputs]
    W = np.zeros((len(outputs), len(out_names)))
    for i, spec in enumerate(outputs):
        items = {spec: 1.0} if isinstance(spec, str) else dict(spec)
        if not items:
            raise RequestError(f"output {i} is an empty combination")
        for name, w in items.items():
            W[i, index(out_names, name, "output")] += float(w)
    return cols, W


def _scaled_ss(A: Array, B: Array, C: Array, D: Array, T: Array, w0: float
               ) -> tuple[Array, Array, Array, Array]:
    """The realization in ``x = diag(T) z`` and time ``ω0 t`` (same H∞ norm)."""
    return (A * T[None, :]) / T[:, None] / w0, B / T[:, None] / w0, C * T[None, :], D


def _control_weights(weight: float | Sequence[float], plant: LoopPlant) -> Array:
    """``ρ`` per control (output unit per control unit), validated."""
    mu = plant.Bu.shape[1]
    vals = [weight] * mu if isinstance(weight, (int, float)) and not isinstance(weight, bool) \
        else list(weight) if isinstance(weight, (list, tuple, np.ndarray)) else None
    if vals is None or len(vals) != mu or any(
        isinstance(v, bool) or not isinstance(v, (int, float, np.floating))
        or not (math.isfinite(v) and v >= 0) for v in vals
    ):
        names = ", ".join(s.name for s in plant.controls)
        raise RequestError(
            f"control_weight must be a number >= 0 or one per control ({names}), got {weight!r}"
        )
    return np.array(vals, float)


def _unit(loop: ClosedLoop, inputs: Sequence[str], outputs: Sequence[OutputSpec]) -> str:
    first = outputs[0] if isinstance(outputs[0], str) else next(iter(outputs[0]))
    u_out = {s.name: s.unit for s in loop.outputs}[first]
    u_in = {s.name: s.unit for s in loop.inputs}[inputs[0]]
    return f"{u_out}/{u_in}"


@dataclass(frozen=True)
class _GainMap:
    """``g = fixed + Σ_j v_j coef_j`` (tied targets, force reflection)."""

    fixed: Mapping[str, float]
    coef: tuple[Mapping[str, float], ...]

    def gains(self, v: Sequence[float]) -> dict[str, float]:
        g = dict(self.fixed)
        for vj, cj in zip(v, self.coef):
            for t, c in cj.items():
                g[t] = g.get(t, 0.0) + c * float(vj)
        return g


def _gain_map(
    loop: ClosedLoop, base: Mapping[str, float], variables: Sequence[Variable],
    force_reflection: float | None,
) -> _GainMap:
    fixed = {k: float(base.get(k, 0.0)) for k in loop.gain_names}
    coef: list[dict[str, float]] = []
    for v in variables:
        for t in v.targets:
            fixed[t] = 0.0
        coef.append({t: 1.0 for t in v.targets})
    if force_reflection is not None:
        if isinstance(force_reflection, bool) or not isinstance(force_reflection, (int, float)) \
                or not (math.isfinite(force_reflection) and force_reflection > 0):
            raise RequestError(f"force_reflection must be a positive number, got {force_reflection!r}")
        if "master.Kp" not in fixed or "slave.Kp" not in fixed:
            raise RequestError("force_reflection applies to a teleoperator (master.Kp, slave.Kp)")
        if any("slave.Kp" in v.targets for v in variables):
            raise RequestError("force_reflection ties slave.Kp to master.Kp, so slave.Kp "
                               "cannot also be a variable")
        r = float(force_reflection)
        fixed["slave.Kp"] = r * fixed["master.Kp"]
        for c in coef:
            if "master.Kp" in c:
                c["slave.Kp"] = r * c["master.Kp"]
    return _GainMap(fixed, tuple(coef))


def _affine_in_v(aff, gm: _GainMap, rows: Array | None, cols: list[int] | None):
    """``(M at v = 0, [∂M/∂v_j])`` of a closed-loop matrix, with an output/input selection."""
    def sel(M: Array) -> Array:
        out = M if rows is None else rows @ M
        return out if cols is None else out[:, cols]

    M0 = sel(aff.at(gm.fixed))
    Mj = []
    for c in gm.coef:
        d = np.zeros_like(aff.const)
        for t, k in c.items():
            if t in aff.terms:
                d = d + k * aff.terms[t]
        Mj.append(sel(d))
    return M0, Mj


# --------------------------------------------------------------------------- main


@with_single_blas_thread
def lmi_design(
    system: Teleoperator | Effector | LoopPlant,
    base_gains: Mapping[str, float],
    variables: Sequence[Variable],
    *,
    alpha: float = 1.0,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[OutputSpec] | None = None,
    force_reflection: float | None = None,
    control_weight: float | Sequence[float] = 0.0,
    pade_order: int = 3,
    max_iter: int = 100,
    start_points: int = 4096,
    rtol: float = 1e-4,
    margin: float = 1e-7,
    state_feedback: bool = True,
    options: SolverOptions | None = None,
) -> LmiDesign:
    """Structured static gains minimising the H∞ norm from ``inputs`` to ``outputs`` with
    every pole left of ``−alpha``, by the monotone LMI iteration of the module docstring.

    Parameters
    ----------
    system
        A teleoperator (default objective: ``F_h`` to ``x_h − x_e``, m/N), an effector, or a
        bare :class:`~teleop_design.models.closed_loop.LoopPlant`. Channels ``none``,
        ``lag`` and ``pade`` are used as they are; a pure delay (``delay``, or an
        ``extra_delay`` on a ``none``/``pade`` channel) is replaced by a Padé approximant
        (noted in the result).
    base_gains
        Gains not chosen keep these values; a variable starts from its first target's value,
        clipped into its bounds. Keyed like ``"master.Kp"`` (V/m, V/N, V·s/m).
    variables
        The gains to choose, with bounds (``scale`` is not used: the LMIs are affine in the
        gains, which are normalised by their bounds). Tied targets share one value.
    alpha
        Decay rate, 1/s (``≥ 0``): every closed-loop pole must have ``Re s < −alpha``.
    inputs, outputs
        The transfer whose H∞ norm is minimised: input names and output names or
        combinations ``{name: weight}``. Default for a teleoperator ``("F_h",)`` and
        ``(MISMATCH,)``; required otherwise.
    force_reflection
        If given, ``slave.Kp = force_reflection · master.Kp`` throughout.
    control_weight
        ``ρ`` (output unit per control unit, e.g. m/V; one number or one per control): adds
        the outputs ``ρ u`` to the transfer, in this design and in the state-feedback bound.
        Default 0 (the objective as stated); a small weight makes the state-feedback
        problem regular (see :class:`StateFeedbackBound`).
    pade_order
        Order of the Padé approximant replacing a pure delay.
    max_iter
        Step limit of the iteration.
    start_points
        Most grid points the search for a start meeting the decay rate evaluates (when the
        base gains do not).
    rtol
        The iteration has converged when a step lowers ``γ`` by less than ``rtol``
        (relative) twice in a row.
    margin
        ``ε``, the strictness margin (scaled units): ``M ⪯ −ε diag(P, I, I)``, ``Λ ⪯ −ε P``.
    state_feedback
        Also compute :func:`state_feedback_bound`.
    options
        Clarabel settings.

    Returns
    -------
    LmiDesign
        With a :class:`LmiStatus`; solver trouble and infeasibility are outcomes.

    Raises
    ------
    RequestError
        Bad arguments, unknown names, or a loop the method cannot take (a feedthrough from
        the controls to the measurements, i.e. a second-order effector; a lag in series with
        an exact delay).
    """
    t_wall = time.perf_counter()
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not (
        math.isfinite(alpha) and alpha >= 0
    ):
        raise RequestError(f"alpha must be a finite decay rate >= 0 (1/s), got {alpha!r}")
    for name, val, lo in (("max_iter", max_iter, 1), ("start_points", start_points, 1),
                          ("pade_order", pade_order, 1)):
        if isinstance(val, bool) or not isinstance(val, int) or val < lo:
            raise RequestError(f"{name} must be an integer >= {lo}, got {val!r}")
    if pade_order > 10:
        raise RequestError(f"pade_order must be at most 10, got {pade_order}")
    for name, val in (("rtol", rtol), ("margin", margin)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not 0 < val < 1e-2:
            raise RequestError(f"{name} must be a number in (0, 0.01), got {val!r}")
    opts = options or SolverOptions(tol=1e-9)

    notes: list[str] = []
    if isinstance(system, LoopPlant):
        plant = system
    elif isinstance(system, (Teleoperator, Effector)):
        system, notes = _rational(system, pade_order)
        plant = system.loop_plant()
    else:
        raise RequestError(f"system must be a Teleoperator, Effector or LoopPlant, got {system!r}")
    if plant.Cy_delayed:
        raise RequestError("the plant has exact delays; the LMI design needs a rational loop")
    for k in base_gains:
        if k not in plant.structure:
            raise RequestError(
                f"unknown gain {k!r}{suggest(k, list(plant.structure))} "
                f"(gains: {', '.join(plant.structure)})"
            )
    loop = close_loop(plant, base_gains)
    if loop.descriptor:
        raise RequestError(
            "the loop has a feedthrough from the controls to the measurements (a second-order "
            "effector's force sensor), so it is not affine in the gains in standard form; the "
            "LMI design needs effectors of order 5 or 3"
        )
    if inputs is None or outputs is None:
        if not isinstance(system, Teleoperator):
            raise RequestError("give inputs and outputs: the default objective (F_h to "
                               "x_h − x_e) is a teleoperator's")
        inputs = ("F_h",) if inputs is None else inputs
        outputs = (MISMATCH,) if outputs is None else outputs
    inputs, outputs = tuple(inputs), tuple(outputs)
    _check_variables(variables, loop)
    cols, W = _selection(loop, inputs, outputs)
    unit = _unit(loop, inputs, outputs)
    gm = _gain_map(loop, base_gains, variables, force_reflection)

    # Affine data in the variables v, then θ = (v − low)/span.
    low = np.array([v.low for v in variables], float)
    span = np.array([v.high - v.low for v in variables], float)
    raw = {
        "A": _affine_in_v(loop.A, gm, None, None),
        "B": _affine_in_v(loop.B, gm, None, cols),
        "C": _affine_in_v(loop.C, gm, W, None),
        "D": _affine_in_v(loop.D, gm, W, cols),
    }
    rho = _control_weights(control_weight, plant)
    if np.any(rho):
        # z_u = ρ u with u = Σ g K (Cy x + Dyw w): rows affine in the gains as well.
        Wu = np.diag(rho)[rho != 0]
        n_x, n_w = plant.A.shape[0], plant.Bw.shape[1]
        Cu = Affine(np.zeros((len(rho), n_x)), {t: K @ plant.Cy for t, K in plant.structure.items()})
        Du = Affine(np.zeros((len(rho), n_w)), {t: K @ plant.Dyw for t, K in plant.structure.items()})
        for key, aff, cc in (("C", Cu, None), ("D", Du, cols)):
            M0, Mj = raw[key]
            U0, Uj = _affine_in_v(aff, gm, Wu, cc)
            raw[key] = (np.vstack([M0, U0]), [np.vstack([a, b]) for a, b in zip(Mj, Uj)])

    def in_theta(key: str) -> tuple[Array, list[Array]]:
        M0, Mj = raw[key]
        M0 = M0 + sum((lo_ * M for lo_, M in zip(low, Mj)), np.zeros_like(M0))
        return M0, [s * M for s, M in zip(span, Mj)]

    At0, Atj = in_theta("A")
    Bt0, Btj = in_theta("B")
    Ct0, Ctj = in_theta("C")
    Dt0, Dtj = in_theta("D")

    def v_of(th: Array) -> Array:
        return low + span * th

    v0 = np.array([
        min(max(float(base_gains.get(v.targets[0], v.low)), v.low), v.high) for v in variables
    ])
    th0 = (v0 - low) / span

    def at(th: Array) -> tuple[Array, Array, Array, Array]:
        return (
            At0 + sum((t * M for t, M in zip(th, Atj)), np.zeros_like(At0)),
            Bt0 + sum((t * M for t, M in zip(th, Btj)), np.zeros_like(Bt0)),
            Ct0 + sum((t * M for t, M in zip(th, Ctj)), np.zeros_like(Ct0)),
            Dt0 + sum((t * M for t, M in zip(th, Dtj)), np.zeros_like(Dt0)),
        )

    # Scaling.
    A_start = at(th0)[0]
    T, w0 = state_scaling([A_start] + [M for M in Atj if np.any(M)])
    Ti = 1.0 / T

    def sA(M: Array) -> Array:
        return (M * T[None, :]) * Ti[:, None] / w0

    def sB(M: Array) -> Array:
        return M * Ti[:, None] / w0

    def sC(M: Array) -> Array:
        return M * T[None, :]

    A_s, B_s, C_s, D_s = at(th0)
    peak0, _ = _hinf(sA(A_s), sB(B_s), sC(C_s), D_s)
    if not math.isfinite(peak0):
        ws = np.r_[0.0, np.abs(np.linalg.eigvals(sA(A_s)))]
        vals = []
        for w in ws:
            try:
                vals.append(_sigma_max(sA(A_s), sB(B_s), sC(C_s), D_s, float(w)))
            except np.linalg.LinAlgError:
                pass
        finite = [x for x in vals if math.isfinite(x)]
        peak0 = max(finite) if finite else 1.0
    c = power_of_two(peak0) if peak0 > 0 else 1.0
    nb = float(np.linalg.norm(sB(B_s), 2))
    nc = float(np.linalg.norm(sC(C_s), 2))
    beta = power_of_two(math.sqrt(nb * c / nc)) if nb > 0 and nc > 0 else 1.0

    def scale_all(M0: Array, Mj: list[Array], f) -> _Affine:
        return _Affine(f(M0), tuple(f(M) for M in Mj))

    pr = _Problem(
        scale_all(At0, Atj, sA),
        scale_all(Bt0, Btj, lambda M: sB(M) / beta),
        scale_all(Ct0, Ctj, lambda M: sC(M) * beta / c),
        scale_all(Dt0, Dtj, lambda M: M / c),
        float(alpha) / w0,
        float(margin),
        opts,
    )
    scaling = LmiScaling(T.copy(), float(w0), float(c), float(beta), tuple(low.tolist()),
                         tuple(span.tolist()), float(T.max() / T.min()))

    def names_values(th: Array) -> dict[str, float]:
        return {v.name: float(x) for v, x in zip(variables, v_of(th))}

    def decay(th: Array) -> float:
        return -float(np.max(eigvals_scaled(pr.A.at(th)).real)) * w0

    total_solve = 0.0
    start_decay = decay(th0)
    sf = None
    if state_feedback:
        # With a control weight the problem is regular and posed in this design's output
        # scale (or below); without one it is singular and left to its own scaling.
        sf = state_feedback_bound(plant, float(alpha), inputs=inputs, outputs=outputs,
                                  control_weight=control_weight,
                                  output_scale=c if np.any(rho) else None,
                                  margin=margin, options=opts)
        total_solve += sf.solve_time

    def finish(status: LmiStatus, msg: str, th: Array, P: Array | None, g: float,
               hist: list[float], g_start: float, iters: int, n_eval: int,
               times: list[float]) -> LmiDesign:
        Ah, Bh, Ch, Dh = pr.A.at(th), pr.B.at(th), pr.C.at(th), pr.D.at(th)
        nrm, wp = _hinf(Ah, Bh, Ch, Dh)
        gains = gm.gains(v_of(th))
        cert = None
        if P is not None:
            cert = P * (c / (w0 * beta**2)) * Ti[:, None] * Ti[None, :]
        return LmiDesign(
            status, msg, gains, names_values(th), g * c, tuple(hist),
            nrm * c, wp * w0, decay(th), float(alpha), unit, sf, cert,
            gm.gains(v_of(th0)), g_start, start_decay, iters, n_eval,
            total_solve, time.perf_counter() - t_wall, tuple(times), replace(scaling, output=c),
            loop,
            inputs, outputs, tuple(notes),
        )

    # ---------------------------------------------------------------- phase 1: decay rate
    th = th0.copy()
    n_eval = 0
    target = pr.alpha_hat + 2 * pr.eps  # the margin Λ ⪯ −εP needs a little more than α
    if not -_abscissa(pr, th) > target:
        th, n_eval = _decay_search(pr, th0, target, start_points)
        if not -_abscissa(pr, th) > target:
            return finish(
                LmiStatus.INFEASIBLE_START,
                f"no gains in the bounds found with every pole left of −{alpha:g} 1/s; the best "
                f"decay rate found is {decay(th):.6g} 1/s ({n_eval} eigenvalue evaluations on a "
                "grid and a local search: not a proof)",
                th, None, math.inf, [], math.inf, 0, n_eval, [],
            )

    # ---------------------------------------------------------------- phase 2: γ
    P, g, state, msg, ts = _start_certificate(pr, th)
    total_solve += ts
    if state != "ok":
        return finish(LmiStatus.SOLVER_FAILED, f"start certificate: {msg}", th, None,
                      math.inf, [], math.inf, 0, n_eval, [])
    g_start = g * c
    hist = [g * c]  # in SI
    times: list[float] = []
    sigma = _sigma0(pr, P)
    small = 0
    t_grad = 0.0
    status, message = LmiStatus.MAX_ITER, f"{max_iter} steps"
    iters = 0
    while iters < max_iter:
        iters += 1
        times.append(0.0)
        # The step, then retries where it failed or gave no certified decrease: other Young
        # weights, then from a fresh certificate at the same gains (fixed θ, recentred).
        accepted, solved, msg = False, False, ""
        for retry in (1.0, 10.0, 0.1, 0.0):
            P_try, s_try = P, _clip_sigma(sigma * retry)
            if retry == 0.0:
                st_f, Pf, _, gf, ts, _, _ = _step(pr, P, th, sigma, fixed=True)
                total_solve += ts
                times[-1] += ts
                gf = _certified(pr, Pf, th, gf) if st_f == "ok" else math.inf
                if not gf <= g:
                    break
                if gf < g:  # a better certificate at the same gains: keep it (monotone)
                    P, g = Pf, gf
                    hist.append(g * c)
                P_try, s_try = Pf, _sigma0(pr, Pf)
            state, Pn, thn, gn, ts, msg_s, _ = _step(pr, P_try, th, s_try)
            total_solve += ts
            times[-1] += ts
            if state != "ok":
                msg = msg_s
                continue
            solved = True
            gn = _certified(pr, Pn, thn, gn)
            if gn <= g:
                P, sigma, accepted = P_try, s_try, True
                break
        if not accepted:
            if solved:
                status, message = LmiStatus.CONVERGED, (
                    f"no certified decrease at step {iters}, also with other Young weights"
                )
            else:
                status, message = LmiStatus.SOLVER_FAILED, f"step {iters}: {msg}"
            break
        dPn, dNn = _tilde_sizes(pr, P, Pn, th, thn)
        if dPn > 0 and dNn > 0:
            sigma = _clip_sigma(dNn / dPn)
        # Extrapolation along the step: accepted only where it lowers the bound further.
        d = thn - th
        k = 1
        while np.any(d != 0) and k <= _EXTRAPOLATE:
            tht = np.clip(th + 2.0**k * d, 0.0, 1.0)
            if np.array_equal(tht, thn):
                break
            state_t, Pt, _, gt, ts, _, _ = _step(pr, Pn, tht, sigma, fixed=True)
            total_solve += ts
            times[-1] += ts
            gt = _certified(pr, Pt, tht, gt) if state_t == "ok" else math.inf
            if not gt < gn:
                break
            Pn, thn, gn = Pt, tht, gt
            k += 1
        # Projected-gradient search: the gradient of the fixed-θ optimum from the duals, and
        # points θ − t ∇γ (projected on the box) for growing t, accepted only where γ falls.
        Pn, thn, gn, t_grad, ts = _gradient_search(pr, Pn, thn, gn, sigma, t_grad)
        total_solve += ts
        times[-1] += ts
        small = small + 1 if g - gn <= rtol * g else 0
        P, th, g = Pn, thn, gn
        hist.append(g * c)
        if g < 0.25:
            # Rescale the transfer to keep γ̂ near 1: outputs × k (k ≥ 4, a power of two)
            # with (P, γ) → (kP, kγ), which meets the margins again (k ε ≥ ε): monotone.
            k_out = power_of_two(1.0 / g)
            pr = replace(pr, C=_Affine(pr.C.M0 * k_out, tuple(M * k_out for M in pr.C.Mj)),
                         D=_Affine(pr.D.M0 * k_out, tuple(M * k_out for M in pr.D.Mj)))
            c, P, g = c / k_out, P * k_out, g * k_out
        if small >= 2:
            status, message = LmiStatus.CONVERGED, f"relative decrease below {rtol:g} ({iters} steps)"
            break
    # Polish: the best certificate at the final gains (θ fixed, no relaxation; monotone too).
    state, Pp, _, gp, ts, _, _ = _step(pr, P, th, sigma, fixed=True, prox=False)
    total_solve += ts
    gp = _certified(pr, Pp, th, gp) if state == "ok" else math.inf
    if gp <= g:
        P, g = Pp, gp
        hist.append(g * c)
    return finish(status, message, th, P, g, hist, g_start, iters, n_eval, times)


# --------------------------------------------------------------------------- state feedback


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
    if Rm.size == 0 or np.linalg.eigvalsh(_sym(Rm))[0] <= 1e-12 * max(1.0, float(np.abs(Rm).max())):
        return None
    Ri = np.linalg.inv(Rm)
    S = C.T @ Du
    At = A - Bu @ Ri @ S.T
    Qt = _sym(C.T @ C - S @ Ri @ S.T)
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
        P = _sym(np.real(V2 @ np.linalg.inv(V1)))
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
    cons = [_nsd(M), _nsd(L), X >> Xmin]
    prob = cp.Problem(cp.Minimize(g), cons)
    status, t, msg = solve_lmi(prob, options)
    out, msg = solver_outcome(status, msg)
    if out not in (None, CertStatus.INACCURATE) or X.value is None or g.value is None:
        return out or CertStatus.FAILED, None, None, None, math.nan, t, msg
    Xv = R @ _sym(np.asarray(X.value, float)) @ R.T
    Yv = np.asarray(Y.value, float) @ R.T
    Gv = None if G is None else np.asarray(G.value, float)
    return out, _sym(Xv), Yv, Gv, float(g.value), t, msg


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
    bound of :func:`lmi_design` (module docstring). Posed on a balanced, time-scaled system
    (its own diagonal similarity, powers of two) and solved twice: first in coordinates where
    the Riccati solution of the regular problem (``riccati_gamma``) is the identity, then
    recentred at the first solution, the transfer rescaled near the optimum.

    Parameters
    ----------
    plant
        The open loop; ``plant.inputs``/``plant.outputs`` name ``inputs``/``outputs``.
    alpha
        Decay rate, 1/s.
    inputs, outputs
        As for :func:`lmi_design`.
    control_weight
        ``ρ``: the outputs ``ρ u`` are added (output unit per control unit), as in
        :func:`lmi_design`.
    output_scale
        Scale of the transfer in the LMI (output unit per input unit; default: a power of two
        near the open loop's H∞ norm, or its peak). :func:`lmi_design` passes its own.
    margin
        ``ε`` of the strict inequalities, scaled units.
    options
        Clarabel settings.
    """

    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not (
        math.isfinite(alpha) and alpha >= 0
    ):
        raise RequestError(f"alpha must be a finite decay rate >= 0 (1/s), got {alpha!r}")
    if not isinstance(plant, LoopPlant):
        raise RequestError(f"plant must be a LoopPlant, got {plant!r}")
    opts = options or SolverOptions(tol=1e-9)
    loop = close_loop(plant, {})
    cols, W = _selection(loop, inputs, outputs)
    A, Bu = plant.A, plant.Bu
    Bw = plant.Bw[:, cols]
    Cz, Dzu, Dzw = W @ plant.Cz, W @ plant.Dzu, (W @ plant.Dzw)[:, cols]
    rho = _control_weights(control_weight, plant)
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
    gamma_ric = ric[0] if ric is not None else None
    # Output scale: near the optimum (the Riccati infimum) where known, never above the
    # structured design's (the margins then stay implied by the structured ones).
    if ric is not None:
        c = power_of_two(ric[0])
        if output_scale is not None:
            c = min(c, float(output_scale))
    elif output_scale is not None:
        c = float(output_scale)
    else:
        peak, _ = _hinf(Ah, Bw0, Cz0, Dzw)
        c = power_of_two(peak) if math.isfinite(peak) and peak > 0 else 1.0
    nb, nc = float(np.linalg.norm(Bw0, 2)), float(np.linalg.norm(Cz0, 2))
    beta = power_of_two(math.sqrt(nb * c / nc)) if nb > 0 and nc > 0 else 1.0
    Bwh, Czh, Dzuh, Dzwh = Bw0 / beta, Cz0 * beta / c, Dzu0 * beta / c, Dzw / c
    ah = float(alpha) / w0
    # First coordinates: the Riccati solution P_s at 1.001 × its infimum, as the LMI's P:
    # P = β² P_s / (c γ) (the bounded-real lemma in this scaling), X = P⁻¹, x = R z, R = X^(1/2).
    R = np.eye(n)
    if ric is not None:
        g_lev, Ps = ric[0] * 1.001, ric[1]
        Ps = Ps + 1e-6 * float(np.linalg.norm(Ps, 2)) * np.eye(n)  # definite (unobservable modes)
        R, _ = _root(np.linalg.inv(beta**2 / (c * g_lev) * Ps))
    total = 0.0
    best = None
    k = 1.0  # output rescaling of the pass (c / c_pass)
    loose = replace(opts, tol=max(opts.tol, 1e-7))
    for _ in range(2):
        # The second solve is recentred at the first X and its output rescaled to the first
        # γ (never above c: the margins then stay implied by the structured ones).
        for o in (opts, loose):  # a failed solve is retried with a looser tolerance
            out, Xv, Yv, Gv, gv, t, msg = _sf_lmi(Ah, Buh, Bwh, k * Czh, k * Dzuh, k * Dzwh,
                                                   full_info, ah, margin, R, o)
            total += t
            if Xv is not None:
                break
        if Xv is None or not np.all(np.linalg.eigvalsh(Xv) > 0) or not gv > 0:
            break
        best = (out, Xv, Yv, Gv, gv, msg, k)
        k_new = k / min(1.0, power_of_two(gv))
        R, _ = _root(Xv * (k / k_new))  # outputs × k_new/k take X to X k/k_new
        k = k_new
    if best is None:
        why = msg or "no solution"
        if not np.any(Dzu):
            why += (" (no control weight: the problem is singular, its infimum approached only "
                    "with unbounded gains)")
        return StateFeedbackBound(out or CertStatus.FAILED, math.nan, None, math.nan, math.nan,
                                  total, why, gamma_ric)
    out, Xv, Yv, Gv, gv, msg, k = best
    Czh, Dzuh, Dzwh, c = k * Czh, k * Dzuh, k * Dzwh, c / k
    Fh = np.linalg.solve(Xv, Yv.T).T
    F = (N[:, None] * Fh) * Ti[None, :]
    # The witness checked directly (X is far too ill-conditioned at the optimum for a
    # float64 check of the LMI through P = X⁻¹): its poles and its H∞ norm.
    Acl = Ah + Buh @ Fh
    Bcl = Bwh if Gv is None else Bwh + Buh @ Gv
    Dcl = Dzwh if Gv is None else Dzwh + Dzuh @ Gv
    Ccl = Czh + Dzuh @ Fh
    nrm, _ = _hinf(Acl, Bcl, Ccl, Dcl)
    dec = -float(np.max(eigvals_scaled(Acl).real)) * w0
    ok = dec > alpha and nrm <= gv * (1 + 1e-6)
    # CERTIFIED: the witness F meets the decay rate and the bound gamma, evaluated directly.
    st = CertStatus.CERTIFIED if ok else CertStatus.INACCURATE
    notes = [] if ok else [
        f"the witness F has decay rate {dec:.6g} 1/s and H∞ norm {nrm * c:.6g} against gamma "
        f"{gv * c:.6g}"
    ]
    if msg:
        notes.append(msg)
    if not np.any(Dzu):
        notes.append("no control weight: the problem is singular (its infimum, 0, is approached "
                     "only with unbounded gains), so gamma reflects the LMI margins")
    return StateFeedbackBound(st, gv * c, F, nrm * c, dec, total, "; ".join(notes), gamma_ric)


# --------------------------------------------------------------------------- the method

_LMI_TOP = 0.95


@with_single_blas_thread
def lmi_front(spec: DesignSpec, points: int, *, progress: Progress | None = None) -> Front:
    """The front of LMI designs swept over the decay rate (module docstring).

    Each design minimises a certified bound on the H∞ norm from the operator's force to the
    handle-tool mismatch ``x_h − x_e`` (m/N), with every pole left of ``−α``; neither
    stiffness nor drag is its objective, and wherever ``α`` does not bind the design is the
    same H∞-optimal one, so the front has few distinct points. What the method is for is
    said in ``message``: certificate-backed H∞-optimal structured gains, not the trade-off.

    ``extra`` holds ``"alpha"`` (1/s, each value), ``"lmi_status"``, ``"hinf_bound"`` (the
    certified bound of each design, m/N; ``inf`` without one), ``"alpha_binds"`` (whether the
    design's decay rate is within 1 % of ``α``: the constraint shaped it), ``"distinct"``
    (gain sets among the designs that differ by more than 1 % in some variable) and
    ``"errors"``.

    Raises
    ------
    RequestError
        The LMI method cannot take this system (see
        :func:`~teleop_design.design.lmi_design.lmi_design`).
    """
    t0 = time.perf_counter()
    system = spec.scenarios[0].system
    if not isinstance(system, Teleoperator):
        raise RequestError("the 'lmi' front needs a teleoperator (its objective is F_h to the "
                           "master-slave mismatch)")
    kw = {"force_reflection": spec.force_reflection, "state_feedback": False}
    probe = lmi_design(system, spec.base_gains, spec.variables, alpha=1e4, **kw)
    top = probe.decay_rate if probe.status is LmiStatus.INFEASIBLE_START else 1e4
    if not (math.isfinite(top) and top > 0):
        return assemble_front(spec, "lmi", [], count=1, seconds=time.perf_counter() - t0,
                              extra={"alpha": (), "lmi_status": (probe.status.value,)},
                              diagnosis=evaluate_all(spec, [dict(probe.gains)])[0],
                              exhaustive=False)
    alphas = np.linspace(0.0, _LMI_TOP * top, points)
    gain_sets, statuses, bounds, binds = [], [], [], []
    count = 1
    for k, a in enumerate(alphas):
        d = lmi_design(system, spec.base_gains, spec.variables, alpha=float(a), **kw)
        count += 1 + d.iterations + d.start_iterations
        statuses.append(d.status.value)
        bounds.append(float(d.gamma))
        binds.append(bool(math.isfinite(d.gamma) and d.decay_rate <= 1.01 * a))
        if d.status is not LmiStatus.INFEASIBLE_START and math.isfinite(d.gamma):
            gain_sets.append(dict(d.gains))
        if progress is not None:
            progress(0.9 * (k + 1) / len(alphas))
    evals, errors = evaluate_all(spec, gain_sets)
    count += len(evals) * len(spec.scenarios)
    if progress is not None:
        progress(1.0)
    # Designs whose variables all agree within 1 % (or 1e-6 of the variable's range, for
    # values near 0) are one design: the iteration stops where a step lowers the bound by
    # less than 1e-4, and the optimum is flat in the gains.
    def same(g: Mapping[str, float], r: Mapping[str, float]) -> bool:
        return all(abs(g[t] - r[t]) <= 0.01 * max(abs(g[t]), abs(r[t])) + 1e-6 * (v.high - v.low)
                   for v in spec.variables for t in v.targets[:1])

    reps: list[Mapping[str, float]] = []
    for g in gain_sets:
        if not any(same(g, r) for r in reps):
            reps.append(g)
    distinct = len(reps)
    extra = {"alpha": tuple(float(a) for a in alphas), "lmi_status": tuple(statuses),
             "hinf_bound": tuple(bounds), "alpha_binds": tuple(binds), "distinct": distinct,
             "errors": errors}
    if not gain_sets:
        return Front("lmi", tuple(spec.objectives), (), 0.0, reference_point(spec),
                     FrontStatus.FAILED, "no LMI design was found for any decay rate", count,
                     time.perf_counter() - t0, extra)
    front = assemble_front(spec, "lmi", evals, points=points, count=count,
                           seconds=time.perf_counter() - t0, extra=extra, exhaustive=False)
    if front.status is not FrontStatus.OK:
        return front
    best = min(bounds)
    purpose = (
        f"lmi: certificate-backed H∞-optimal gains, not a stiffness-drag trade-off: each "
        f"design minimises a certified bound on |x_h − x_e|/|F_h| (best {best:.4g} m/N) with "
        f"every pole left of −α, α swept over [0, {alphas[-1]:.4g}] 1/s; α shaped "
        f"{sum(binds)} of the {len(alphas)} designs, and they hold {distinct} gain sets "
        "distinct by more than 1 % (where α does not bind the design is the same), so use nlp "
        "or grid for the front"
    )
    return replace(front, message=purpose)
