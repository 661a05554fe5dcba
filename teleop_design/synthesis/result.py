"""Result types shared by the design methods, the Pareto sweep and the recommendation."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["ConstraintValue", "Evaluation", "FrontPoint", "FrontStatus", "Front", "FrontArrays"]


@dataclass(frozen=True)
class ConstraintValue:
    """One constraint at one design, in its own unit.

    ``value`` is what was computed (e.g. the common gain margin, 1; the drag, N·s/m);
    ``limit`` the bound from the problem; ``sense`` whether ``value`` must be ``">="`` or
    ``"<="`` the limit; ``satisfied`` the verdict; ``active`` whether the design sits on the
    bound (within the method's tolerance); ``scenario`` the parameter set it was worst in.
    ``searched_to`` is how far a value found by a bounded search was searched, in its unit
    (the common gain margin and the critical contact stiffness, to twice the limit): an
    infinite ``value`` then means "none found up to ``searched_to``"; ``None`` where the value
    is exact (an infinite one is unbounded).
    """

    name: str
    value: float
    limit: float
    sense: Literal[">=", "<="]
    satisfied: bool
    active: bool = False
    unit: str = ""
    scenario: str = "nominal"
    searched_to: float | None = None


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
    sample_period: float | None = None
    """The digital controller's sample period at this point, s, where the front is over it
    (the sample period a design variable, :class:`~teleop_design.synthesis.spec.SamplePeriod`):
    its gains, objectives and constraints are those of the loop run at this period. ``None``
    on any other front (a fixed controller's period is the problem's)."""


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
    the wall time. :meth:`to_numpy` gives the gains and objectives as arrays,
    :meth:`to_records` one dict per point (``pandas.DataFrame(front.to_records())``), with the
    units of their keys in :attr:`units`.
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
    gain_units: Mapping[str, str] = field(default_factory=dict)
    """Gain name -> unit, from the system designed (its devices' command units:
    ``"V/m"``, ``"A/m"``, …); a gain missing here takes the Table 1 unit."""

    @property
    def gain_names(self) -> tuple[str, ...]:
        """The gains of the points, in the order of the first point's (``"master.Kp"``, …),
        then any others in sorted order."""
        names = list(self.points[0].gains) if self.points else []
        extra = sorted({k for p in self.points for k in p.gains} - set(names))
        return tuple(names + extra)

    @property
    def units(self) -> dict[str, str]:
        """The SI unit of every key of :meth:`to_records`: gains (their device's command unit
        per m, N or m/s: V/m, V/N, V·s/m on a Table 1 side) and objectives (N/m, N·s/m, kg,
        rad/s)."""
        from ..models.system import GAIN_UNITS
        from .spec import OBJECTIVE_UNITS

        out = {g: self.gain_units.get(g) or GAIN_UNITS.get(g.rpartition(".")[2], "")
               for g in self.gain_names}
        out.update({o: OBJECTIVE_UNITS.get(o, "") for o in self.objectives})
        if self.over_sample_period:
            out["sample_period"] = "s"
        return out

    @property
    def over_sample_period(self) -> bool:
        """Whether the points carry their own sample period (a front over the sample
        period, :attr:`FrontPoint.sample_period`)."""
        return any(p.sample_period is not None for p in self.points)

    def to_numpy(self) -> FrontArrays:
        """The gains and objectives of the points as float arrays (a gain a point lacks is 0,
        as everywhere in teleop-design).

        Returns
        -------
        FrontArrays
            ``gains`` of shape ``(P, V)`` (columns ``names``), ``objectives`` of shape
            ``(P, 2)`` (columns ``objective_names``), rows in the order of ``points``, and
            ``units``.
        """
        names = self.gain_names
        gains = np.array([[float(p.gains.get(g, 0.0)) for g in names] for p in self.points],
                         dtype=float).reshape(len(self.points), len(names))
        objectives = np.array([[float(p.objectives[o]) for o in self.objectives]
                               for p in self.points], dtype=float)
        objectives = objectives.reshape(len(self.points), len(self.objectives))
        return FrontArrays(names, tuple(self.objectives), gains, objectives, self.units)

    def to_records(self) -> list[dict[str, Any]]:
        """One dict per point: every gain (``"master.Kp"``, …) and both objectives
        (``"intersystem_stiffness"``, ``"drag"``, …), floats in SI units (:attr:`units`), and
        ``"active"``, the constraints that bind there (a tuple of names); on a front over the
        sample period also ``"sample_period"`` (s; the rate is the objective
        ``"sample_rate"``, Hz).

        ``pandas.DataFrame(front.to_records())`` is a table of the front, one row per point.
        """
        arrays = self.to_numpy()
        out = []
        for i, p in enumerate(self.points):
            rec: dict[str, Any] = {g: float(arrays.gains[i, j]) for j, g in enumerate(arrays.names)}
            rec.update({o: float(arrays.objectives[i, j])
                        for j, o in enumerate(arrays.objective_names)})
            if self.over_sample_period:
                rec["sample_period"] = p.sample_period
            rec["active"] = tuple(p.active)
            out.append(rec)
        return out


@dataclass(frozen=True)
class FrontArrays:
    """A front as arrays (:meth:`Front.to_numpy`), SI units.

    Attributes
    ----------
    names
        The gains, columns of ``gains`` (``"master.Kp"``, …).
    objective_names
        The objectives, columns of ``objectives``.
    gains
        Shape ``(P, V)``: V/m, V/N, V·s/m.
    objectives
        Shape ``(P, 2)``: N/m, N·s/m, kg or rad/s.
    units
        The unit of every name.
    """

    names: tuple[str, ...]
    objective_names: tuple[str, ...]
    gains: NDArray[np.float64]
    objectives: NDArray[np.float64]
    units: Mapping[str, str]
