"""Matrices affine in named parameters: the one type the model, the analyses and the design
methods share.

A closed loop's matrices are affine in its gains (``M_0 + Σ g_i M_i``, keyed by gain name);
a design method re-expresses them in its own variables (:meth:`Affine.substitute`), pads or
balances them (:meth:`Affine.map`), and evaluates them at numbers (:meth:`Affine.at`) or at
symbols of a modelling tool, CasADi or cvxpy (:meth:`Affine.expr`).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Affine"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Affine:
    """A matrix ``M_0 + Σ_k p_k M_k`` affine in parameters ``p_k`` (gain names, or a design
    method's variable indices).

    Parameters
    ----------
    const
        ``M_0``.
    terms
        Parameter -> ``M_k`` (the same shape as ``const``). A parameter without a term has
        coefficient 0.
    """

    const: Array
    terms: Mapping[Hashable, Array] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, ...]:
        """The matrix's shape."""
        return tuple(self.const.shape)

    def at(self, values: Mapping[Hashable, float]) -> Array:
        """The matrix at the given parameter values (missing parameters count as 0)."""
        out = np.array(self.const, dtype=float, copy=True)
        for key, mat in self.terms.items():
            g = values.get(key, 0.0)
            if g:
                out += g * mat
        return out

    def split(self, values: Mapping[Hashable, float], vary: Hashable) -> tuple[Array, Array]:
        """``(M at values with vary = 0, dM/d vary)``."""
        fixed = dict(values)
        fixed[vary] = 0.0
        return self.at(fixed), self.terms.get(vary, np.zeros_like(self.const))

    def expr(self, symbols: Mapping[Hashable, Any], convert: Callable[[Array], Any] | None = None
             ) -> Any:
        """``M_0 + Σ_k symbols[k] M_k`` with symbols of a modelling tool.

        Parameters
        ----------
        symbols
            Parameter -> a scalar expression (CasADi ``SX``/``MX``, a cvxpy expression);
            parameters without a symbol count as 0.
        convert
            Applied to every constant matrix first (``casadi.DM`` with sparsity, say);
            default: the array itself.
        """
        conv = (lambda m: m) if convert is None else convert
        out = conv(self.const)
        for key, mat in self.terms.items():
            if key in symbols and np.any(mat):
                out = out + symbols[key] * conv(mat)
        return out

    def map(self, f: Callable[[Array], Array]) -> Affine:
        """The affine matrix with ``f`` applied to every coefficient (``f`` must be linear:
        a padding, a block, a similarity)."""
        return Affine(np.asarray(f(self.const), dtype=float),
                      {k: np.asarray(f(m), dtype=float) for k, m in self.terms.items()})

    def scaled(self, factor: float) -> Affine:
        """``factor · M``."""
        return self.map(lambda m: factor * m)

    def __add__(self, other: Affine) -> Affine:
        terms = dict(self.terms)
        for k, m in other.terms.items():
            terms[k] = terms[k] + m if k in terms else m
        return Affine(self.const + other.const, terms)

    def substitute(self, fixed: Mapping[Hashable, float],
                   linear: Mapping[Hashable, Mapping[Hashable, float]]) -> Affine:
        """The same matrix in new parameters.

        Parameter ``k`` becomes ``fixed.get(k, 0) + Σ_j linear[k][j] q_j`` in new parameters
        ``q_j``: a design method's variables (``linear = {"master.Kp": {0: 1.0}, "slave.Kp":
        {0: 1.0}}`` ties both gains to variable 0). Terms whose coefficients are all zero are
        dropped.
        """
        const = self.at(fixed)
        terms: dict[Hashable, Array] = {}
        for k, m in self.terms.items():
            for j, c in linear.get(k, {}).items():
                if c:
                    terms[j] = terms[j] + c * m if j in terms else c * m
        return Affine(const, {j: m for j, m in terms.items() if np.any(m)})
