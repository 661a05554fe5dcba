"""LMI certificates of stability and performance, solved with cvxpy and Clarabel, each
checked again in float64.

- :mod:`.solver`: the plumbing (:class:`SolverOptions`, :class:`CertStatus`,
  :func:`solve_lmi`, :func:`solver_outcome`, :func:`state_scaling`, :func:`power_of_two`,
  the float64 check);
- :mod:`.decay`: the decay rate (:func:`decay_rate_certificate`, :func:`max_decay_rate`);
- :mod:`.transfer`: the H∞ norm (:func:`hinf_norm`) and passivity (:func:`positive_real`);
- :mod:`.delay`: the Jensen Lyapunov–Krasovskii delay bound (:func:`delay_lk_certificate`,
  :func:`delay_lk_bound`);
- :mod:`.loops`: the same for a closed loop (:func:`loop_ports`, :func:`loop_decay_rate`,
  :func:`loop_hinf_norm`, :func:`loop_passivity`, :func:`loop_delay_bound`).

The lemmas, the scaling and the checks: ``docs/lmi.md``. Solver trouble is an outcome, not
an exception: ``CertStatus.INACCURATE`` or ``CertStatus.FAILED`` with the solver's message.
"""

from .decay import LYAPUNOV, DecayCertificate, DecayRate, decay_rate_certificate, max_decay_rate
from .delay import DelayBound, DelayCertificate, delay_lk_bound, delay_lk_certificate
from .loops import (
    OutputSpec,
    loop_decay_rate,
    loop_delay_bound,
    loop_hinf_norm,
    loop_passivity,
    loop_ports,
)
from .solver import (
    CertStatus,
    Check,
    Scaling,
    SolverOptions,
    power_of_two,
    solve_lmi,
    solver_outcome,
    state_scaling,
)
from .transfer import HinfNorm, Passivity, hinf_norm, positive_real

__all__ = [
    "power_of_two", "LYAPUNOV", "solve_lmi", "solver_outcome", "state_scaling", "CertStatus",
    "SolverOptions", "Scaling", "Check", "DecayCertificate", "DecayRate", "HinfNorm",
    "Passivity", "DelayCertificate", "DelayBound", "OutputSpec", "decay_rate_certificate",
    "max_decay_rate", "hinf_norm", "positive_real", "delay_lk_certificate", "delay_lk_bound",
    "loop_ports", "loop_decay_rate", "loop_hinf_norm", "loop_passivity", "loop_delay_bound",
]
