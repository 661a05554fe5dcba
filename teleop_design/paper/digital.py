"""The paper's systems under a digital controller: the stability limits at 1, 5 and 20 kHz
beside the continuous ones (section 5: "computational delay if a digital control system is
interposed between the two subsystems")."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..analysis.crossings import stability_limits
from ..analysis.path import path_along
from ..errors import RequestError
from ..models.digital import DigitalController
from ..problem_file import Problem
from .results import DigitalLimits, DigitalRow

__all__ = ["RATES", "digital_limits"]

RATES: tuple[float, ...] = (1e3, 5e3, 20e3)
"""The sample rates the report shows, Hz."""


def digital_limits(effector_problem: Problem, teleop_problem: Problem,
                   rates: Sequence[float] = RATES) -> DigitalLimits:
    """The largest stable position gain of the paper's effector (Figure 4(A): ``Kp``) and
    teleoperator (Figure 7(A): ``Kp,master`` at the file's ``Kp,slave``), continuous and at each
    sample rate, with the frequency of the crossing that ends the stable range.

    The controller samples with no computation delay (the command follows each sample at
    once: the hold alone) and differences the position for ``Kd``; every crossing is the exact
    unit-circle crossing of the sampled-data loop.

    Raises
    ------
    RequestError
        A problem of the wrong kind, or a system with no finite limit from 0.
    """
    rows = []
    for rate in (None, *rates):
        ctrl = None if rate is None else DigitalController(1.0 / rate)
        e = _limit(effector_problem, "Kp", ctrl)
        t = _limit(teleop_problem, "master.Kp", ctrl)
        rows.append(DigitalRow(rate, e[0], e[1], t[0], t[1]))
    return DigitalLimits(rows[0], tuple(rows[1:]))


def _limit(problem: Problem, vary: str, ctrl: DigitalController | None) -> tuple[float, float]:
    system = problem.system.with_controller(ctrl)
    gains = {k: v for k, v in problem.gains.items() if k != vary}
    lim = stability_limits(path_along(system, gains, vary), 0.0, np.inf)
    if not lim.stable_intervals or lim.stable_intervals[0][0] != 0.0 or not np.isfinite(
            lim.stable_intervals[0][1]):
        raise RequestError(f"{problem.source}: no finite stability limit of {vary} from 0")
    top = float(lim.stable_intervals[0][1])
    omega = next((c.omega for c in lim.crossings if c.gain == top), float("nan"))
    return top, float(omega)
