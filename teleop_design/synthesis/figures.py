"""What the design report draws beyond the design itself: the root loci at the recommendation
along each design variable, and the impedance and hybrid parameters.

:func:`report_data` computes them (:func:`~teleop_design.analysis.delay.delay_locus` under
an exact delay, :func:`~teleop_design.analysis.locus.root_locus` otherwise;
:func:`~teleop_design.analysis.twoport.hybrid_response`);
:func:`~teleop_design.synthesis.report.write_design_report` draws and writes them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..analysis.locus import RootLocus
from ..models.system import Teleoperator
from .spec import DesignSpec, Variable

if TYPE_CHECKING:
    from ..analysis.twoport import HybridResponse
    from .api import DesignResult

__all__ = ["LOCUS_POINTS", "VariableLocus", "ReportData", "design_loci", "report_data"]

LOCUS_POINTS = 25
"""Values along each variable at which a locus under an exact delay computes its roots."""


@dataclass(frozen=True)
class ReportData:
    """The computed content of a design report's figures.

    Attributes
    ----------
    loci
        The root locus along each design variable at the recommendation.
    hybrid
        The free-space impedance and hybrid parameters at the recommendation (``None`` for
        an effector).
    """

    loci: tuple[VariableLocus, ...]
    hybrid: HybridResponse | None


def report_data(result: DesignResult, spec: DesignSpec, *, points: int = LOCUS_POINTS
                ) -> ReportData | None:
    """The loci and the hybrid response at the recommended gains of ``result`` (``None``
    without a recommendation)."""
    v = result.verification
    if v is None:
        return None
    system = spec.scenarios[0].system
    hybrid = None
    if isinstance(system, Teleoperator):
        from ..analysis.twoport import hybrid_response

        hybrid = hybrid_response(system, v.gains)
    return ReportData(design_loci(spec, v.gains, points=points), hybrid)


@dataclass(frozen=True)
class VariableLocus:
    """The root locus along one design variable at the recommendation.

    ``locus.vary`` names the gain(s) varied; ``value`` is the recommended value (its unit is
    ``locus.unit``); ``note`` says what was held (e.g. the slave's Kp under a force-reflection
    tie).
    """

    variable: str
    value: float
    locus: RootLocus
    note: str = ""


def design_loci(spec: DesignSpec, gains: Mapping[str, float], *, points: int = LOCUS_POINTS
                ) -> tuple[VariableLocus, ...]:
    """The root locus along each variable over its bounds, the other gains as in ``gains``.

    Under an exact delay: the rightmost roots at ``points`` values with the exact crossings
    (:func:`~teleop_design.analysis.delay.delay_locus`); otherwise the full locus
    (:func:`~teleop_design.analysis.locus.root_locus`).
    """
    from ..analysis.delay import delay_locus
    from ..analysis.locus import root_locus
    from ..analysis.path import path_along

    system = spec.scenarios[0].system
    # a digital law holds its channel delay in the sampled loop's memory: the full locus
    delayed = not getattr(system, "digital", False) and system.closed_loop(gains).has_delay
    out = []
    for var in spec.variables:
        value = float(gains[var.targets[0]])
        note = ""
        if spec.force_reflection is not None and "master.Kp" in var.targets:
            note = (f"slave.Kp held at {gains.get('slave.Kp', 0.0):.5g} "
                    f"{system.gain_unit('slave.Kp')}")
        unit = system.gain_unit(var.targets[0])
        if delayed:
            d = delay_locus(system, list(var.targets), var.low, var.high, points=points,
                            gains=_values(var, points, value), at=gains)
            locus = RootLocus(" = ".join(var.targets), unit, d.gains, d.roots,
                              d.roots[0].copy(), None, d.limits)
        else:
            base = var.targets[0].rpartition(".")[2]
            vary = base if len(var.targets) > 1 else var.targets[0]
            locus = replace(root_locus(path_along(system, gains, vary), var.low, var.high),
                            vary=" = ".join(var.targets))
        out.append(VariableLocus(var.name, value, locus, note))
    return tuple(out)


def _values(var: Variable, points: int, value: float) -> np.ndarray:
    if var.scale == "log":
        ks = np.geomspace(var.low, var.high, points)
    else:
        ks = np.linspace(var.low, var.high, points)
    return np.unique(np.r_[ks, value])
