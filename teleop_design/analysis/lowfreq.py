"""The low-frequency port matrices: the bordered characteristic matrix and its series at s = 0.

One builder for every low-frequency port computation (the criteria through
:class:`~teleop_design.analysis.twoport.PortProblem`, the stacked batch of
:class:`~teleop_design.synthesis.batch.BatchEvaluator`, the nlp method's port systems). For a
loop ``E x' = A x + Σ_τ A_τ x(t − τ) + B w``, ``z = C x + D w`` with free inputs ``w_f``
(unknown forces) and prescribed outputs ``z_c`` (imposed motions), the bordered matrix is::

    K(s) = K0 + s K1 − Σ_τ e^{−sτ} Â_τ,
    K0 = [[−A, −B_f], [C_c, D_cf]],   K1 = [[E, 0], [0, 0]],   Â_τ = [[A_τ, 0], [0, 0]]

and its Taylor series at ``s = 0`` is ``K(s) = Σ_j s^j K_j`` with::

    K_0 = K0 − Σ Â_τ,   K_1 = K1 + Σ τ Â_τ,   K_j = −Σ (−τ)^j / j! Â_τ  (j >= 2)

(from ``e^{−sτ} = Σ (−sτ)^j / j!``). Every matrix is an
:class:`~teleop_design.models.affine.Affine` in the loop's gains (``K1`` has no terms), so a
consumer evaluates it at one gain set (:meth:`Affine.at`), stacks it over many, or
substitutes its own variables (:meth:`Affine.substitute`). See ``docs/nlp.md`` for the
moment recursion the consumers solve.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import RequestError
from ..models.affine import Affine
from ..models.closed_loop import ClosedLoop

__all__ = ["Bordered", "bordered", "bordered_matrices"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Bordered:
    """The bordered matrix ``K(s) = K0 + s K1 − Σ_τ e^{−sτ} Â_τ`` of a port problem.

    Attributes
    ----------
    K0
        ``[[−A, −B_f], [C_c, D_cf]]``, affine in the gains.
    K1
        ``[[E, 0], [0, 0]]`` (no gain terms).
    delayed
        ``(τ, Â_τ)``: each delayed matrix bordered to the size of ``K0``.
    n
        Rows of the loop part (the border follows).
    """

    K0: Affine
    K1: Affine
    delayed: tuple[tuple[float, Affine], ...]
    n: int

    def series(self, terms: int) -> tuple[Affine, ...]:
        """``K_0, ..., K_{terms−1}``, the Taylor coefficients of ``K(s)`` at ``s = 0``."""
        if terms < 1:
            raise RequestError(f"terms must be at least 1, got {terms}")
        zero = Affine(np.zeros_like(self.K0.const))
        out = [self.K0 + _total([M for _, M in self.delayed], zero).scaled(-1.0)]
        if terms > 1:
            out.append(self.K1 + _total([M.scaled(tau) for tau, M in self.delayed], zero))
        for j in range(2, terms):
            c = [M.scaled((-tau) ** j / math.factorial(j)) for tau, M in self.delayed]
            out.append(_total(c, zero).scaled(-1.0))
        return tuple(out)


def _total(items: Sequence[Affine], zero: Affine) -> Affine:
    """``zero + items[0] + items[1] + ...`` (in that order, as a running sum)."""
    out = zero
    for it in items:
        out = out + it
    return out


def bordered_matrices(
    E: Array,
    A: Affine,
    B: Affine,
    C: Affine,
    D: Affine,
    delayed: Sequence[tuple[float, Affine]],
    free: Sequence[int],
    prescribed: Sequence[int],
) -> Bordered:
    """The bordered matrix from loop matrices (inputs ``free``, outputs ``prescribed`` by
    index); :func:`bordered` for a :class:`ClosedLoop` by signal name."""
    n = E.shape[0]
    q = len(free)
    fi, ci = list(free), list(prescribed)

    def blk(a: Array, b: Array, c: Array, d: Array) -> Array:
        out = np.zeros((n + q, n + q))
        out[:n, :n] = -a
        out[:n, n:] = -b[:, fi]
        out[n:, :n] = c[ci]
        out[n:, n:] = d[np.ix_(ci, fi)]
        return out

    def pad(a: Array) -> Array:
        out = np.zeros((n + q, n + q))
        out[:n, :n] = a
        return out

    parts = (A, B, C, D)
    keys = list(dict.fromkeys(k for x in parts for k in x.terms))
    terms = {k: blk(*(x.terms.get(k, np.zeros_like(x.const)) for x in parts)) for k in keys}
    K0 = Affine(blk(*(x.const for x in parts)), terms)
    dl = tuple((float(tau), M.map(pad)) for tau, M in delayed)
    return Bordered(K0, Affine(pad(np.asarray(E, float))), dl, n)


def bordered(loop: ClosedLoop, free: Sequence[str], prescribed: Sequence[str]) -> Bordered:
    """The bordered matrix of ``loop`` (its own form: ``E`` singular for a descriptor loop),
    affine in its gains, with the inputs ``free`` left as unknowns and the outputs
    ``prescribed`` imposed.

    Raises
    ------
    RequestError
        An unknown input or output name, or ``free`` and ``prescribed`` of different lengths.
    """
    inputs = [s.name for s in loop.inputs]
    outputs = [s.name for s in loop.outputs]
    if len(free) != len(prescribed):
        raise RequestError(
            f"a port problem needs as many free inputs as prescribed outputs, got {list(free)} "
            f"and {list(prescribed)}"
        )
    for name in free:
        if name not in inputs:
            raise RequestError(f"the loop has no input {name!r} (inputs: {', '.join(inputs)})")
    for name in prescribed:
        if name not in outputs:
            raise RequestError(f"the loop has no output {name!r} (outputs: {', '.join(outputs)})")
    return bordered_matrices(
        np.asarray(loop.E, float), loop.A, loop.B, loop.C, loop.D, loop.delayed,
        [inputs.index(k) for k in free], [outputs.index(k) for k in prescribed],
    )
