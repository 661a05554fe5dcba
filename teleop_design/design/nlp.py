"""Pareto fronts by nonlinear programming: CasADi and IPOPT on tracked characteristic roots.

The ε-constraint method: maximise (or minimise) the first objective subject to the second
objective ``<= ε`` (``>= ε`` where it is maximised). The two single-objective optima come
first (multi-start, each made lexicographic: the other objective improved with this one
held), then each ε-level is put in the widest gap of the front found so far (objectives
scaled by their ranges) and solved warm from the gap's end, tracked roots included. Each
level is one smooth NLP with exact first and second derivatives (CasADi SX, IPOPT).

Variables
    ``t ∈ [0, 1]^m``, one per design variable: the gain is ``low + t (high − low)`` on a
    linear scale and ``low (high/low)^t`` on a log scale; tied targets share it and a fixed
    force reflection ratio sets ``slave.Kp`` from ``master.Kp`` (:meth:`DesignSpec.gains`).
Objectives, ``max_drag`` and ``max_mass``
    From the bordered port systems at ``s = 0`` (as :mod:`teleop_design.design.batch`):
    ``K0 = [[−(A + Σ A_τ), −b_f], [c_p, d_pf]]``, ``K1 = E + Σ τ A_τ``,
    ``K2 = −Σ τ²/2 A_τ``; ``K0 y0 = r``, ``K0 y1 = −K1 y0``, ``K0 y2 = −K1 y1 − K2 y0``;
    the force unknown of ``y0``, ``y1``, ``y2`` is the stiffness (N/m), the slew drag
    (N·s/m) and the apparent mass (kg); with the slave's load held (a second border) ``y0``
    gives the intersystem stiffness. The matrices are affine in the gains and balanced by a
    diagonal similarity; the unknowns are NLP variables and the systems equality
    constraints, so IPOPT's factorisation (with pivoting) solves them.
Stability-type constraints
    Imposed on *loop cases*: for every parameter scenario, the nominal loop (stable;
    ``spectral_abscissa``; ``min_damping``), the loop with every gain scaled by
    ``common_gain_margin`` (stable), the loop with both channel delays replaced by
    ``T = 0.5`` and ``1.0 × delay_max`` (stable), the loop in contact with ``Ke = Ke_max``
    (stable). The roots of a case that could bind are NLP variables ``s = ω_r z`` with their
    right null vector ``v``: ``M(s, g) v = 0``, ``M(s) = s E − A(g) − Σ_τ e^(−sτ) A_τ(g)``
    (the exact delay system, in descriptor form so that it stays affine in the gains), and
    ``cᴴ v = 1``. Each case is balanced by one diagonal similarity (the roots do not
    change), time is scaled root by root by ``ω_r`` (the root's modulus when last seated, at
    least ``1e-3 ‖A‖``), the residual is divided by ``ω_r + ‖A‖``, and ``c = v/‖v‖²`` is
    re-seated before each solve (``ω_r`` and ``c`` are NLP parameters, so nothing is rebuilt;
    unused root slots are held at fixed values). On a root: stable ``Re z <= −1e-6``;
    spectral abscissa ``Re s <= σ_max − 1e-6 ω_r``; damping ``Re z √(1 − ζ²) ± ζ Im z <=
    −1e-6`` (the sector ``−Re s >= ζ |s|``, linear in ``z``). Tracked roots of a case stay
    1 % apart (else a root variable slides onto a neighbouring root that meets the
    constraints). A tracked root that moves far from every bound (``Re s < −0.5 ω_r``) or
    reaches a branch point (a double root, where it is not smooth in the gains and IPOPT
    stalls) is dropped and the level solved again.

Branches
    A front of several variables can run along several local fronts (different active
    sets: a force gain on one side or the other), and warm starts keep each level on its
    neighbour's. After the sweep: for three or more variables, :data:`PROBE_STARTS` random
    starts at each of :data:`PROBE_LEVELS`, whose verified points that beat the front there
    become seeds; then a pass up the front and a pass down it re-solve each level warm from
    its nearest neighbour (front point or seed) on the side the pass comes from, and a
    solution better by :data:`IMPROVE_REL` that passes the check replaces the level's point.
    A better local front so spreads, one level at a time, over the whole front in one pass.

Verification (an active-set loop)
    Only tracked roots are constrained, and stability must hold on whole intervals (every
    gain scale in ``[1, γ)``, every delay in ``[0, T_max]``, every ``Ke`` in
    ``[0, Ke_max]``), so every solution is checked by :func:`~teleop_design.design.evaluate`
    (the exact, independent analysis). Where it fails, the exact rightmost roots of the
    failing cases (:func:`~teleop_design.analysis.delay.characteristic_roots`) that violate
    and are not tracked are added; if there are none, a new case is added inside the failing
    interval (at the gain scale, delay or ``Ke`` with the rightmost root), and the level is
    solved again, up to :data:`ROUNDS` solves. Only points that ``evaluate`` finds feasible
    go on the front.

Counting
    ``Front.evaluations``: every call of the NLP functions (objective, constraints, their
    derivatives, the Lagrangian Hessian) counts one model evaluation per loop case and per
    port system in it; one :func:`evaluate` counts one per scenario (as the ``grid`` method
    counts it); one root computation of one loop counts one.

``min_force_reflection`` and ``max_force_reflection`` are linear in the unknowns of the
held port system (``f_env − r k_is >= 0``, ``f_env = −F_e``), scaled by ``k_is`` at the start.

The ``llewellyn`` constraint is not smooth in this form (a condition over all frequencies):
the NLP does not model it, the check enforces it (designs failing it are dropped). The
``force_bandwidth`` objective is not supported (the first crossing of a level over
frequency); use the ``grid`` method.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from .._threads import with_single_blas_thread
from ..analysis.delay import characteristic_roots
from ..errors import RequestError, TeleopError
from ..models.channel import Channel
from ..models.closed_loop import Affine, ClosedLoop
from ..models.system import Effector, System, Teleoperator
from .base import (
    Progress,
    assemble_front,
    binding_constraint,
    reference_point,
    unmeetable_limit,
)
from .evaluate import evaluate
from .result import ConstraintValue, Evaluation, Front, FrontStatus
from .spec import SENSE, DesignSpec

__all__ = ["NlpStatus", "NlpPoint", "nlp_point", "nlp_front", "ROUNDS", "STARTS"]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

ROUNDS = 4
"""Verification rounds per level: solve, check exactly, add what failed, solve again."""
STARTS = 3
"""Starts of each single-objective solve: the given start and ``STARTS − 1`` random ones."""
DELAY_FRACTIONS = (0.5, 1.0)
"""Delays (fractions of ``delay_max``) at which stability is imposed from the start."""
TRACK = 6
"""Rightmost roots (conjugates counted) of each case considered for tracking at the start."""
SEED_NODES = 60
"""Chebyshev nodes at most for the roots tracked from the start: they resolve every root
with ``|s| τ <= 42`` (2100 rad/s at 20 ms), where the roots that can bind are; a long delay
otherwise asks for hundreds of nodes for roots far to the left (the check finds any root
the seeds miss, with the full rule)."""
RELEVANT = 0.5
"""Roots tracked from the start: the rightmost, and those with ``Re s > −RELEVANT ω_r``."""
PROBE_LEVELS = (0.25, 0.5, 0.75)
"""Where the probes of a problem of three or more variables sit: the ε of the level at
these fractions of the levels sorted by ε (the levels are spread evenly along the front)."""
PROBE_STARTS = 4
"""Random starts at each probe level."""
IMPROVE_REL = 1e-6
"""A re-solved level replaces its point when its first objective is better by more than this
(relative) and it passes the check."""

_MARGIN = 1e-6  # back-off on the scaled roots: Re z <= −1e-6 (|s| ≈ ω_r)
_SMOOTH_BACKOFF = 1e-7  # relative back-off of max_drag, max_mass
_FLOOR = 1e-3  # ω_r >= _FLOOR · ‖A‖
_BRANCH = 1e-6  # |wᴴ M'(s) v| <= _BRANCH ‖M'(s)‖: a double root
_SLOTS = 4  # root slots of a case at least
_PULL = 1.0  # a multiplier above this on a far root's equations: it held the solution
_APART = 1e-2  # tracked roots of one case keep |s_i − s_j| >= _APART · mean ω_r
_IPOPT = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "show_eval_warnings": False,  # a NaN evaluation is IPOPT's Invalid_Number_Detected, reported
    "ipopt.tol": 1e-8,
    "ipopt.acceptable_tol": 1e-6,
    "ipopt.constr_viol_tol": 1e-9,
    "ipopt.acceptable_constr_viol_tol": 1e-9,
    "ipopt.max_iter": 100,
    "ipopt.mu_strategy": "adaptive",
}
_OK_STATUS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class NlpStatus(Enum):
    """Outcome of one NLP level."""

    OPTIMAL = "optimal"
    """A local optimum that the independent check found feasible."""
    INFEASIBLE = "infeasible"
    """IPOPT found no feasible point from this start (``message`` names the closest miss)."""
    FAILED = "failed"
    """The solver failed, or its point did not pass the check within :data:`ROUNDS`."""


@dataclass(frozen=True)
class NlpPoint:
    """One solved level of the ε-constraint problem.

    Attributes
    ----------
    status
        The outcome; only :attr:`NlpStatus.OPTIMAL` points are verified.
    values
        Design variable values by name (their units: V/m, V/N, V·s/m).
    gains
        The full gain set.
    objectives
        Objective values (SI), from the independent check when there was one, else from the
        NLP.
    evaluation
        The independent check (:func:`evaluate`) of the returned point, or ``None`` where the
        solver produced no point worth checking.
    bound
        The ε of the level (unit of the second objective), ``None`` for the unconstrained
        optimum.
    bound_active
        Whether the second objective sits on ``bound`` (relative 1e-6).
    active
        Constraints the NLP found binding (tracked roots on their bound, smooth constraints
        on theirs) and those :func:`evaluate` flags active.
    message
        What happened, naming the constraint at fault where there is one.
    evaluations
        Model evaluations spent (see the module docstring).
    solves
        Verification rounds of this level: 1 where the first solution passed the check, one
        more per round that tracked what the check found violated.
    iterations
        IPOPT iterations over every run.
    seconds
        Wall time, s.
    """

    status: NlpStatus
    values: Mapping[str, float]
    gains: Mapping[str, float]
    objectives: Mapping[str, float]
    evaluation: Evaluation | None
    bound: float | None
    bound_active: bool
    active: tuple[str, ...]
    message: str
    evaluations: int
    solves: int
    iterations: int
    seconds: float
    warm: Any = field(default=None, repr=False, compare=False)
    """Opaque warm-start state (the formulation and its tracked roots) for the next level."""

    @property
    def verified(self) -> bool:
        """Whether the level was solved and the independent check found every constraint met."""
        return (self.status is NlpStatus.OPTIMAL and self.evaluation is not None
                and self.evaluation.feasible)


# ============================================================================ public API


@with_single_blas_thread
def nlp_point(
    spec: DesignSpec,
    bound_on_second_objective: float | None,
    start: NlpPoint | Mapping[str, float] | Sequence[float] | None = None,
    *,
    optimize: Literal[0, 1] = 0,
) -> NlpPoint:
    """Solve one level of the ε-constraint problem and verify it independently.

    Parameters
    ----------
    spec
        The design problem.
    bound_on_second_objective
        ``ε``: the second objective must be ``<= ε`` (``>= ε`` where it is maximised), in its
        unit; ``None`` leaves it free.
    start
        A previous :class:`NlpPoint` (a warm start: its tracked roots and loop cases too),
        variable values (by name or in variable order), or ``None`` for the base gains
        clipped into the bounds.
    optimize
        Which objective to optimise: 0 (the first, the ε-constraint problem) or 1 (the second
        alone; the bound then does not apply).

    Raises
    ------
    RequestError
        An objective the NLP cannot express, a start of the wrong length or outside the
        bounds' scale, a bad bound.
    """
    if optimize not in (0, 1):
        raise RequestError(f"optimize must be 0 or 1, got {optimize!r}")
    if bound_on_second_objective is not None and not math.isfinite(bound_on_second_objective):
        raise RequestError(f"the bound must be a finite number, got {bound_on_second_objective!r}")
    t0 = time.perf_counter()
    if isinstance(start, NlpPoint) and isinstance(start.warm, _Warm) and start.warm.form.spec is spec:
        form, state = start.warm.form, start.warm.state
    else:
        form = _Formulation(spec)
        state = form.initial_state(_start_vector(spec, start))
    pt = form.level(state, bound_on_second_objective, optimize)
    return replace(pt, seconds=time.perf_counter() - t0)


@with_single_blas_thread
def nlp_front(
    spec: DesignSpec,
    points: int,
    *,
    progress: Progress | None = None,
    rng: np.random.Generator | None = None,
    workers: int = 1,
) -> Front:
    """The Pareto front of ``spec.objectives`` by an ε-constraint sweep of NLPs.

    The single-objective optima come first: the first from :data:`STARTS` starts (the base
    gains clipped into the bounds and random points of the box), the second from the first
    optimum, the base gains and ``STARTS − 1`` random points; each is made lexicographic
    and checked, best first, until one passes. Then ``points − 2`` ε-levels between them,
    each in the widest gap of the front so far (each objective scaled by its range over the
    front), warm started from the gap's end (its gains and tracked roots). Every point on
    the front passed :func:`evaluate`; the front keeps the non-dominated ones, sorted by the
    first objective, with the hypervolume against the problem's reference
    (:func:`~teleop_design.design.base.reference_point`).

    Parameters
    ----------
    spec
        The design problem.
    points
        Points to compute, both optima included (at least 2); the front has at most this
        many.
    progress
        Called with the fraction done (0 to 1) after each solve.
    rng
        Random generator for the extra starts (default ``np.random.default_rng(0)``).
    workers
        Processes for the independent checks of the levels (they cost more than the solves):
        1 checks in this process; more fork that many workers (where the platform forks;
        else 1), which run while the levels are solved. The front is the same.

    Returns
    -------
    Front
        ``status`` OK with at least one verified point; INFEASIBLE when no start reached a
        feasible design (``message`` names the binding constraint, with its value at the
        closest design); FAILED when the solver failed without a point to check. ``extra``:
        ``"starts"`` (single-objective solves), ``"levels"`` (ε-levels asked for),
        ``"cases"`` (the loops whose roots were constrained, added ones included),
        ``"unverified"`` (levels without a verified point: not converged, or failed the
        check), ``"second_optimum"`` (whether the second objective's optimum was verified;
        without it the front is the first optimum alone), ``"rounds"`` (IPOPT runs).

    Raises
    ------
    RequestError
        ``points < 2``, or an objective the NLP cannot express.
    """
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise RequestError(f"points must be an integer of at least 2, got {points!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise RequestError(f"workers must be a positive integer, got {workers!r}")
    points = int(points)
    t0 = time.perf_counter()
    rng = np.random.default_rng(0) if rng is None else rng
    form = _Formulation(spec)
    total = 2 * STARTS + 2 * points - 2
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(min(done / total, 1.0))

    base = _start_vector(spec, None)
    randoms = [rng.uniform(0.0, 1.0, len(spec.variables)) for _ in range(2 * (STARTS - 1))]
    tried: list[NlpPoint] = []
    # the first objective's optimum: every start solved, then checked best first until one
    # passes (it is a point of the front)
    first = [form.solve(form.initial_state(x), None, 0) for x in [base] + randoms[: STARTS - 1]]
    for _ in first:
        tick()
    a = None
    for sol in sorted(first, key=lambda x: _rank(spec, x)):
        pt = form.check(_lexicographic(form, sol), time.perf_counter(), form.evaluations)
        tried.append(pt)
        if pt.verified:
            a = pt
            break
    if a is None:
        if progress is not None:
            progress(1.0)
        return _no_front(spec, form, tried, t0)
    # the second objective's optimum, the other end of the ε range: from the first optimum,
    # the base gains and random points; checked best first like the first
    seeds = [a.warm.state, form.initial_state(base)]
    seeds += [form.initial_state(x) for x in randoms[STARTS - 1:]]
    second = []
    for st in seeds:
        second.append(form.solve(st, None, 1))
        tick()
    b = None
    for sol in sorted(second, key=lambda x: _rank(spec, x)):
        if not sol.converged:
            break
        pt = form.check(_lexicographic(form, sol), time.perf_counter(), form.evaluations)
        tick()
        if pt.verified:
            b = pt
            break
    found: list[NlpPoint] = [a]
    unverified = 0
    if b is not None:
        found.append(b)
        jobs: list[tuple[_Solved, Any]] = []
        with _Checker(spec, workers) as checker:
            for sol in _levels(form, a, b, points - 2, tick):
                jobs.append((sol, checker.submit(form.gains(sol.state.t))))
            for sol, job in jobs:
                ev = checker.result(job)
                form.evaluations += _evaluate_cost(spec)
                pt = form.check(sol, time.perf_counter(), form.evaluations, ev)
                tick()
                if pt.verified:
                    found.append(pt)
                else:
                    unverified += 1
        unverified += points - 2 - len(jobs)
        found, improved, probes = _improve(form, found, rng, len(spec.variables) >= 3)
    else:
        unverified = points - 2
        improved = probes = 0
    extra: dict[str, object] = {"starts": 2 * STARTS + 1, "levels": points - 2,
                                "unverified": unverified, "second_optimum": b is not None,
                                "rounds": form.rounds, "improved": improved, "probes": probes,
                                "cases": tuple(c.label for c in form.cases)}
    if progress is not None:
        progress(1.0)
    return _make_front(spec, form, found, t0, extra)


# ============================================================================ formulation


@dataclass
class _Warm:
    form: _Formulation
    state: _State


@dataclass
class _Root:
    s: complex  # rad/s, Im s >= 0
    v: CArray  # right null vector in the case's balanced coordinates


@dataclass
class _State:
    t: Array
    roots: list[list[_Root]]


@dataclass
class _Solved:
    """One IPOPT run, not yet checked."""

    state: _State
    status: str  # IPOPT's return status
    converged: bool
    active: tuple[str, ...]
    iterations: int
    objectives: dict[str, float]  # from the NLP's own formulas
    bound: float | None
    which: int
    keep: float | None = None  # the first objective held at least this good


@dataclass
class _Lifted:
    """A matrix affine in the design variables: ``const + Σ_k φ_k terms[k]``."""

    const: Array
    terms: dict[int, Array]

    def num(self, phi: Array) -> Array:
        out = self.const.copy()
        for k, M in self.terms.items():
            out = out + phi[k] * M
        return out

    def sym(self, phi: Any) -> Any:
        import casadi as ca

        out = ca.sparsify(ca.DM(self.const))
        for k, M in self.terms.items():
            out = out + phi[k] * ca.sparsify(ca.DM(M))
        return out

    def balanced(self, d: Array) -> _Lifted:
        """``D⁻¹ M D`` with ``D = diag(d)``."""
        def f(M: Array) -> Array:
            return (M / d[:, None]) * d[None, :]

        return _Lifted(f(self.const), {k: f(M) for k, M in self.terms.items()})


@dataclass
class _Case:
    """One closed loop on which root constraints act."""

    kind: Literal["nominal", "common_gain_margin", "delay_max", "Ke_max"]
    scenario: str
    value: float  # γ, T (s) or Ke (N/m); 1.0 for the nominal loop
    loop: ClosedLoop
    gain_scale: float
    E: Array
    A: _Lifted  # balanced
    delayed: list[tuple[float, _Lifted]]  # balanced
    norm: float  # ‖A‖ + Σ‖A_τ‖ (balanced, at the start), 1/s
    damping: bool
    abscissa: float | None

    @property
    def label(self) -> str:
        if self.kind == "nominal":
            return self.scenario
        what = {"common_gain_margin": f"gains × {self.value:g}",
                "delay_max": f"channel delay {self.value * 1e3:g} ms",
                "Ke_max": f"Ke = {self.value:g} N/m"}[self.kind]
        return f"{self.scenario}, {what}"

    def constraint_name(self) -> str:
        return "stable" if self.kind == "nominal" else self.kind

    def floor(self) -> float:
        return _FLOOR * self.norm

    def omega_r(self, s: complex) -> float:
        return max(abs(s), self.floor())

    def matrices(self, phi: Array) -> tuple[Array, list[tuple[float, Array]]]:
        return self.A.num(phi), [(t, M.num(phi)) for t, M in self.delayed]

    def char_matrix(self, phi: Array, s: complex) -> CArray:
        A, dl = self.matrices(phi)
        M = s * self.E - A
        for tau, D in dl:
            M = M - np.exp(-s * tau) * D
        return M

    def null_vector(self, phi: Array, s: complex) -> CArray:
        _, _, Vh = np.linalg.svd(self.char_matrix(phi, s))
        v = Vh[-1].conj()
        if abs(s.imag) == 0.0:
            v = v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))
            v = v.real.astype(complex)
        return v / np.linalg.norm(v)


@dataclass
class _Port:
    """A bordered port system of one scenario's nominal loop (objectives and smooth limits)."""

    scenario: str
    K0: _Lifted
    K1: _Lifted
    K2: _Lifted
    rhs: Array
    index: int  # the force unknown
    scale: float  # y[index] = scale · y_b[index]
    stiffness_rhs: Array | None
    stiffness_K0: _Lifted | None
    stiffness_scale: float
    row_scale: Array  # 1 / the size of each row of K0, K1, K2 at the start
    stiffness_row_scale: Array | None
    held_force_scale: float = 1.0  # F_e = held_force_scale · z_b[index + 1] (held system)
    stiffness_ref: float = 1.0  # |k_is| at the start, N/m (scales the force-reflection rows)


