"""What a level of the nlp method gives back (:class:`NlpPoint`) and the states it passes on:
tracked roots, warm starts, unchecked solves."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..result import Evaluation

__all__ = ["NlpStatus", "NlpPoint"]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]


class NlpStatus(Enum):
    """Outcome of one NLP level."""

    OPTIMAL = "optimal"
    """A local optimum that the independent check found feasible."""
    INFEASIBLE = "infeasible"
    """IPOPT found no feasible point from this start (``message`` names the closest miss)."""
    FAILED = "failed"
    """The solver failed, or its point did not pass the check within ``NlpSettings.rounds``."""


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



@dataclass
class _Warm:
    form: Any  # the _Formulation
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

