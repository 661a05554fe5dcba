"""The nlp method's port systems: the bordered low-frequency series of a scenario's nominal
loop (:mod:`teleop_design.analysis.lowfreq`) in the method's variables, balanced, giving the
objectives and the smooth limits (stiffness, drag, mass, force reflection)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from ...analysis.lowfreq import bordered
from ...errors import RequestError
from ...models.affine import Affine
from ...models.closed_loop import ClosedLoop
from ...models.system import Effector, System
from ..spec import DesignSpec
from .variables import _at, _balance_vector, _balanced, _lift, _substitution

Array = NDArray[np.float64]


@dataclass
class _Port:
    """A bordered port system of one scenario's nominal loop (objectives and smooth limits)."""

    scenario: str
    K0: Affine
    K1: Affine
    K2: Affine
    rhs: Array
    index: int  # the force unknown
    scale: float  # y[index] = scale · y_b[index]
    stiffness_rhs: Array | None
    stiffness_K0: Affine | None
    stiffness_scale: float
    row_scale: Array  # 1 / the size of each row of K0, K1, K2 at the start
    stiffness_row_scale: Array | None
    held_force_scale: float = 1.0  # F_e = held_force_scale · z_b[index + 1] (held system)
    stiffness_ref: float = 1.0  # |k_is| at the start, N/m (scales the force-reflection rows)


def _port_signals(system: System, loop: ClosedLoop, need: set[str]
                  ) -> tuple[str, str, tuple[str, str] | None]:
    """``(force, motion, held)``: the free input and imposed output of the port, and the
    pair holding the slave's load (``None``: an effector, or an order-3 slave's fixed load)."""
    r = loop.realize()
    outs = [s.name for s in loop.outputs]

    def zero_row(name: str) -> bool:
        i = outs.index(name)
        return not (np.any(r.C[i]) or np.any(r.D[i]))

    held: tuple[str, str] | None
    if isinstance(system, Effector):
        force, motion, held = "F_ext", "x5", None
    else:
        force, motion = "F_h", "x_h"
        held = None if zero_row("x_e") else ("F_e", "x_e")
    if zero_row(motion):
        raise RequestError(f"the load at the port ({motion}) is fixed (order 3): the objectives "
                           f"{', '.join(sorted(need))} do not exist for this system")
    return force, motion, held


def _port(system: System, spec: DesignSpec, need: set[str], scenario: str, phi0: Array) -> _Port:
    """The bordered port systems of one scenario's nominal loop (those of the criteria:
    :mod:`teleop_design.analysis.lowfreq`), in the variables, balanced by a diagonal
    similarity at the start (the symbolic QR does not pivot): ``K_b = D⁻¹ K D``,
    ``r_b = D⁻¹ r``, ``y = D y_b``."""
    loop = system.closed_loop(spec.base_gains)
    force, motion, held = _port_signals(system, loop, need)
    sub = _substitution(spec, loop)
    K0, K1, K2 = (_lift(K, sub) for K in bordered(loop, [force], [motion]).series(3))
    n = loop.E.shape[0]
    d = _balance_vector(np.abs(_at(K0, phi0)))
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    held_K0 = held_rhs = None
    held_d = d
    if held is not None:
        sK0 = _lift(bordered(loop, [force, held[0]], [motion, held[1]]).series(1)[0], sub)
        held_d = _balance_vector(np.abs(_at(sK0, phi0)))
        held_K0 = _balanced(sK0, held_d)
        held_rhs = np.zeros(n + 2)
        held_rhs[n] = 1.0 / held_d[n]
    K0b, K1b, K2b = _balanced(K0, d), _balanced(K1, d), _balanced(K2, d)
    row = np.max(np.abs(_at(K0b, phi0)), axis=1) + np.max(np.abs(_at(K1b, phi0)), axis=1)
    held_row = None
    if held_K0 is not None:
        held_row = 1.0 / np.maximum(np.max(np.abs(_at(held_K0, phi0)), axis=1), 1e-300)
    port = _Port(scenario, K0b, K1b, K2b, rhs / d, n, float(d[n]), held_rhs, held_K0,
                 float(held_d[n]), 1.0 / np.maximum(row, 1e-300), held_row,
                 float(held_d[n + 1]) if held is not None else 1.0)
    k0 = _port_values(port, _port_unknowns(port, phi0))["intersystem_stiffness"]
    return replace(port, stiffness_ref=float(abs(k0)) if np.isfinite(k0) and k0 != 0 else 1.0)




def _port_unknowns(port: _Port, phi: Array) -> list[Array]:
    """The port system's unknowns at ``phi`` (LAPACK solves): ``y0, y1, y2`` and, with the
    slave's load held, ``z0``; balanced coordinates."""
    K0, K1, K2 = _at(port.K0, phi), _at(port.K1, phi), _at(port.K2, phi)
    try:
        lu = sla.lu_factor(K0, check_finite=True)
        y0 = sla.lu_solve(lu, port.rhs)
        y1 = -sla.lu_solve(lu, K1 @ y0)
        y2 = -sla.lu_solve(lu, K1 @ y1 + K2 @ y0)
        out = [y0, y1, y2]
        if port.stiffness_K0 is not None and port.stiffness_rhs is not None:
            out.append(np.linalg.solve(_at(port.stiffness_K0, phi), port.stiffness_rhs))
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