class _Formulation:
    """Loop cases, port systems and the IPOPT solvers (cached by the tracked-root layout)."""

    def __init__(self, spec: DesignSpec) -> None:
        for name in spec.objectives:
            if name == "force_bandwidth":
                raise RequestError(
                    "the nlp method cannot optimise 'force_bandwidth' (the first 3 dB crossing "
                    "over frequency is not a smooth function of the gains); use method 'grid'"
                )
        self.spec = spec
        self.m = len(spec.variables)
        self.cases: list[_Case] = []
        self._solvers: dict[tuple[int, ...], Any] = {}
        self.evaluations = 0
        self.rounds = 0
        self.capacity: list[int] = []
        phi0 = self.phi(_start_vector(spec, None))
        c = spec.constraints
        self.ports: dict[str, _Port] = {}
        for sc in spec.scenarios:
            sys_ = sc.system
            self._add_case("nominal", sc.name, 1.0, sys_, 1.0, phi0)
            if c.common_gain_margin is not None:
                self._add_case("common_gain_margin", sc.name, c.common_gain_margin, sys_,
                               c.common_gain_margin, phi0)
            if c.delay_max is not None and c.delay_max > 0 and isinstance(sys_, Teleoperator):
                for f in DELAY_FRACTIONS:
                    T = f * c.delay_max
                    self._add_case("delay_max", sc.name, T, _with_delay(sys_, T), 1.0, phi0)
            if c.Ke_max is not None and c.Ke_max > 0:
                ke_sys = _with_ke(sys_, c.Ke_max)
                if ke_sys is not None:
                    self._add_case("Ke_max", sc.name, c.Ke_max, ke_sys, 1.0, phi0)
            need = set()
            if sc.name == spec.scenarios[0].name:
                need |= set(spec.objectives)
            if c.max_drag is not None:
                need.add("drag")
            if c.max_mass is not None:
                need.add("mass")
            if c.min_force_reflection is not None or c.max_force_reflection is not None:
                need.add("intersystem_stiffness")
            if need:
                self.ports[sc.name] = _port(sys_, spec, need, sc.name, phi0)

    # ------------------------------------------------------------------ variables

    def phi(self, t: Array) -> Array:
        out = np.empty(self.m)
        for k, v in enumerate(self.spec.variables):
            out[k] = _phi_num(v.scale, v.low, v.high, float(t[k]))
        return out

    def gains(self, t: Array) -> dict[str, float]:
        return self.spec.gains([float(x) for x in self.phi(t)])

    # ------------------------------------------------------------------ cases

    def _add_case(self, kind: Any, scenario: str, value: float, system: System, gamma: float,
                  phi0: Array) -> _Case:
        loop = system.closed_loop(self.spec.base_gains)
        gmap = _gain_map(self.spec, loop)
        A = _lift(loop.A, gmap, gamma)
        dl = [(float(tau), _lift(M, gmap, gamma)) for tau, M in loop.delayed]
        E = np.asarray(loop.E, float)
        if np.any(E - np.diag(np.diag(E))):
            raise RequestError("the nlp method needs a loop with a diagonal E")
        A_num = A.num(phi0)
        S = np.abs(A_num) + sum((np.abs(M.num(phi0)) for _, M in dl), np.zeros_like(A_num))
        S = S + np.abs(E)
        d = _balance_vector(S)
        Ab = A.balanced(d)
        dlb = [(tau, M.balanced(d)) for tau, M in dl]
        norm = float(np.linalg.norm(Ab.num(phi0), 2)
                     + sum(np.linalg.norm(M.num(phi0), 2) for _, M in dlb))
        c = self.spec.constraints
        nominal = kind == "nominal"
        case = _Case(kind, scenario, value, loop, gamma, E, Ab, dlb, max(norm, 1e-300),
                     nominal and c.min_damping is not None,
                     c.spectral_abscissa if nominal else None)
        self.cases.append(case)
        return case

    def exact_roots(self, case: _Case, phi: Array, count: int, max_nodes: int = 200) -> CArray:
        """Rightmost roots of a case (upper half-plane and real ones), rad/s."""
        g = {k: case.gain_scale * v for k, v in self.spec.gains(list(phi)).items()}
        r = case.loop.realize(g)
        self.evaluations += 1
        roots = characteristic_roots(r.A, r.delayed, count=count, max_nodes=max_nodes).roots
        return roots[roots.imag >= 0]

    def initial_state(self, t: Array) -> _State:
        t = np.clip(np.asarray(t, float), 0.0, 1.0)
        phi = self.phi(t)
        roots = [self._seed_roots(case, phi) for case in self.cases]
        return _State(t, roots)

    def _seed_roots(self, case: _Case, phi: Array) -> list[_Root]:
        """Those of the :data:`TRACK` rightmost roots that could bind: real part above
        ``−RELEVANT ω_r`` (damping below about ``RELEVANT``, or a real root within
        ``RELEVANT`` of the floor frequency). Tracking roots far from every bound only adds
        branch points (where two real roots meet) at which the NLP would stall; a root that
        comes to matter is found by the check and tracked then."""
        roots = self.exact_roots(case, phi, TRACK, SEED_NODES)
        keep = [s for s in roots if s.real / case.omega_r(complex(s)) > -RELEVANT]
        return [_Root(complex(s), case.null_vector(phi, complex(s))) for s in keep]

    def _complete(self, state: _State, phi: Array) -> None:
        """Seed the roots of the cases added since ``state`` was made (by the check of
        another level): a state has one root list per case."""
        while len(state.roots) < len(self.cases):
            state.roots.append(self._seed_roots(self.cases[len(state.roots)], phi))

    def _far_roots(self, state: _State) -> set[tuple[int, int]]:
        """Tracked roots that have moved far from every bound (``Re s < −RELEVANT ω_r``)."""
        return {(ci, ri) for ci, (case, roots) in enumerate(zip(self.cases, state.roots))
                for ri, r in enumerate(roots) if r.s.real < -RELEVANT * case.omega_r(r.s)}

    def _branch_points(self, state: _State) -> list[tuple[int, int]]:
        """Tracked roots at a branch point (a double root: ``wᴴ M'(s) v ≈ 0``), where the root
        is not a smooth function of the gains and IPOPT stalls."""
        phi = self.phi(state.t)
        out = []
        for ci, (case, roots) in enumerate(zip(self.cases, state.roots)):
            _, dl = case.matrices(phi)
            for ri, r in enumerate(roots):
                U, _, Vh = np.linalg.svd(case.char_matrix(phi, r.s))
                w, v = U[:, -1], Vh[-1].conj()
                dM = case.E + sum((tau * np.exp(-r.s * tau) * D for tau, D in dl),
                                  np.zeros_like(case.E, dtype=complex))
                if abs(w.conj() @ dM @ v) <= _BRANCH * np.linalg.norm(dM, 2):
                    out.append((ci, ri))
        return out

    # ------------------------------------------------------------------ one level

    def level(self, state: _State, bound: float | None, which: int) -> NlpPoint:
        """Solve one level and check it (with the active-set rounds)."""
        t0, ev0 = time.perf_counter(), self.evaluations
        return self.check(self.solve(state, bound, which), t0, ev0)

    def solve(self, state: _State, bound: float | None, which: int,
              keep: float | None = None) -> _Solved:
        """One IPOPT run from ``state`` (the ε-constraint applies only with ``which == 0``;
        ``keep`` holds the first objective at least that good, for a lexicographic step)."""
        state = _State(state.t.copy(), [list(r) for r in state.roots])
        phi = self.phi(state.t)
        self._complete(state, phi)
        eps = bound if which == 0 else None
        iters = 0
        for _ in range(3):
            sol = self._solve(state, eps, which, keep)
            self.rounds += 1
            iters += sol["iterations"]
            state = sol["state"]
            far = self._far_roots(state)
            stuck = set(self._branch_points(state)) | far
            for ci, ri in sorted(stuck, reverse=True):
                del state.roots[ci][ri]
            if any(k not in far or sol["pull"].get(k, 0.0) > _PULL for k in stuck):
                # a root at a branch point, or a root far from every bound whose equations
                # held the solution (it met another root there): solve again without it
                # (the check tracks it again if it comes to matter)
                continue
            if sol["status"] not in _OK_STATUS and sol["violation"] <= 1e-9:
                # IPOPT gave up at a feasible point (a restoration phase that ended there):
                # solve again from it
                continue
            break
        converged = sol["status"] in _OK_STATUS
        return _Solved(sol["state"], sol["status"], converged, sol["active"], iters,
                       self.objective_values(sol["state"].t), bound, which, keep)

    def check(self, sol: _Solved, t0: float, ev0: int, ev: Evaluation | None = None) -> NlpPoint:
        """Verify a solved level by :func:`evaluate`; where it fails, track what failed and
        solve again (up to :data:`ROUNDS` solves in all). ``ev``: the check of ``sol`` if
        already made."""
        spec = self.spec
        iters, solves = sol.iterations, 1
        msg = ""
        for k in range(ROUNDS):
            if ev is None:
                ev = _safe_evaluate(spec, self.gains(sol.state.t))
                self.evaluations += _evaluate_cost(spec)
            if not sol.converged:
                kind = NlpStatus.INFEASIBLE if "Infeasible" in sol.status else NlpStatus.FAILED
                what = (" (the model evaluated to NaN or inf at a trial point)"
                        if sol.status == "Invalid_Number_Detected" else "")
                msg = f"IPOPT: {sol.status}{what}; {_violations(ev)}"
                return self._point(kind, sol, ev, msg, ev0, (solves, iters), t0)
            if ev is not None and ev.feasible:
                return self._point(NlpStatus.OPTIMAL, sol, ev, f"IPOPT: {sol.status}", ev0,
                                   (solves, iters), t0)
            if ev is None:
                msg = "the independent check failed at the solver's point"
                break
            msg = f"not verified after {k + 1} solves: {_violations(ev)}"
            if k + 1 == ROUNDS or not self._augment(sol.state, ev):
                break
            sol = self.solve(sol.state, sol.bound, sol.which, sol.keep)
            iters += sol.iterations
            solves += 1
            ev = None
        return self._point(NlpStatus.FAILED, sol, ev, msg, ev0, (solves, iters), t0)

    def _point(self, status: NlpStatus, sol: _Solved, ev: Evaluation | None, msg: str,
               ev0: int, runs: tuple[int, int], t0: float) -> NlpPoint:
        spec = self.spec
        phi = self.phi(sol.state.t)
        values = {v.name: float(x) for v, x in zip(spec.variables, phi)}
        gains = spec.gains(values)
        if ev is not None and all(math.isfinite(ev.objectives.get(n, math.nan))
                                  for n in spec.objectives):
            objs = dict(ev.objectives)
        else:
            objs = dict(sol.objectives)
        names = set(sol.active)
        order = []
        if ev is not None:
            names |= {cv.name for cv in ev.constraints if cv.active}
            order = [cv.name for cv in ev.constraints]
        on_bound = False
        if sol.bound is not None and sol.which == 0:
            j1 = objs[spec.objectives[1]]
            on_bound = abs(j1 - sol.bound) <= 1e-6 * max(abs(sol.bound), 1e-300)
        act = tuple(sorted(names, key=lambda n: (order.index(n) if n in order else len(order), n)))
        return NlpPoint(status, values, gains, objs, ev, sol.bound if sol.which == 0 else None,
                        on_bound, act, msg, self.evaluations - ev0, runs[0], runs[1],
                        time.perf_counter() - t0, _Warm(self, sol.state))

    # ------------------------------------------------------------------ numeric objectives

    def objective_values(self, t: Array) -> dict[str, float]:
        port = self.ports[self.spec.scenarios[0].name]
        vals = _port_values(port, _port_unknowns(port, self.phi(t)))
        return {n: float(vals[n]) for n in self.spec.objectives}

    def _phi_sym(self, t: Any) -> Any:
        import casadi as ca

        out = []
        for k, v in enumerate(self.spec.variables):
            if v.scale == "log":
                out.append(v.low * ca.exp(t[k] * math.log(v.high / v.low)))
            else:
                out.append(v.low + t[k] * (v.high - v.low))
        return ca.vertcat(*out)

    # ------------------------------------------------------------------ the NLP

    def _solver(self, layout: tuple[int, ...]) -> Any:
        if layout in self._solvers:
            return self._solvers[layout]
        import casadi as ca

        spec = self.spec
        N = [c.E.shape[0] for c in self.cases]
        t = ca.SX.sym("t", self.m)
        phi = self._phi_sym(t)
        xs = [t]
        ps = []
        g: list[Any] = []
        kinds: list[tuple[str, int, int, str]] = []  # (kind, case index, root index, what)
        for ci, (case, count) in enumerate(zip(self.cases, layout)):
            n = N[ci]
            A = case.A.sym(phi)
            dl = [(tau, M.sym(phi)) for tau, M in case.delayed]
            E = ca.DM(case.E)
            seated: list[tuple[Any, Any, Any]] = []
            for ri in range(count):
                z = ca.SX.sym(f"z{ci}_{ri}", 2)
                vr = ca.SX.sym(f"vr{ci}_{ri}", n)
                vi = ca.SX.sym(f"vi{ci}_{ri}", n)
                om = ca.SX.sym(f"w{ci}_{ri}")
                cr = ca.SX.sym(f"cr{ci}_{ri}", n)
                cim = ca.SX.sym(f"ci{ci}_{ri}", n)
                on = ca.SX.sym(f"on{ci}_{ri}")  # 1: a tracked root; 0: a spare slot
                pin = ca.SX.sym(f"pin{ci}_{ri}", 2 + 2 * n)  # where a spare slot is held
                xs += [z, vr, vi]
                ps += [om, cr, cim, on, pin]
                sig, w = om * z[0], om * z[1]
                re = sig * ca.mtimes(E, vr) - w * ca.mtimes(E, vi) - ca.mtimes(A, vr)
                im = sig * ca.mtimes(E, vi) + w * ca.mtimes(E, vr) - ca.mtimes(A, vi)
                for tau, D in dl:
                    ex = ca.exp(-sig * tau)
                    co, si = ex * ca.cos(w * tau), ex * ca.sin(w * tau)
                    Dr, Di = ca.mtimes(D, vr), ca.mtimes(D, vi)
                    re = re - (co * Dr + si * Di)
                    im = im - (co * Di - si * Dr)
                scale = 1.0 / (om + case.norm)
                off = 1 - on
                g += [on * re * scale + off * (vr - pin[2: 2 + n]),
                      on * im * scale + off * (vi - pin[2 + n:]),
                      on * (ca.dot(cr, vr) + ca.dot(cim, vi) - 1.0) + off * (z[0] - pin[0]),
                      on * (ca.dot(cr, vi) - ca.dot(cim, vr)) + off * (z[1] - pin[1])]
                kinds += [("eq", ci, ri, "")] * (2 * n + 2)
                g.append(z[0])
                kinds.append(("stable", ci, ri, case.constraint_name()))
                if case.abscissa is not None:
                    g.append(z[0] * om)
                    kinds.append(("abscissa", ci, ri, "spectral_abscissa"))
                if case.damping:
                    zeta = float(spec.constraints.min_damping)  # type: ignore[arg-type]
                    q = math.sqrt(1.0 - zeta**2)
                    g += [z[0] * q + zeta * z[1], z[0] * q - zeta * z[1]]
                    kinds += [("damping", ci, ri, "min_damping")] * 2
                # Tracked roots stay apart (and apart from each other's conjugates): a root
                # variable may otherwise slide onto a neighbouring root that meets the
                # constraints and leave the one that does not untracked.
                for rj, (sj, wj, omj) in enumerate(seated):
                    mean2 = (0.5 * (om + omj)) ** 2
                    g += [((sig - sj) ** 2 + (w - wj) ** 2) / mean2,
                          ((sig - sj) ** 2 + (w + wj) ** 2) / mean2]
                    kinds += [("distinct", ci, ri, str(rj))] * 2
                seated.append((sig, w, om))
        # objectives and smooth constraints
        wts = ca.SX.sym("w", 2)  # objective weights (sign and scale)
        escale = ca.SX.sym("e")  # 1/|reference| of the second objective
        kscale = ca.SX.sym("k")  # 1/|reference| of the first
        smooth_scale = ca.SX.sym("ss", 2 * len(self.ports))
        ps = [wts, escale, kscale, smooth_scale] + ps
        nominal = spec.scenarios[0].name
        f = 0
        # The port systems are lifted: their unknowns are NLP variables and the systems
        # K0 y0 = r, K0 y1 = −K1 y0, K0 y2 = −K1 y1 − K2 y0 equality constraints (each row
        # scaled by its size at the start), so IPOPT's factorisation (with pivoting) solves
        # them and the objectives are linear in the variables.
        for pi, (name, port) in enumerate(self.ports.items()):
            K0, K1, K2 = port.K0.sym(phi), port.K1.sym(phi), port.K2.sym(phi)
            n1 = port.rhs.size
            ys = [ca.SX.sym(f"y{pi}_{k}", n1) for k in range(3)]
            xs += ys
            rows = ca.DM(port.row_scale)
            g += [rows * (ca.mtimes(K0, ys[0]) - ca.DM(port.rhs)),
                  rows * (ca.mtimes(K0, ys[1]) + ca.mtimes(K1, ys[0])),
                  rows * (ca.mtimes(K0, ys[2]) + ca.mtimes(K1, ys[1]) + ca.mtimes(K2, ys[0]))]
            kinds += [("eq", -1, -1, "")] * (3 * n1)
            if port.stiffness_K0 is not None and port.stiffness_rhs is not None:
                zs = ca.SX.sym(f"z{pi}", port.stiffness_rhs.size)
                xs.append(zs)
                ys.append(zs)
                g.append(ca.DM(port.stiffness_row_scale)
                         * (ca.mtimes(port.stiffness_K0.sym(phi), zs) - ca.DM(port.stiffness_rhs)))
                kinds += [("eq", -1, -1, "")] * port.stiffness_rhs.size
            series = _port_values(port, ys)
            if name == nominal:
                f = wts[0] * series[spec.objectives[0]] + wts[1] * series[spec.objectives[1]]
                g.append(series[spec.objectives[1]] * escale)
                kinds.append(("eps", -1, -1, ""))
                g.append(series[spec.objectives[0]] * kscale)
                kinds.append(("keep", -1, -1, ""))
            if spec.constraints.max_drag is not None:
                g.append(series["drag"] * smooth_scale[2 * pi])
                kinds.append(("smooth", pi, 0, "max_drag"))
            if spec.constraints.max_mass is not None:
                g.append(series["mass"] * smooth_scale[2 * pi + 1])
                kinds.append(("smooth", pi, 1, "max_mass"))
            cons = spec.constraints
            if len(ys) > 3 and (cons.min_force_reflection is not None
                                or cons.max_force_reflection is not None):
                # ratio = f_env / k_is with f_env = −F_e: linear in the held system's unknowns
                # (k_is > 0 on every design of interest), scaled by k_is at the start
                k = port.stiffness_scale * ys[3][port.index]
                f_env = -port.held_force_scale * ys[3][port.index + 1]
                if cons.min_force_reflection is not None:
                    g.append((f_env - cons.min_force_reflection * k) / port.stiffness_ref)
                    kinds.append(("ratio", pi, 0, "min_force_reflection"))
                if cons.max_force_reflection is not None:
                    g.append((cons.max_force_reflection * k - f_env) / port.stiffness_ref)
                    kinds.append(("ratio", pi, 1, "max_force_reflection"))
        x = ca.vertcat(*xs)
        nlp = {"x": x, "f": f, "g": ca.vertcat(*g), "p": ca.vertcat(*ps)}
        solver = ca.nlpsol("nlp", "ipopt", nlp, _IPOPT)
        entry = (solver, kinds, x.shape[0], N)
        self._solvers[layout] = entry
        return entry

    def _solve(self, state: _State, eps: float | None, which: int,
               keep: float | None) -> dict[str, Any]:
        spec = self.spec
        # Root slots per case: grown when a case needs more (a new solver), spare slots held
        # at fixed values by their parameters (so changes of the tracked set need no rebuild)
        while len(self.capacity) < len(self.cases):
            self.capacity.append(0)
        for ci, roots in enumerate(state.roots):
            if len(roots) > self.capacity[ci]:
                self.capacity[ci] = max(len(roots) + 1, _SLOTS)
        layout = tuple(self.capacity)
        solver, kinds, nx, N = self._solver(layout)
        counts = [len(r) for r in state.roots]
        # primal start, parameters
        x0 = list(state.t)
        pr: list[float] = []
        omegas: list[list[float]] = []
        for ci, case in enumerate(self.cases):
            n = N[ci]
            om_c = []
            for ri in range(layout[ci]):
                if ri < counts[ci]:
                    root = state.roots[ci][ri]
                    om = case.omega_r(root.s)
                    z, v, on = root.s / om, root.v, 1.0
                else:
                    om, z, on = 1.0, complex(-1.0, 0.0), 0.0
                    v = np.zeros(n, complex)
                    v[0] = 1.0
                c = v / np.vdot(v, v).real
                xv = [z.real, z.imag] + list(v.real) + list(v.imag)
                x0 += xv
                pr += [om] + list(c.real) + list(c.imag) + [on] + xv
                om_c.append(om)
            omegas.append(om_c)
        phi = self.phi(state.t)
        for port in self.ports.values():
            for y in _port_unknowns(port, phi):
                x0 += list(y)
        ref = self.objective_values(state.t)
        j0, j1 = spec.objectives
        s0 = -1.0 if SENSE[j0] == "max" else 1.0
        s1 = -1.0 if SENSE[j1] == "max" else 1.0
        r0 = max(abs(ref[j0]), 1e-12)
        r1 = max(abs(ref[j1]), 1e-12)
        w = [s0 / r0, 0.0] if which == 0 else [0.0, s1 / r1]
        c = spec.constraints
        smooth = []
        for _ in self.ports:
            smooth += [1.0 / c.max_drag if c.max_drag else 1.0,
                       1.0 / c.max_mass if c.max_mass else 1.0]
        p = w + [1.0 / r1, 1.0 / r0] + smooth + pr
        # bounds
        lbx = [0.0] * self.m + [-np.inf] * (nx - self.m)
        ubx = [1.0] * self.m + [np.inf] * (nx - self.m)
        lbg, ubg = [], []
        for kind, ci, ri, what in kinds:
            lo, hi = -np.inf, np.inf
            spare = ci >= 0 and (ri >= counts[ci] or (kind == "distinct" and int(what) >= counts[ci]))
            if kind == "eq":
                lo = hi = 0.0
            elif spare:
                pass
            elif kind in ("stable", "damping"):
                hi = -_MARGIN
            elif kind == "abscissa":
                hi = float(c.spectral_abscissa) - _MARGIN * omegas[ci][ri]  # type: ignore[arg-type]
            elif kind == "keep":
                if keep is not None:
                    if SENSE[j0] == "max":
                        lo = keep / r0
                    else:
                        hi = keep / r0
            elif kind == "eps":
                if eps is not None:
                    if SENSE[j1] == "min":
                        hi = eps / r1
                    else:
                        lo = eps / r1
            elif kind == "smooth":
                hi = 1.0 - _SMOOTH_BACKOFF
            elif kind == "ratio":
                lo = _SMOOTH_BACKOFF
            elif kind == "distinct":
                lo = _APART**2
            lbg.append(lo)
            ubg.append(hi)
        sol = solver(x0=np.array(x0), p=np.array(p), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        if stats.get("return_status") == "User_Requested_Stop":
            # CasADi catches Ctrl-C inside IPOPT (its iteration callback returns false, and
            # IPOPT stops "at the user's request"); no callback of ours asks to stop, so this
            # is the interrupt, passed on instead of a solve cut short without notice.
            raise KeyboardInterrupt
        calls = sum(int(stats.get(k, 0)) for k in
                    ("n_call_nlp_f", "n_call_nlp_g", "n_call_nlp_grad_f", "n_call_nlp_jac_g",
                     "n_call_nlp_hess_l"))
        self.evaluations += calls * (len(self.cases) + len(self.ports))
        xs = np.array(sol["x"]).ravel()
        gv = np.array(sol["g"]).ravel()
        viol = 0.0
        active: set[str] = set()
        lam = np.array(sol["lam_g"]).ravel()
        pull: dict[tuple[int, int], float] = {}  # largest multiplier of each root's equations
        for (kind, ci, ri, what), val, lo, hi, mu in zip(kinds, gv, lbg, ubg, lam):
            viol = max(viol, lo - val if np.isfinite(lo) else 0.0,
                       val - hi if np.isfinite(hi) else 0.0)
            if kind == "eq":
                pull[(ci, ri)] = max(pull.get((ci, ri), 0.0), abs(float(mu)))
            if kind in ("stable", "abscissa", "damping", "smooth") and abs(mu) > 1e-8 \
                    and abs(val - hi) <= 1e-6 * max(1.0, abs(hi)):
                active.add(what)
            if kind == "ratio" and abs(mu) > 1e-8 and abs(val - lo) <= 1e-6:
                active.add(what)
        # unpack
        t = np.clip(xs[: self.m], 0.0, 1.0)
        pos = self.m
        roots: list[list[_Root]] = []
        for ci in range(len(self.cases)):
            n = N[ci]
            rs = []
            for ri in range(layout[ci]):
                om = omegas[ci][ri]
                z = complex(xs[pos], xs[pos + 1])
                v = xs[pos + 2: pos + 2 + n] + 1j * xs[pos + 2 + n: pos + 2 + 2 * n]
                pos += 2 + 2 * n
                if ri >= counts[ci]:
                    continue  # a spare slot
                s = om * z
                if s.imag < 0:
                    s, v = s.conjugate(), v.conj()
                rs.append(_Root(s, v / max(np.linalg.norm(v), 1e-300)))
            roots.append(rs)
        return {"state": _State(t, roots), "status": stats["return_status"],
                "iterations": int(stats.get("iter_count", 0)), "violation": viol,
                "active": tuple(sorted(active)), "pull": pull}

    # ------------------------------------------------------------------ active set

    def _augment(self, state: _State, ev: Evaluation) -> bool:
        """Track what the check found violated; ``False`` if there is nothing to add."""
        changed = False
        phi = self.phi(state.t)
        self._complete(state, phi)  # the levels are solved before any is checked
        for cv in ev.violated:
            if cv.name in ("stable", "spectral_abscissa", "min_damping"):
                kinds = ("nominal",)
            elif cv.name in ("common_gain_margin", "delay_max", "Ke_max"):
                kinds = (cv.name,)
            else:
                continue
            idx = [i for i, c in enumerate(self.cases) if c.kind in kinds and c.scenario == cv.scenario]
            added = False
            for i in idx:
                added |= self._add_roots(i, state, phi)
            if not added and cv.name in ("common_gain_margin", "delay_max", "Ke_max"):
                added = self._add_interval_case(cv, state, phi)
            changed |= added
        return changed

    def _add_roots(self, i: int, state: _State, phi: Array) -> bool:
        case = self.cases[i]
        count = case.loop.n_dynamic if case.damping else TRACK
        tracked = state.roots[i]
        # drop duplicates (two tracked roots that converged to one)
        uniq: list[_Root] = []
        for r in tracked:
            if not any(abs(r.s - u.s) <= 1e-6 * max(abs(u.s), 1.0) for u in uniq):
                uniq.append(r)
        changed = len(uniq) != len(tracked)
        zeta = self.spec.constraints.min_damping
        for s in self.exact_roots(case, phi, count):
            if any(abs(s - u.s) <= 1e-6 * max(abs(u.s), 1.0) for u in uniq):
                continue
            om = case.omega_r(s)
            bad = s.real / om > -10 * _MARGIN
            if case.abscissa is not None:
                bad |= s.real > case.abscissa - 10 * _MARGIN * om
            if case.damping and zeta is not None and abs(s.imag) > 1e-9 * abs(s):
                bad |= -s.real / abs(s) < zeta + 10 * _MARGIN
            if bad:
                uniq.append(_Root(complex(s), case.null_vector(phi, complex(s))))
                changed = True
        state.roots[i] = uniq
        return changed

    def _add_interval_case(self, cv: ConstraintValue, state: _State, phi: Array) -> bool:
        """A new case inside ``(value, limit)`` where the exact check found instability."""
        sc = next(s for s in self.spec.scenarios if s.name == cv.scenario)
        floor = 1.0 if cv.name == "common_gain_margin" else 0.0  # a scale below 1 is not asked
        lo, hi = max(float(cv.value), floor), float(cv.limit)
        if not lo < hi:
            return False
        cands = [lo + f * (hi - lo) for f in (0.05, 0.25, 0.5, 0.75)]
        best: tuple[float, float] | None = None
        for x in cands:
            if any(c.kind == cv.name and c.scenario == cv.scenario
                   and abs(c.value - x) <= 1e-9 * max(abs(x), 1e-300) for c in self.cases):
                continue
            system, gamma = self._interval_system(cv.name, sc.system, x)
            if system is None:
                continue
            probe = self._probe(system, gamma, phi)
            if best is None or probe > best[1]:
                best = (x, probe)
        if best is None or best[1] < 0:
            return False
        system, gamma = self._interval_system(cv.name, sc.system, best[0])
        assert system is not None
        self._add_case(cv.name, cv.scenario, best[0], system, gamma, phi)
        return True

    def _interval_system(self, kind: str, system: System, x: float) -> tuple[System | None, float]:
        if kind == "common_gain_margin":
            return system, x
        if kind == "delay_max":
            return (_with_delay(system, x) if isinstance(system, Teleoperator) else None), 1.0
        return _with_ke(system, x), 1.0

    def _probe(self, system: System, gamma: float, phi: Array) -> float:
        g = {k: gamma * v for k, v in self.spec.gains(list(phi)).items()}
        r = system.closed_loop(g).realize()
        self.evaluations += 1
        return float(characteristic_roots(r.A, r.delayed, count=1).spectral_abscissa)


# ============================================================================ helpers


def _phi_num(scale: str, low: float, high: float, t: float) -> float:
    if scale == "log":
        return float(low * math.exp(t * math.log(high / low)))
    return float(low + t * (high - low))


def _t_of(scale: str, low: float, high: float, x: float) -> float:
    if scale == "log":
        return math.log(x / low) / math.log(high / low)
    return (x - low) / (high - low)


def _start_vector(spec: DesignSpec, start: Any) -> Array:
    """The start in ``[0, 1]^m`` from variable values (or the base gains, clipped)."""
    vs = spec.variables
    if start is None:
        vals = []
        for v in vs:
            x = spec.base_gains.get(v.targets[0], 0.0)
            if not (v.low <= x <= v.high):
                x = math.sqrt(v.low * v.high) if v.scale == "log" else 0.5 * (v.low + v.high)
            vals.append(x)
    elif isinstance(start, NlpPoint):
        vals = [start.values[v.name] for v in vs]
    elif isinstance(start, Mapping):
        missing = [v.name for v in vs if v.name not in start]
        if missing:
            raise RequestError(f"the start misses the variables {', '.join(missing)}")
        vals = [float(start[v.name]) for v in vs]
    else:
        vals = [float(x) for x in start]
        if len(vals) != len(vs):
            raise RequestError(f"the start needs {len(vs)} values (one per variable), got {len(vals)}")
    out = np.empty(len(vs))
    for k, (v, x) in enumerate(zip(vs, vals)):
        if not math.isfinite(x) or (v.scale == "log" and x <= 0):
            raise RequestError(f"the start of {v.name} must be a finite number within its bounds, got {x!r}")
        out[k] = min(max(_t_of(v.scale, v.low, v.high, x), 0.0), 1.0)
    return out


def _gain_map(spec: DesignSpec, loop: ClosedLoop) -> dict[str, tuple[float, int | None, float]]:
    """Gain name -> ``(constant, variable index, factor)``: ``g = constant + factor φ_k``."""
    owner = {t: k for k, v in enumerate(spec.variables) for t in v.targets}
    out: dict[str, tuple[float, int | None, float]] = {}
    for name in loop.gain_names:
        if name in owner:
            out[name] = (0.0, owner[name], 1.0)
        elif spec.force_reflection is not None and name == "slave.Kp":
            r = spec.force_reflection
            if "master.Kp" in owner:
                out[name] = (0.0, owner["master.Kp"], r)
            else:
                out[name] = (r * spec.base_gains.get("master.Kp", 0.0), None, 0.0)
        else:
            out[name] = (float(spec.base_gains.get(name, 0.0)), None, 0.0)
    return out


def _lift(aff: Affine, gmap: Mapping[str, tuple[float, int | None, float]], gamma: float) -> _Lifted:
    const = np.array(aff.const, float, copy=True)
    terms: dict[int, Array] = {}
    for name, M in aff.terms.items():
        c0, k, f = gmap.get(name, (0.0, None, 0.0))
        if c0:
            const = const + gamma * c0 * M
        if k is not None and f:
            terms[k] = terms.get(k, np.zeros_like(const)) + gamma * f * M
    return _Lifted(const, {k: M for k, M in terms.items() if np.any(M)})


def _balance_vector(S: Array) -> Array:
    """Diagonal ``d`` with ``D⁻¹ S D`` balanced (powers of 2; LAPACK gebal, no permutation)."""
    _, (scale, _perm) = sla.matrix_balance(S + 1e-300, permute=False, separate=True)
    return np.asarray(scale, float)


def _with_delay(system: Teleoperator, T: float) -> Teleoperator:
    """Both channels with delay (or time constant) ``T`` in place of theirs (as ``evaluate``)."""
    def ch(c: Channel) -> Channel:
        if c.model in ("delay", "none"):
            return Channel("delay", float(T))
        return replace(c, T=float(T), extra_delay=0.0)

    return replace(system, to_slave=ch(system.to_slave), to_master=ch(system.to_master))


def _with_ke(system: System, ke: float) -> System | None:
    """The system in contact with stiffness ``ke`` (N/m), ``None`` where ``Ke`` does not enter."""
    if isinstance(system, Effector):
        out: System = replace(system, params=system.params.replace(Ke=float(ke)))
        order = system.order
    else:
        out = replace(system, slave=system.slave.replace(Ke=float(ke)))
        order = system.slave_order
    return None if order == 3 else out


def _rows(loop: ClosedLoop, names: Sequence[str], what: Literal["in", "out"]) -> list[int]:
    sig = loop.inputs if what == "in" else loop.outputs
    lst = [s.name for s in sig]
    return [lst.index(n) for n in names]


def _port(system: System, spec: DesignSpec, need: set[str], scenario: str, phi0: Array) -> _Port:
    """The bordered port systems of one scenario's nominal loop (as the criteria module)."""
    loop = system.closed_loop(spec.base_gains)
    gmap = _gain_map(spec, loop)
    r = loop.realize()
    outs = [s.name for s in loop.outputs]

    def zero_row(name: str) -> bool:
        i = outs.index(name)
        return not (np.any(r.C[i]) or np.any(r.D[i]))

    if isinstance(system, Effector):
        force, motion, held = "F_ext", "x5", None
    else:
        force, motion = "F_h", "x_h"
        held = None if zero_row("x_e") else ("F_e", "x_e")
    if zero_row(motion):
        raise RequestError(f"the load at the port ({motion}) is fixed (order 3): the objectives "
                           f"{', '.join(sorted(need))} do not exist for this system")
    A = _lift(loop.A, gmap, 1.0)
    B = _lift(loop.B, gmap, 1.0)
    C = _lift(loop.C, gmap, 1.0)
    D = _lift(loop.D, gmap, 1.0)
    dl = [(float(tau), _lift(M, gmap, 1.0)) for tau, M in loop.delayed]
    E = np.asarray(loop.E, float)
    n = E.shape[0]
    AD = _sum([A] + [M for _, M in dl])

    def K0_of(free: Sequence[str], pres: Sequence[str]) -> _Lifted:
        fi, ci = _rows(loop, free, "in"), _rows(loop, pres, "out")

        def blk(a: Array, b: Array, c: Array, d: Array) -> Array:
            return np.block([[-a, -b[:, fi]], [c[ci], d[np.ix_(ci, fi)]]])

        parts = (AD, B, C, D)
        keys = sorted({k for x in parts for k in x.terms})
        terms = {k: blk(*(x.terms.get(k, np.zeros_like(x.const)) for x in parts)) for k in keys}
        return _Lifted(blk(*(x.const for x in parts)), {k: M for k, M in terms.items() if np.any(M)})

    # Balanced by a diagonal similarity at the start (the symbolic QR does not pivot):
    # K_b = D⁻¹ K D, r_b = D⁻¹ r, y = D y_b.
    K0 = K0_of([force], [motion])
    K1 = _pad(_sum([_Lifted(E, {})] + [_scaled(M, tau) for tau, M in dl]), 1)
    K2 = _pad(_sum([_Lifted(np.zeros_like(E), {})] + [_scaled(M, -0.5 * tau**2) for tau, M in dl]), 1)
    d = _balance_vector(np.abs(K0.num(phi0)))
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    held_K0 = held_rhs = None
    held_d = d
    if held is not None:
        sK0 = K0_of([force, held[0]], [motion, held[1]])
        held_d = _balance_vector(np.abs(sK0.num(phi0)))
        held_K0 = sK0.balanced(held_d)
        held_rhs = np.zeros(n + 2)
        held_rhs[n] = 1.0 / held_d[n]
    K0b, K1b, K2b = K0.balanced(d), K1.balanced(d), K2.balanced(d)
    row = np.max(np.abs(K0b.num(phi0)), axis=1) + np.max(np.abs(K1b.num(phi0)), axis=1)
    held_row = None
    if held_K0 is not None:
        held_row = 1.0 / np.maximum(np.max(np.abs(held_K0.num(phi0)), axis=1), 1e-300)
    port = _Port(scenario, K0b, K1b, K2b, rhs / d, n, float(d[n]), held_rhs, held_K0,
                 float(held_d[n]), 1.0 / np.maximum(row, 1e-300), held_row,
                 float(held_d[n + 1]) if held is not None else 1.0)
    k0 = _port_values(port, _port_unknowns(port, phi0))["intersystem_stiffness"]
    return replace(port, stiffness_ref=float(abs(k0)) if np.isfinite(k0) and k0 != 0 else 1.0)


def _add(a: _Lifted, b: _Lifted) -> _Lifted:
    terms = dict(a.terms)
    for k, M in b.terms.items():
        terms[k] = terms.get(k, np.zeros_like(M)) + M
    return _Lifted(a.const + b.const, terms)


def _sum(items: Sequence[_Lifted]) -> _Lifted:
    out = items[0]
    for it in items[1:]:
        out = _add(out, it)
    return out


def _scaled(a: _Lifted, f: float) -> _Lifted:
    return _Lifted(f * a.const, {k: f * M for k, M in a.terms.items()})


def _pad(a: _Lifted, q: int) -> _Lifted:
    def p(M: Array) -> Array:
        n = M.shape[0]
        out = np.zeros((n + q, n + q))
        out[:n, :n] = M
        return out

    return _Lifted(p(a.const), {k: p(M) for k, M in a.terms.items()})


def _port_unknowns(port: _Port, phi: Array) -> list[Array]:
    """The port system's unknowns at ``phi`` (LAPACK solves): ``y0, y1, y2`` and, with the
    slave's load held, ``z0``; balanced coordinates."""
    K0, K1, K2 = port.K0.num(phi), port.K1.num(phi), port.K2.num(phi)
    try:
        lu = sla.lu_factor(K0, check_finite=True)
        y0 = sla.lu_solve(lu, port.rhs)
        y1 = -sla.lu_solve(lu, K1 @ y0)
        y2 = -sla.lu_solve(lu, K1 @ y1 + K2 @ y0)
        out = [y0, y1, y2]
        if port.stiffness_K0 is not None and port.stiffness_rhs is not None:
            out.append(np.linalg.solve(port.stiffness_K0.num(phi), port.stiffness_rhs))
    except (ValueError, np.linalg.LinAlgError, sla.LinAlgWarning):
        n = port.rhs.size
        out = [np.full(n, np.nan)] * 3
        if port.stiffness_rhs is not None:
            out.append(np.full(port.stiffness_rhs.size, np.nan))
    return out


def _port_values(port: _Port, unknowns: Sequence[Any]) -> dict[str, Any]:
    """Stiffness (k_is, or the static stiffness), drag and mass from the port's unknowns
    (numbers or symbols)."""
    i, f = port.index, port.scale
    out = {"drag": f * unknowns[1][i], "mass": f * unknowns[2][i]}
    if len(unknowns) > 3:
        out["intersystem_stiffness"] = port.stiffness_scale * unknowns[3][i]
    else:
        out["intersystem_stiffness"] = f * unknowns[0][i]
    return out


class _Checker:
    """:func:`evaluate` of gain sets, in this process or in forked worker processes."""

    def __init__(self, spec: DesignSpec, workers: int) -> None:
        self.spec = spec
        self.pool: Any = None
        if workers > 1:
            import multiprocessing as mp

            if "fork" in mp.get_all_start_methods():
                from concurrent.futures import ProcessPoolExecutor

                self.pool = ProcessPoolExecutor(
                    max_workers=int(workers), mp_context=mp.get_context("fork"),
                    initializer=_worker_init, initargs=(spec,),
                )

    def __enter__(self) -> _Checker:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def submit(self, gains: Mapping[str, float]) -> Any:
        if self.pool is None:
            return dict(gains)
        return self.pool.submit(_worker_evaluate, dict(gains))

    def result(self, job: Any) -> Evaluation | None:
        if self.pool is None:
            return _safe_evaluate(self.spec, job)
        return job.result()


_WORKER_SPEC: list[DesignSpec] = []  # the problem a worker process checks against


def _worker_init(spec: DesignSpec) -> None:
    _WORKER_SPEC[:] = [spec]


def _worker_evaluate(gains: dict[str, float]) -> Evaluation | None:
    return _safe_evaluate(_WORKER_SPEC[0], gains)


def _safe_evaluate(spec: DesignSpec, gains: Mapping[str, float]) -> Evaluation | None:
    try:
        return evaluate(spec, gains)
    except TeleopError:
        return None


def _evaluate_cost(spec: DesignSpec) -> int:
    return len(spec.scenarios)


def _violations(ev: Evaluation | None) -> str:
    if ev is None:
        return "no independent check"
    bad = ev.violated
    if not bad:
        return "every constraint met"
    return "; ".join(f"{cv.name} {cv.sense} {cv.limit:g} {cv.unit} violated "
                     f"(value {cv.value:.6g}, scenario {cv.scenario})" for cv in bad)


def _levels(form: _Formulation, a: NlpPoint, b: NlpPoint, count: int,
            tick: Callable[[], None]) -> list[_Solved]:
    """``count`` ε-levels between the two optima, each placed in the widest gap of the front
    so far and solved warm from the gap's end on the side of the first optimum.

    The gap width is the distance between neighbours with each objective divided by its
    range over the front, so the points spread evenly along a curved front as along a
    straight one. A level that does not converge from that end (a local infeasibility: the
    ε-region lies beyond a hill of the second objective) is tried from the other end; a gap
    where both fail is not tried again.
    """
    spec = form.spec
    j0, j1 = spec.objectives
    ends = [(a.objectives[j0], a.objectives[j1], a.warm.state),
            (b.objectives[j0], b.objectives[j1], b.warm.state)]
    pts = sorted(ends, key=lambda e: e[1])  # by the second objective
    r0 = abs(ends[0][0] - ends[1][0]) or 1.0
    r1 = abs(ends[0][1] - ends[1][1]) or 1.0
    out: list[_Solved] = []
    dead: set[tuple[float, float]] = set()
    for _ in range(count):
        gaps = [(math.hypot((p[0] - q[0]) / r0, (p[1] - q[1]) / r1), i)
                for i, (p, q) in enumerate(zip(pts[:-1], pts[1:])) if (p[1], q[1]) not in dead]
        if not gaps:
            break
        _, i = max(gaps)
        lo, hi = pts[i], pts[i + 1]
        eps = 0.5 * (lo[1] + hi[1])
        # the end nearer the first optimum first: it meets the ε-constraint after the move
        near, far = (hi, lo) if _toward_first(spec, hi, lo) else (lo, hi)
        sol = form.solve(near[2], eps, 0)
        if not sol.converged:
            sol = form.solve(far[2], eps, 0)
        tick()
        if not sol.converged:
            dead.add((lo[1], hi[1]))
            continue
        out.append(sol)
        pts.insert(i + 1, (sol.objectives[j0], sol.objectives[j1], sol.state))
    return out


def _improve(form: _Formulation, found: list[NlpPoint], rng: np.random.Generator,
             probe: bool) -> tuple[list[NlpPoint], int, int]:
    """Move the levels to a better local front where there is one (module docstring,
    *Branches*): probes, then a pass up and a pass down the front, each level re-solved warm
    from its neighbour on the side the pass comes from. Returns the points (the two optima,
    then the levels), how many levels improved, and how many probes passed the check."""
    spec = form.spec
    j0, j1 = spec.objectives
    ends, levels = found[:2], [p for p in found[2:] if p.bound is not None]
    if not levels:
        return found, 0, 0

    def first(p: NlpPoint) -> float:
        x = p.objectives[j0]
        return x if SENSE[j0] == "max" else -x

    def better(x: float, y: float) -> bool:
        return x > y + IMPROVE_REL * max(abs(x), abs(y))

    seeds: list[NlpPoint] = []  # verified probes: seeds only, not front points
    if probe:
        by_eps = sorted(float(p.bound) for p in levels)  # type: ignore[arg-type]
        for f in PROBE_LEVELS:
            eps = by_eps[min(int(f * len(by_eps)), len(by_eps) - 1)]
            # the best verified point of the front within the level, to beat
            within = [first(p) for p in found
                      if (p.objectives[j1] <= eps if SENSE[j1] == "min" else p.objectives[j1] >= eps)]
            best = max(within) if within else -math.inf
            for _ in range(PROBE_STARTS):
                sol = form.solve(form.initial_state(rng.uniform(0.0, 1.0, form.m)), eps, 0)
                x = sol.objectives[j0] if SENSE[j0] == "max" else -sol.objectives[j0]
                if not (sol.converged and better(x, best)):
                    continue
                pt = form.check(sol, time.perf_counter(), form.evaluations)
                if pt.verified:
                    seeds.append(pt)
                    best = max(best, first(pt))
    improved = 0
    for direction in (1, -1):
        order = sorted(range(len(levels)), key=lambda i: levels[i].objectives[j1],
                       reverse=direction < 0)
        for i in order:
            pt = levels[i]
            eps = float(pt.bound)  # type: ignore[arg-type]
            pool = ends + levels + seeds
            # the neighbour on the side the pass comes from (by the second objective)
            key = pt.objectives[j1]
            side = [q for q in pool if q is not pt and (q.objectives[j1] - key) * direction < 0]
            if not side:
                continue
            nb = min(side, key=lambda q: abs(q.objectives[j1] - key))
            sol = form.solve(nb.warm.state, eps, 0)
            x = sol.objectives[j0] if SENSE[j0] == "max" else -sol.objectives[j0]
            if not (sol.converged and better(x, first(pt))):
                continue
            new = form.check(sol, time.perf_counter(), form.evaluations)
            if new.verified and better(first(new), first(pt)):
                levels[i] = new
                improved += 1
    return ends + levels, improved, len(seeds)


def _toward_first(spec: DesignSpec, p: tuple[float, float, Any], q: tuple[float, float, Any]) -> bool:
    """Whether ``p`` is better than ``q`` in the first objective."""
    return p[0] > q[0] if SENSE[spec.objectives[0]] == "max" else p[0] < q[0]


def _lexicographic(form: _Formulation, sol: _Solved) -> _Solved:
    """The other objective improved with this one held (to 1e-7 relative): a
    single-objective optimum that is not unique (a gain without effect on it) becomes the
    non-dominated one. ``sol`` itself where the step does not converge."""
    if not sol.converged:
        return sol
    spec = form.spec
    j0, j1 = spec.objectives
    if sol.which == 0:
        x = sol.objectives[j0]
        keep = x - 1e-7 * abs(x) if SENSE[j0] == "max" else x + 1e-7 * abs(x)
        out = form.solve(sol.state, None, 1, keep)
        better = out.objectives[j1] < sol.objectives[j1] if SENSE[j1] == "min" \
            else out.objectives[j1] > sol.objectives[j1]
    else:
        y = sol.objectives[j1]
        eps = y + 1e-7 * abs(y) if SENSE[j1] == "min" else y - 1e-7 * abs(y)
        out = form.solve(sol.state, eps, 0)
        better = out.objectives[j0] > sol.objectives[j0] if SENSE[j0] == "max" \
            else out.objectives[j0] < sol.objectives[j0]
    if not (out.converged and better):
        return sol
    return replace(out, which=sol.which, bound=sol.bound, keep=None)


def _rank(spec: DesignSpec, sol: _Solved) -> tuple[int, float]:
    """Sort key of a solve: converged first, then the better value of its objective."""
    name = spec.objectives[sol.which]
    x = sol.objectives[name]
    if not math.isfinite(x):
        return (2, 0.0)
    return (0 if sol.converged else 1, -x if SENSE[name] == "max" else x)


def _no_front(spec: DesignSpec, form: _Formulation, tried: list[NlpPoint], t0: float) -> Front:
    """INFEASIBLE (no start reached a feasible design) or FAILED, naming what bound."""
    evs = [p.evaluation for p in tried if p.evaluation is not None]
    extra: dict[str, object] = {"starts": len(tried),
                                "solver": tuple(sorted({p.message for p in tried}))}
    seconds = time.perf_counter() - t0
    alone = unmeetable_limit(spec)
    if alone is not None:
        # a smooth limit no design of the box meets: the request, not the method
        name, msg = alone
        extra["binding"] = name
        return Front("nlp", spec.objectives, (), 0.0, reference_point(spec),
                     FrontStatus.INFEASIBLE, msg, form.evaluations, seconds, extra)
    name, msg = binding_constraint(evs)
    if not evs:
        msg = ("the nlp method failed: the solver produced no point to check: "
               + "; ".join(extra["solver"]))  # type: ignore[arg-type]
        return Front("nlp", spec.objectives, (), 0.0, reference_point(spec), FrontStatus.FAILED,
                     msg, form.evaluations, seconds, extra)
    extra["binding"] = name
    if name == "llewellyn":
        return Front("nlp", spec.objectives, (), 0.0, reference_point(spec), FrontStatus.FAILED,
                     "the nlp method does not model the llewellyn condition (it only verifies it) "
                     f"and no optimum met it; use method 'grid' ({msg})",
                     form.evaluations, seconds, extra)
    # INFEASIBLE where IPOPT found a start locally infeasible; FAILED where every start
    # ended otherwise (a solver failure, or points the check did not confirm)
    infeasible = any(p.status is NlpStatus.INFEASIBLE for p in tried)
    status = FrontStatus.INFEASIBLE if infeasible else FrontStatus.FAILED
    msg = f"{msg} (nlp, {len(tried)} starts)"
    if status is FrontStatus.FAILED:
        msg = (f"the nlp method failed: no start reached a verified design "
               f"({msg.removeprefix('no design meets every constraint: ')}); the problem may "
               f"still have feasible designs (try method 'grid')")
    return Front("nlp", spec.objectives, (), 0.0, reference_point(spec), status, msg,
                 form.evaluations, seconds, extra)


def _make_front(spec: DesignSpec, form: _Formulation, found: list[NlpPoint], t0: float,
                extra: dict[str, object]) -> Front:
    """The verified points as a front (front.py's assembly and reference), with the
    constraints the NLP found binding marked active too."""
    evs = [p.evaluation for p in found if p.evaluation is not None and p.evaluation.feasible]
    fr = assemble_front(spec, "nlp", evs, count=form.evaluations, extra=extra)
    nlp_active = {_key(p.gains): set(p.active) for p in found}
    pts = []
    for fp in fr.points:
        names = nlp_active.get(_key(fp.gains), set()) | set(fp.active)
        cons = tuple(replace(cv, active=cv.active or cv.name in names) for cv in fp.constraints)
        order = [cv.name for cv in cons]
        act = tuple(n for n in order if n in names)
        pts.append(replace(fp, constraints=cons, active=act))
    return replace(fr, points=tuple(pts), evaluations=form.evaluations,
                   seconds=time.perf_counter() - t0)


def _key(gains: Mapping[str, float]) -> tuple[tuple[str, float], ...]:
    return tuple(sorted((k, float(v)) for k, v in gains.items()))
