"""The nlp method's active set: what the independent check found violated becomes tracked
roots, or a new loop case inside the failing interval (``docs/nlp.md``, *Verification*)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...analysis.delay import characteristic_roots
from ...models.system import System, Teleoperator
from ..result import ConstraintValue, Evaluation
from .point import _Root, _State
from .settings import MARGIN
from .variables import _with_ke

Array = NDArray[np.float64]


def augment(form: Any, state: _State, ev: Evaluation) -> bool:
    """Track what the check found violated; ``False`` if there is nothing to add."""
    changed = False
    phi = form.phi(state.t)
    form._complete(state, phi)  # the levels are solved before any is checked
    for cv in ev.violated:
        if cv.name in ("stable", "spectral_abscissa", "min_damping"):
            kinds = ("nominal",)
        elif cv.name in ("common_gain_margin", "delay_max", "Ke_max"):
            kinds = (cv.name,)
        else:
            continue
        idx = [i for i, c in enumerate(form.cases) if c.kind in kinds and c.scenario == cv.scenario]
        added = False
        for i in idx:
            added |= _add_roots(form, i, state, phi)
        if not added and cv.name in ("common_gain_margin", "delay_max", "Ke_max"):
            added = _add_interval_case(form, cv, state, phi)
        changed |= added
    return changed


def _add_roots(form: Any, i: int, state: _State, phi: Array) -> bool:
    case = form.cases[i]
    count = case.loop.n_dynamic if case.damping else form.settings.track
    tracked = state.roots[i]
    # drop duplicates (two tracked roots that converged to one)
    uniq: list[_Root] = []
    for r in tracked:
        if not any(abs(r.s - u.s) <= 1e-6 * max(abs(u.s), 1.0) for u in uniq):
            uniq.append(r)
    changed = len(uniq) != len(tracked)
    zeta = form.spec.constraints.min_damping
    for s in form.exact_roots(case, phi, count):
        if any(abs(s - u.s) <= 1e-6 * max(abs(u.s), 1.0) for u in uniq):
            continue
        om = case.omega_r(s)
        bad = s.real / om > -10 * MARGIN
        if case.abscissa is not None:
            bad |= s.real > case.abscissa - 10 * MARGIN * om
        if case.damping and zeta is not None and abs(s.imag) > 1e-9 * abs(s):
            bad |= -s.real / abs(s) < zeta + 10 * MARGIN
        if bad:
            uniq.append(_Root(complex(s), case.null_vector(phi, complex(s))))
            changed = True
    state.roots[i] = uniq
    return changed


def _add_interval_case(form: Any, cv: ConstraintValue, state: _State, phi: Array) -> bool:
    """A new case inside ``(value, limit)`` where the exact check found instability."""
    sc = next(s for s in form.spec.scenarios if s.name == cv.scenario)
    floor = 1.0 if cv.name == "common_gain_margin" else 0.0  # a scale below 1 is not asked
    lo, hi = max(float(cv.value), floor), float(cv.limit)
    if not lo < hi:
        return False
    cands = [lo + f * (hi - lo) for f in (0.05, 0.25, 0.5, 0.75)]
    best: tuple[float, float] | None = None
    for x in cands:
        if any(c.kind == cv.name and c.scenario == cv.scenario
               and abs(c.value - x) <= 1e-9 * max(abs(x), 1e-300) for c in form.cases):
            continue
        system, gamma = _interval_system(cv.name, sc.system, x)
        if system is None:
            continue
        probe = _probe(form, system, gamma, phi)
        if best is None or probe > best[1]:
            best = (x, probe)
    if best is None or best[1] < 0:
        return False
    system, gamma = _interval_system(cv.name, sc.system, best[0])
    assert system is not None
    form._add_case(cv.name, cv.scenario, best[0], system, gamma, phi)
    return True


def _interval_system(kind: str, system: System, x: float) -> tuple[System | None, float]:
    if kind == "common_gain_margin":
        return system, x
    if kind == "delay_max":
        return (system.with_delay(x) if isinstance(system, Teleoperator) else None), 1.0
    return _with_ke(system, x), 1.0


def _probe(form: Any, system: System, gamma: float, phi: Array) -> float:
    g = {k: gamma * v for k, v in form.spec.gains(list(phi)).items()}
    r = system.closed_loop(g).realize()
    form.evaluations += 1
    return float(characteristic_roots(r.A, r.delayed, count=1).spectral_abscissa)
