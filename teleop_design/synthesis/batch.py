"""Vectorised evaluation of the static and low-frequency criteria over many gain sets.

For a loop ``E x' = A x + Σ A_τ x(t − τ) + B w`` the characteristic matrix expanded at
``s = 0`` is ``M(s) = M0 + s M1 + s² M2 + …`` with::

    M0 = −(A + Σ A_τ),   M1 = E + Σ τ A_τ,   M2 = −Σ τ²/2 A_τ

(from ``e^{−sτ} = 1 − sτ + s²τ²/2 − …``), each affine in the gains. The operator's dynamic
stiffness ``Z(s) = F_h / x_h`` is obtained in impedance form: the handle position is imposed
through a bordered system ``[[M(s), −b_h], [c_h, 0]] [x; F_h] = [0; x_h]`` whose constant term
stays regular even where ``Z(0) = 0`` (no spring to ground). Its series gives the residual
spring ``k_fs``, the slew drag ``b_fs`` and the apparent mass ``m_fs``. Holding the slave's
load as well (a second border on ``x_e`` with the force ``F_e`` as multiplier) gives the
intersystem stiffness and the force the slave applies to the rigid environment.

The bordered matrices come from :mod:`teleop_design.analysis.lowfreq` (the one builder the
criteria and the nlp method use too), affine in the gains; every gain set is one slice of a
stacked array, solved in one LAPACK call.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..analysis.lowfreq import bordered
from ..errors import RequestError
from ..models.affine import Affine
from ..models.closed_loop import ClosedLoop

__all__ = ["LowFrequency", "BatchEvaluator"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LowFrequency:
    """Low-frequency criteria for a batch of gain sets (arrays of shape ``(P,)``), SI units.

    ``stiffness`` k_is (N/m); ``free_stiffness`` k_fs (N/m); ``drag`` b_fs (N·s/m);
    ``mass`` m_fs (kg); ``force_ratio``: force on the rigid environment over F_h.
    """

    stiffness: Array
    free_stiffness: Array
    drag: Array
    mass: Array
    force_ratio: Array


class BatchEvaluator:
    """Evaluates :class:`LowFrequency` criteria of one teleoperator loop for stacks of gains.

    Parameters
    ----------
    loop
        A teleoperator closed loop (inputs ``F_h``, ``F_e``; outputs ``x_h``, ``x_e``).
    names
        The gains the batch varies, in column order of the gain arrays.
    """

    def __init__(self, loop: ClosedLoop, names: Sequence[str]) -> None:
        inputs = [s.name for s in loop.inputs]
        outputs = [s.name for s in loop.outputs]
        if "F_h" not in inputs or "x_h" not in outputs:
            raise RequestError("the batch criteria need a teleoperator loop (F_h, x_h ports)")
        for n in names:
            loop.check_gain(n)
        self.loop = loop
        self.names = tuple(names)
        oh, oe = outputs.index("x_h"), outputs.index("x_e")
        if loop.C.terms and any(np.any(M[[oh, oe]]) for M in loop.C.terms.values()):
            raise RequestError("handle and slave positions must not depend on the gains")
        fixed = {k: v for k, v in loop.gains.items() if k not in self.names}
        self._N = loop.E.shape[0]
        # the bordered series at s = 0 (analysis.lowfreq), free and with the slave's load held
        free = bordered(loop, ("F_h",), ("x_h",)).series(3)
        held = bordered(loop, ("F_h", "F_e"), ("x_h", "x_e")).series(1)
        self._free = [self._pieces(K, fixed) for K in free]
        self._held = self._pieces(held[0], fixed)

    def _pieces(self, aff: Affine, fixed: Mapping[str, float]) -> tuple[Array, Array]:
        """``(constant at the fixed gains, stacked terms of the varied ones)``."""
        const = aff.at(fixed)
        terms = np.stack([aff.terms.get(n, np.zeros_like(const)) for n in self.names])
        return const, terms

    def _stack(self, const: Array, terms: Array, G: Array) -> Array:
        return const[None] + np.einsum("pi,i...->p...", G, terms)

    def evaluate(self, G: Array | Mapping[str, Array]) -> LowFrequency:
        """Criteria for each row of ``G`` (shape ``(P, len(names))``, or a dict of columns).

        Raises
        ------
        RequestError
            ``G`` has the wrong shape.
        """
        if isinstance(G, Mapping):
            G = np.column_stack([np.asarray(G[n], float) for n in self.names])
        G = np.atleast_2d(np.asarray(G, dtype=float))
        if G.shape[1] != len(self.names):
            raise RequestError(f"gain array must have {len(self.names)} columns, got {G.shape[1]}")
        P, N = G.shape[0], self._N
        # free space: impose x_h = 1, read F_h's series
        N0, N1, N2 = (self._stack(c, k, G) for c, k in self._free)
        rhs = np.zeros((P, N + 1))
        rhs[:, N] = 1.0
        with np.errstate(all="ignore"):
            y0 = _solve(N0, rhs)
            y1 = -_solve(N0, _mv(N1, y0))
            y2 = -_solve(N0, _mv(N1, y1) + _mv(N2, y0))
            k_fs, b_fs, m_fs = y0[:, N], y1[:, N], y2[:, N]
            # slave load held: impose x_h = 1 and x_e = 0
            H0 = self._stack(*self._held, G)
            rhs2 = np.zeros((P, N + 2))
            rhs2[:, N] = 1.0
            z0 = _solve(H0, rhs2)
            k_is = z0[:, N]
            # F_e is the force on the slave's load from outside; the slave pushes back with −F_e
            ratio = -z0[:, N + 1] / k_is
        return LowFrequency(k_is, k_fs, b_fs, m_fs, ratio)


def _solve(M: Array, b: Array) -> Array:
    out = np.full(b.shape, np.nan)
    try:
        return np.linalg.solve(M, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        for i in range(M.shape[0]):
            try:
                out[i] = np.linalg.solve(M[i], b[i])
            except np.linalg.LinAlgError:
                pass
        return out


def _mv(M: Array, v: Array) -> Array:
    return np.einsum("pij,pj->pi", M, v)
