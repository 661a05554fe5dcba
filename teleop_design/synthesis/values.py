"""What a design's objectives and constraint values are made of: the objectives at a gain
set, and one constraint's value against its limit (shared by the continuous evaluation,
:mod:`~teleop_design.synthesis.evaluate`, and the sampled-data one,
:mod:`~teleop_design.synthesis.digital`)."""

from __future__ import annotations

from collections.abc import Mapping

from .._threads import with_single_blas_thread
from ..analysis.criteria import force_bandwidth, free_space_impedance, intersystem_stiffness
from ..models.system import System
from .result import ConstraintValue

__all__ = ["objectives"]

_ACTIVE_RTOL = 1e-3  # a constraint within 0.1 % of its bound counts as active


@with_single_blas_thread
def objectives(system: System, gains: Mapping[str, float], names: tuple[str, ...]) -> dict[str, float]:
    """The named objectives at ``gains`` (SI: N/m, N·s/m, kg, rad/s)."""
    out: dict[str, float] = {}
    if "intersystem_stiffness" in names:
        out["intersystem_stiffness"] = float(intersystem_stiffness(system, gains))
    if "drag" in names or "mass" in names:
        z = free_space_impedance(system, gains)
        if "drag" in names:
            out["drag"] = float(z.drag)
        if "mass" in names:
            out["mass"] = float(z.mass)
    if "force_bandwidth" in names:
        out["force_bandwidth"] = float(force_bandwidth(system, gains).omega)
    return out


def _cv(name: str, value: float, limit: float, sense: str, unit: str,
        searched_to: float | None = None) -> ConstraintValue:
    ok = value >= limit if sense == ">=" else value <= limit
    scale = max(abs(limit), 1e-12)
    active = bool(ok and abs(value - limit) <= _ACTIVE_RTOL * scale)
    return ConstraintValue(name, float(value), float(limit), sense, bool(ok), active, unit,  # type: ignore[arg-type]
                           searched_to=searched_to)
