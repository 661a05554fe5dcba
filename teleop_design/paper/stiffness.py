"""The stiffness comparison behind the paper's "half as stiff" (section 4.1)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..analysis.criteria import static_contact
from ..analysis.crossings import stability_limits
from ..analysis.path import Path, path_along
from ..errors import RequestError
from ..models.system import Effector, Teleoperator
from ..problem_file import Problem
from .results import StiffnessComparison

__all__ = ["compare_stiffness"]

def compare_stiffness(effector_problem: Problem, teleop_problem: Problem,
                      fractions: Sequence[float] = (1.0, 0.5, 0.25)) -> StiffnessComparison:
    """Effector static stiffness against teleoperator intersystem stiffness ("half as stiff").

    The effector is ``effector_problem``'s (Kf as in the file, Kp varied); the teleoperator is
    ``teleop_problem``'s with both position gains equal (force reflection ratio about one) and
    its force gains as in the file. Each is evaluated at the same fractions of its own
    largest stable position gain, found exactly (:func:`stability_limits`) along ``Kp`` (the
    tied pair ``master.Kp = slave.Kp`` for the teleoperator).

    Raises
    ------
    RequestError
        A system is of the wrong kind, or has no finite stability limit in Kp.
    """
    eff, tel = effector_problem.system, teleop_problem.system
    if not isinstance(eff, Effector) or not isinstance(tel, Teleoperator):
        raise RequestError("compare_stiffness needs an effector problem and a teleoperator problem")
    e_gains = {k: v for k, v in effector_problem.gains.items() if k != "Kp"}
    t_gains = {k: v for k, v in teleop_problem.gains.items() if not k.endswith(".Kp")}
    e_lim = _upper_limit(path_along(eff, e_gains, "Kp"), effector_problem.source)
    t_lim = _upper_limit(path_along(tel, t_gains, "Kp"), teleop_problem.source)
    ke, kt, fr, ce, ct = [], [], [], [], []
    p = eff.params
    c = p.Km * p.G / p.R
    plain = not any(e_gains.values()) and not any(t_gains.values()) and tel.master == tel.slave \
        == p and tel.master_order == tel.slave_order == eff.order == 5
    for f in fractions:
        ke.append(static_contact(eff, {**e_gains, "Kp": f * e_lim}).stiffness)
        sc = static_contact(tel, {**t_gains, "master.Kp": f * t_lim, "slave.Kp": f * t_lim})
        kt.append(sc.stiffness)
        fr.append(sc.force_reflection_ratio)
        ce.append(p.K5 + p.Ke + 1.0 / (1.0 / p.K4 + 1.0 / (c * f * e_lim)) if plain else math.nan)
        ct.append(p.K5 + p.Ke + 1.0 / (2.0 / p.K4 + 1.0 / (c * f * t_lim)) if plain else math.nan)
    return StiffnessComparison(e_lim, t_lim, tuple(float(f) for f in fractions), tuple(ke),
                               tuple(kt), tuple(fr), c, tuple(ce), tuple(ct))


def _upper_limit(path: Path, source: str) -> float:
    lim = stability_limits(path, 0.0, np.inf)
    if not lim.stable_intervals or lim.stable_intervals[0][0] != 0.0 or not np.isfinite(
        lim.stable_intervals[0][1]
    ):
        raise RequestError(f"{source}: no finite stability limit of {path.name} from 0")
    return float(lim.stable_intervals[0][1])


# --------------------------------------------------------------------------- Figure 9's lag
