"""Named linear blocks: descriptor state space with signal names and units."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError

__all__ = ["Signal", "Block", "block_diag"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Signal:
    """A named signal (state, input or output) with its SI unit."""

    name: str
    unit: str

    def renamed(self, prefix: str) -> Signal:
        """The same signal with ``prefix.`` in front of its name."""
        return Signal(f"{prefix}.{self.name}", self.unit)


@dataclass(frozen=True)
class Block:
    """A linear block ``E dx/dt = A x + B u``, ``y = C x + D u`` with named signals.

    ``E`` is diagonal for the physical models built here (masses, inductance, time
    constants on the diagonal); a zero on it marks an algebraic variable.
    """

    E: Array
    A: Array
    B: Array
    C: Array
    D: Array
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]

    def __post_init__(self) -> None:
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        for name, mat, shape in (
            ("E", self.E, (n, n)),
            ("A", self.A, (n, n)),
            ("B", self.B, (n, m)),
            ("C", self.C, (p, n)),
            ("D", self.D, (p, m)),
        ):
            if np.shape(mat) != shape:
                raise ValueError(f"Block.{name} has shape {np.shape(mat)}, expected {shape}")

    @property
    def n_states(self) -> int:
        """Number of state (or descriptor) variables."""
        return len(self.states)

    def input_index(self, name: str) -> int:
        """Index of the input called ``name``."""
        return _index(self.inputs, name, "input")

    def output_index(self, name: str) -> int:
        """Index of the output called ``name``."""
        return _index(self.outputs, name, "output")

    def state_index(self, name: str) -> int:
        """Index of the state called ``name``."""
        return _index(self.states, name, "state")

    def to_standard(self, zero_names: dict[str, str] | None = None) -> Block:
        """Eliminate algebraic variables and normalise ``E`` to the identity.

        Parameters
        ----------
        zero_names
            For each state name, which parameters its ``E`` entry is made of; used to
            say which zero made the equations improper.

        Raises
        ------
        ParameterError
            The algebraic part is singular: the model with these zero parameters has
            no proper state-space form (index above one).
        """
        e = np.diag(self.E).copy()
        if not np.allclose(self.E, np.diag(e)):
            raise ValueError("to_standard needs a diagonal E")
        alg = np.flatnonzero(e == 0)
        dif = np.flatnonzero(e != 0)
        A, B, C, D = self.A, self.B, self.C, self.D
        if alg.size:
            A22 = A[np.ix_(alg, alg)]
            if np.linalg.matrix_rank(A22) < alg.size:
                names = [self.states[i].name for i in alg]
                culprits = [zero_names.get(s, s) for s in names] if zero_names else names
                key = re.match(r"\w+", culprits[0])
                raise ParameterError(
                    "the equations are improper: with "
                    + " and ".join(f"{c} = 0" for c in culprits)
                    + " the algebraic part cannot be solved for "
                    + ", ".join(names),
                    key=key.group(0) if key else None,
                )
            # x_a = -A22^{-1} (A21 x_d + B2 u)
            S_x = -np.linalg.solve(A22, A[np.ix_(alg, dif)])
            S_u = -np.linalg.solve(A22, B[alg])
            A_new = A[np.ix_(dif, dif)] + A[np.ix_(dif, alg)] @ S_x
            B_new = B[dif] + A[np.ix_(dif, alg)] @ S_u
            C_new = C[:, dif] + C[:, alg] @ S_x
            D_new = D + C[:, alg] @ S_u
            A, B, C, D = A_new, B_new, C_new, D_new
        scale = e[dif]
        return Block(
            E=np.eye(dif.size),
            A=A / scale[:, None],
            B=B / scale[:, None],
            C=C,
            D=D,
            states=tuple(self.states[i] for i in dif),
            inputs=self.inputs,
            outputs=self.outputs,
        )

    def renamed(self, prefix: str) -> Block:
        """The same block with every signal name prefixed by ``prefix.``."""
        return Block(
            self.E,
            self.A,
            self.B,
            self.C,
            self.D,
            tuple(s.renamed(prefix) for s in self.states),
            tuple(s.renamed(prefix) for s in self.inputs),
            tuple(s.renamed(prefix) for s in self.outputs),
        )


def block_diag(*blocks: Block) -> Block:
    """Stack blocks side by side, unconnected."""
    from scipy.linalg import block_diag as bd

    def cat(attr: str) -> Array:
        return bd(*[getattr(b, attr) for b in blocks])

    return Block(
        cat("E"),
        cat("A"),
        cat("B"),
        cat("C"),
        cat("D"),
        tuple(s for b in blocks for s in b.states),
        tuple(s for b in blocks for s in b.inputs),
        tuple(s for b in blocks for s in b.outputs),
    )


def _index(signals: tuple[Signal, ...], name: str, kind: str) -> int:
    for i, s in enumerate(signals):
        if s.name == name:
            return i
    known = ", ".join(s.name for s in signals)
    raise KeyError(f"no {kind} named {name!r} (known: {known})")
