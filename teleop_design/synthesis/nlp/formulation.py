"""The nlp method's formulation: its loop cases and port systems, the solves of one level
with their tracked roots, and the active-set check (``docs/nlp.md``)."""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...analysis.delay import characteristic_roots
from ...errors import RequestError
from ...models.system import System, Teleoperator
from ..result import Evaluation
from ..spec import DesignSpec
from .active import augment
from .cases import _Case, make_case
from .checker import _evaluate_cost, _safe_evaluate, _violations
from .point import NlpPoint, NlpStatus, _Root, _Solved, _State, _Warm
from .ports import _Port, _port, _port_unknowns, _port_values
from .program import build_solver, run
from .settings import BRANCH, DEFAULT, OK_STATUS, PULL, NlpSettings
from .variables import _phi_num, _start_vector, _with_ke

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]


_ROOT_CACHE: OrderedDict[tuple[Any, ...], CArray] = OrderedDict()
_ROOT_CACHE_SIZE = 512  # loops remembered; a front's seeds and checks need a few hundred


def _cached_roots(A: Array, delayed: Any, count: int, max_nodes: int) -> CArray:
    """The rightmost roots of a loop (:func:`characteristic_roots`), remembered by the
    loop's matrices (their bytes), ``count`` and ``max_nodes``: the same loop gives the same
    roots, so the starting roots of the base gains (every sweep, the knee's refinement) are
    found once. A copy is returned; the result is bitwise that of a fresh call."""
    key = (A.shape, A.tobytes(),
           tuple((float(tau), np.shape(M), np.asarray(M, float).tobytes()) for tau, M in delayed),
           count, max_nodes)
    hit = _ROOT_CACHE.get(key)
    if hit is None:
        hit = characteristic_roots(A, delayed, count=count, max_nodes=max_nodes).roots.copy()
        _ROOT_CACHE[key] = hit
        if len(_ROOT_CACHE) > _ROOT_CACHE_SIZE:
            _ROOT_CACHE.popitem(last=False)
    else:
        _ROOT_CACHE.move_to_end(key)
    return hit.copy()


def clear_root_cache() -> None:
    """Forget the remembered roots (:func:`_cached_roots`); for tests and benchmarks."""
    _ROOT_CACHE.clear()


