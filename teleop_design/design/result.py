"""Result types shared by the design methods, the Pareto sweep and the recommendation."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Literal

__all__ = ["ConstraintValue", "Evaluation", "FrontPoint", "FrontStatus", "Front"]


@dataclass(frozen=True)
class ConstraintValue:
    """One constraint at one design, in its own unit.

    ``value`` is what was computed (e.g. the common gain margin, 1; the drag, N·s/m);
    ``limit`` the bound from the problem; ``sense`` whether ``value`` must be ``">="`` or
    ``"<="`` the limit; ``satisfied`` the verdict; ``active`` whether the design sits on the
    bound (within the method's tolerance); ``scenario`` the parameter set it was worst in.
    """

    name: str
    value: float
    limit: float
    sense: Literal[">=", "<="]
    satisfied: bool
    active: bool = False
    unit: str = ""
    scenario: str = "nominal"


@dataclass(frozen=True)
class Evaluation:
    """A design evaluated by the exact analyses, independently of any optimizer.

    ``objectives`` maps objective names (``"intersystem_stiffness"``, ``"drag"``, …) to values
    in SI units (N/m, N·s/m, kg, rad/s). ``feasible`` is true only when every constraint holds
    in every scenario.
    """

    gains: Mapping[str, float]
    objectives: Mapping[str, float]
    constraints: tuple[ConstraintValue, ...]
    feasible: bool

    @property
    def violated(self) -> tuple[ConstraintValue, ...]:
        """The constraints that do not hold."""
        return tuple(c for c in self.constraints if not c.satisfied)


@dataclass(frozen=True)
class FrontPoint:
    """A non-dominated design on a Pareto front."""

    gains: Mapping[str, float]
    objectives: Mapping[str, float]
    constraints: tuple[ConstraintValue, ...]
    active: tuple[str, ...]
    """Names of the constraints that bind at this point."""


class FrontStatus(Enum):
    """Outcome of a front computation."""

    OK = "ok"
    """At least one feasible point was found; every point was verified."""
    INFEASIBLE = "infeasible"
    """The request cannot be met: no design within the bounds meets every constraint, as far
    as the method can tell for the whole box (``message`` names the binding one)."""
    FAILED = "failed"
    """The method failed (a solver error, or none of the few designs it proposed is feasible):
    this says nothing about the problem, which may have feasible designs that another method
    finds; ``message`` says how it failed."""


@dataclass(frozen=True)
class Front:
    """A Pareto front of two objectives.

    ``points`` are sorted by the first objective; ``hypervolume`` is measured against
    ``reference`` (a point worse than every design in both objectives, in SI units);
    ``evaluations`` counts model evaluations (one closed loop at one gain set); ``seconds`` is
    the wall time.
    """

    method: str
    objectives: tuple[str, str]
    points: tuple[FrontPoint, ...]
    hypervolume: float
    reference: tuple[float, float]
    status: FrontStatus
    message: str = ""
    evaluations: int = 0
    seconds: float = 0.0
    extra: Mapping[str, object] = field(default_factory=dict)
