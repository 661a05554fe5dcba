"""The nlp method's variables: ``t ∈ [0, 1]^m`` to gains, gains to the loop's matrices
(:meth:`Affine.substitute`), the balancing similarity, and the loops it imposes stability on
(channel delays changed, a contact)."""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from ...errors import RequestError
from ...models.affine import Affine
from ...models.closed_loop import ClosedLoop
from ...models.system import Effector, System
from ..spec import DesignSpec
from .point import NlpPoint

Array = NDArray[np.float64]

Substitution = tuple[dict[Hashable, float], dict[Hashable, dict[Hashable, float]]]
"""``(fixed, linear)`` of :meth:`Affine.substitute`: gain name -> value, and gain name ->
``{variable index: factor}``."""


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
def _substitution(spec: DesignSpec, loop: ClosedLoop, gamma: float = 1.0) -> Substitution:
    """The gains in the variables ``φ``: ``g = γ (constant + factor φ_k)``, as the arguments of
    :meth:`Affine.substitute` (``γ`` scales every gain: a gain-margin case)."""
    owner = {t: k for k, v in enumerate(spec.variables) for t in v.targets}
    fixed: dict[Hashable, float] = {}
    linear: dict[Hashable, dict[Hashable, float]] = {}
    for name in loop.gain_names:
        if name in owner:
            linear[name] = {owner[name]: gamma * 1.0}
        elif spec.force_reflection is not None and name == "slave.Kp":
            r = spec.force_reflection
            if "master.Kp" in owner:
                linear[name] = {owner["master.Kp"]: gamma * r}
            else:
                fixed[name] = gamma * (r * spec.base_gains.get("master.Kp", 0.0))
        else:
            fixed[name] = gamma * float(spec.base_gains.get(name, 0.0))
    return fixed, linear


def _lift(aff: Affine, sub: Substitution) -> Affine:
    """``aff`` (in the gains) as an affine matrix in the variables ``φ`` (keys: indices)."""
    return aff.substitute(*sub)


def _at(aff: Affine, phi: Array) -> Array:
    """An affine matrix in the variables at ``φ``."""
    return aff.at(dict(enumerate(phi)))


def _balanced(aff: Affine, d: Array) -> Affine:
    """``D⁻¹ M D`` with ``D = diag(d)``."""
    return aff.map(lambda M: (M / d[:, None]) * d[None, :])


def _casadi(aff: Affine, phi: Any) -> Any:
    """The affine matrix at CasADi symbols ``φ`` (sparse constants)."""
    import casadi as ca

    return aff.expr({k: phi[k] for k in aff.terms}, convert=lambda M: ca.sparsify(ca.DM(M)))




def _balance_vector(S: Array) -> Array:
    """Diagonal ``d`` with ``D⁻¹ S D`` balanced (powers of 2; LAPACK gebal, no permutation)."""
    _, (scale, _perm) = sla.matrix_balance(S + 1e-300, permute=False, separate=True)
    return np.asarray(scale, float)


def _with_ke(system: System, ke: float) -> System | None:
    """The system in contact with stiffness ``ke`` (N/m), ``None`` where ``Ke`` does not enter."""
    device = system.device if isinstance(system, Effector) else system.device("slave")
    return None if device.port_fixed else system.in_contact(float(ke))