class _Formulation:
    """Loop cases, port systems and the IPOPT solvers (cached by the tracked-root layout)."""

    def __init__(self, spec: DesignSpec, settings: NlpSettings = DEFAULT) -> None:
        for name in spec.objectives:
            if name == "force_bandwidth":
                raise RequestError(
                    "the nlp method cannot optimise 'force_bandwidth' (the first 3 dB crossing "
                    "over frequency is not a smooth function of the gains); use method 'grid'"
                )
        self.spec = spec
        self.settings = settings
        self.m = len(spec.variables)
        self.cases: list[_Case] = []
        self._solvers: dict[tuple[int, ...], Any] = {}
        self.evaluations = 0
        self.rounds = 0
        self.capacity: list[int] = []
        self._solved: dict[tuple[Any, ...], _Solved] = {}  # solve() by its inputs
        self.ports: dict[str, _Port] = {}
        phi0 = self.phi(_start_vector(spec, None))
        for sc in spec.scenarios:
            self._scenario_cases(sc.name, sc.system, phi0)
            need = _port_needs(spec, sc.name)
            if need:
                self.ports[sc.name] = _port(sc.system, spec, need, sc.name, phi0)

    def _scenario_cases(self, name: str, system: System, phi0: Array) -> None:
        """The loop cases of one scenario imposed from the start (``docs/nlp.md``)."""
        c = self.spec.constraints
        self._add_case("nominal", name, 1.0, system, 1.0, phi0)
        if c.common_gain_margin is not None:
            self._add_case("common_gain_margin", name, c.common_gain_margin, system,
                           c.common_gain_margin, phi0)
        if c.delay_max is not None and c.delay_max > 0 and isinstance(system, Teleoperator):
            for f in self.settings.delay_fractions:
                T = f * c.delay_max
                self._add_case("delay_max", name, T, system.with_delay(T), 1.0, phi0)
        if c.Ke_max is not None and c.Ke_max > 0:
            ke_sys = _with_ke(system, c.Ke_max)
            if ke_sys is not None:
                self._add_case("Ke_max", name, c.Ke_max, ke_sys, 1.0, phi0)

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
        case = make_case(self.spec, kind, scenario, value, system, gamma, phi0)
        self.cases.append(case)
        return case

    def exact_roots(self, case: _Case, phi: Array, count: int, max_nodes: int = 200) -> CArray:
        """Rightmost roots of a case (upper half-plane and real ones), rad/s; remembered by
        the loop (:func:`_cached_roots`). Each call counts as an evaluation, remembered or
        not, so the count does not depend on what ran before in the process."""
        g = {k: case.gain_scale * v for k, v in self.spec.gains(list(phi)).items()}
        r = case.loop.realize(g)
        self.evaluations += 1
        roots = _cached_roots(r.A, r.delayed, count, max_nodes)
        return roots[roots.imag >= 0]

    def initial_state(self, t: Array) -> _State:
        t = np.clip(np.asarray(t, float), 0.0, 1.0)
        phi = self.phi(t)
        roots = [self._seed_roots(case, phi) for case in self.cases]
        return _State(t, roots)

    def _seed_roots(self, case: _Case, phi: Array) -> list[_Root]:
        """Those of the ``settings.track`` rightmost roots that could bind: real part above
        ``−relevant ω_r`` (damping below about ``relevant``, or a real root within
        ``relevant`` of the floor frequency; ``settings.relevant``). Tracking roots far from every bound only adds
        branch points (where two real roots meet) at which the NLP would stall; a root that
        comes to matter is found by the check and tracked then."""
        roots = self.exact_roots(case, phi, self.settings.track, self.settings.seed_nodes)
        keep = [s for s in roots if s.real / case.omega_r(complex(s)) > -self.settings.relevant]
        return [_Root(complex(s), case.null_vector(phi, complex(s))) for s in keep]

    def _complete(self, state: _State, phi: Array) -> None:
        """Seed the roots of the cases added since ``state`` was made (by the check of
        another level): a state has one root list per case."""
        while len(state.roots) < len(self.cases):
            state.roots.append(self._seed_roots(self.cases[len(state.roots)], phi))

    def _far_roots(self, state: _State) -> set[tuple[int, int]]:
        """Tracked roots that have moved far from every bound (``Re s < −relevant ω_r``)."""
        return {(ci, ri) for ci, (case, roots) in enumerate(zip(self.cases, state.roots))
                for ri, r in enumerate(roots) if r.s.real < -self.settings.relevant * case.omega_r(r.s)}

    def _branch_points(self, state: _State) -> list[tuple[int, int]]:
        """Tracked roots at a branch point (a double root: ``wᴴ M'(s) v ≈ 0``), where the root
        is not a smooth function of the gains and IPOPT stalls."""
        phi = self.phi(state.t)
        out = []
        for ci, (case, roots) in enumerate(zip(self.cases, state.roots)):
            if not roots:
                continue
            A, dl = case.matrices(phi)
            # every root's M(s) and M'(s) at once (the arithmetic of case.char_matrix), the
            # SVDs batched: each matrix gets the same LAPACK call as alone
            Ms, dMs = [], []
            for r in roots:
                M = r.s * case.E - A
                for tau, D in dl:
                    M = M - np.exp(-r.s * tau) * D
                Ms.append(M)
                dMs.append(case.E + sum((tau * np.exp(-r.s * tau) * D for tau, D in dl),
                                        np.zeros_like(case.E, dtype=complex)))
            U, _, Vh = np.linalg.svd(np.array(Ms))
            dM = np.array(dMs)
            top = np.linalg.svd(dM, compute_uv=False)[:, 0]  # ‖M'(s)‖₂
            for ri in range(len(roots)):
                w, v = U[ri][:, -1], Vh[ri][-1].conj()
                if abs(w.conj() @ dM[ri] @ v) <= BRANCH * top[ri]:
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
        ``keep`` holds the first objective at least that good, for a lexicographic step).

        A solve asked again from the same state (its values) with the same bounds, cases and
        root slots (a pass of the sweep re-solving a level from the neighbour it was first
        solved from) is the same deterministic IPOPT run: its result is returned again (a
        copy) instead of run twice."""
        key = self._solve_key(state, bound, which, keep)
        hit = self._solved.get(key)
        if hit is not None:
            return replace(hit, state=_copy_state(hit.state))
        out = self._solve(state, bound, which, keep)
        self._solved[key] = replace(out, state=_copy_state(out.state))
        return out

    def _solve_key(self, state: _State, bound: float | None, which: int,
                   keep: float | None) -> tuple[Any, ...]:
        roots = tuple(tuple((r.s, np.asarray(r.v).tobytes()) for r in rs) for rs in state.roots)
        return (np.asarray(state.t, float).tobytes(), roots, bound, which, keep,
                len(self.cases), tuple(self.capacity))

    def _solve(self, state: _State, bound: float | None, which: int,
               keep: float | None) -> _Solved:
        state = _copy_state(state)
        phi = self.phi(state.t)
        self._complete(state, phi)
        eps = bound if which == 0 else None
        iters = 0
        for _ in range(3):
            sol = run(self, state, eps, which, keep)
            self.rounds += 1
            iters += sol["iterations"]
            state = sol["state"]
            far = self._far_roots(state)
            stuck = set(self._branch_points(state)) | far
            for ci, ri in sorted(stuck, reverse=True):
                del state.roots[ci][ri]
            if any(k not in far or sol["pull"].get(k, 0.0) > PULL for k in stuck):
                # a root at a branch point, or a root far from every bound whose equations
                # held the solution (it met another root there): solve again without it
                # (the check tracks it again if it comes to matter)
                continue
            if sol["status"] not in OK_STATUS and sol["violation"] <= 1e-9:
                # IPOPT gave up at a feasible point (a restoration phase that ended there):
                # solve again from it
                continue
            break
        converged = sol["status"] in OK_STATUS
        return _Solved(sol["state"], sol["status"], converged, sol["active"], iters,
                       self.objective_values(sol["state"].t), bound, which, keep)

    def check(self, sol: _Solved, t0: float, ev0: int, ev: Evaluation | None = None) -> NlpPoint:
        """Verify a solved level by :func:`evaluate`; where it fails, track what failed and
        solve again (up to ``settings.rounds`` solves in all). ``ev``: the check of ``sol`` if
        already made."""
        spec = self.spec
        iters, solves = sol.iterations, 1
        msg = ""
        rounds = self.settings.rounds
        for k in range(rounds):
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
            if k + 1 == rounds or not augment(self, sol.state, ev):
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

    def solver(self, layout: tuple[int, ...]) -> Any:
        """The IPOPT solver for ``layout`` root slots per case (built once per layout)."""
        if layout not in self._solvers:
            self._solvers[layout] = build_solver(self.spec, self.cases, self.ports, layout)
        return self._solvers[layout]

    def objective_values(self, t: Array) -> dict[str, float]:
        port = self.ports[self.spec.scenarios[0].name]
        vals = _port_values(port, _port_unknowns(port, self.phi(t)))
        return {n: float(vals[n]) for n in self.spec.objectives}


def _copy_state(state: _State) -> _State:
    """A state whose root lists can be changed without changing ``state``'s."""
    return _State(state.t.copy(), [list(r) for r in state.roots])


def _port_needs(spec: DesignSpec, scenario: str) -> set[str]:
    """The port quantities a scenario's objectives and smooth limits need."""
    c = spec.constraints
    need = set()
    if scenario == spec.scenarios[0].name:
        need |= set(spec.objectives)
    if c.max_drag is not None:
        need.add("drag")
    if c.max_mass is not None:
        need.add("mass")
    if c.min_force_reflection is not None or c.max_force_reflection is not None:
        need.add("intersystem_stiffness")
    return need
