"""Every figure, number and claim of the paper, computed from its figure problems.

Biggers, Jacobsen & Davis, *Linear Analysis of a Force Reflective Teleoperator*
(``../shared/paper/``). Each figure part is a problem file (``problems/fig4a.toml`` …
``fig9b.toml``); :func:`reproduce` takes those problems already parsed
(:func:`teleop_design.problem_file.load_problem`) and returns a frozen
:class:`~teleop_design.paper.results.Reproduction`: the root locus of each figure part, the
paper's numbers beside the computed ones, the stiffness comparison behind "half as stiff", the
lag behind Figure 9's crossing, and a verdict on each qualitative statement. It reads and writes
no files; :mod:`teleop_design.paper.report` turns the results into figures and Markdown.
"""

from __future__ import annotations

from collections.abc import Mapping

from .._threads import with_single_blas_thread
from ..errors import RequestError
from ..problem_file import Problem
from .claims import (
    _fig5a_body,
    _force_gain_offsets_lag,
    _jitter_limits,
    _lag_claims,
    _load_poles_to_zeros,
    _reduced_zeros,
    _softening,
    _sum_rule,
    _triad_claims,
)
from .digital import digital_limits
from .lag import fit_lag, true_delay
from .locus import _effector, _first_unstable, _teleoperator, band_crossing, figure_locus
from .results import (
    ACTUATOR_LOAD_BAND,
    FIGURES,
    PAPER_EFFECTOR_LIMIT,
    PAPER_LAG_GAIN,
    PAPER_LAG_OMEGA,
    PAPER_TELEOP_LIMIT,
    FigureLocus,
    PaperNumber,
    Reproduction,
)
from .stiffness import compare_stiffness

__all__ = ["reproduce"]

@with_single_blas_thread
def reproduce(problems: Mapping[str, Problem]) -> Reproduction:
    """Compute every figure, number and claim of the paper from its figure problems.

    Parameters
    ----------
    problems
        The parsed problem of each key of :data:`FIGURES`.

    Raises
    ------
    RequestError
        A figure's problem is missing or of the wrong kind.
    """
    missing = [k for k in FIGURES if k not in problems]
    if missing:
        raise RequestError(f"missing figure problems: {', '.join(missing)}")
    for k in ("fig7a", "fig7b", "fig8a", "fig8b", "fig9a", "fig9b"):
        _teleoperator(problems[k])
    for k in ("fig4a", "fig4b", "fig5a", "fig5b"):
        _effector(problems[k])
    figs = {k: FigureLocus(k, problems[k], figure_locus(problems[k])) for k in FIGURES}

    e_cross = _first_unstable(figs["fig4a"].locus.limits.crossings)
    t_cross = _first_unstable(figs["fig7a"].locus.limits.crossings)
    if e_cross is None or t_cross is None:
        raise RequestError("Figures 4(A) and 7(A) must have a crossing to instability")
    slave_kp = problems["fig7a"].gains.get("slave.Kp", 0.0)
    stiff = compare_stiffness(problems["fig4a"], problems["fig7a"])
    lag = fit_lag(problems["fig9a"])
    f9 = band_crossing(figs["fig9a"].locus.limits.crossings, ACTUATOR_LOAD_BAND)

    numbers = [
        PaperNumber("effector: Kp at the crossing (Figure 4(A))", "4.1", PAPER_EFFECTOR_LIMIT,
                    e_cross.gain, "V/m", 1.0),
        PaperNumber("effector: crossing frequency", "4.1", None, e_cross.omega, "rad/s", 0.0),
        PaperNumber(f"teleoperator: Kp,master at the crossing, Kp,slave = {slave_kp:g} V/m "
                    "(Figure 7(A))", "4.1", PAPER_TELEOP_LIMIT, t_cross.gain, "V/m", 1.0),
        PaperNumber("teleoperator: crossing frequency", "4.1", None, t_cross.omega, "rad/s", 0.0),
        PaperNumber("Kp,master + Kp,slave at the teleoperator's crossing (paper: equal to the "
                    "effector's limit)", "4.1", PAPER_EFFECTOR_LIMIT, t_cross.gain + slave_kp,
                    "V/m", 1.0),
        PaperNumber("intersystem over effector stiffness at the limits, force reflection "
                    "about 1 (\"half as stiff\")", "4.1", 0.5, stiff.ratios[0], "1", 0.01),
    ]
    if f9 is not None:
        T = _teleoperator(problems["fig9a"]).to_slave.T
        numbers += [
            PaperNumber(f"lag model: actuator/load crossing gain at T = {T * 1e3:.4g} ms "
                        "(Figure 9(A))", "5", PAPER_LAG_GAIN, f9.gain, "V/m", 1.0),
            PaperNumber("lag model: actuator/load crossing frequency", "5", PAPER_LAG_OMEGA,
                        f9.omega, "rad/s", 1.0),
        ]
    if lag.reproduced is not None:
        numbers.append(PaperNumber("lag T that reproduces the crossing (not given in the paper)",
                                   "5", None, lag.reproduced.T, "s", 0.0))

    claims = (
        _load_poles_to_zeros(figs["fig4a"]),
        _softening(
            "softening_effector", "3.1, Figure 4(B)", figs["fig4b"],
            "As Kf rises at fixed Kp the actuator/load poles become less damped and decrease in "
            "magnitude (softening); the actuator/structure poles move toward the imaginary axis "
            "and go unstable.", damping_claimed=True, jitter_claimed=True,
        ),
        _softening(
            "softening_teleoperator", "4.1, Figure 7(B)", figs["fig7b"],
            "Raising the master's force gain at constant position gains softens the teleoperator "
            "as in Figure 4(B): it becomes more backdriveable, while the high-frequency poles "
            "migrate toward the imaginary axis.", damping_claimed=False, jitter_claimed=True,
        ),
        _softening(
            "softening_reduced", "4.2, Figure 8(B)", figs["fig8b"],
            "In the reduced model, as the master's force gain rises the system becomes more "
            "\"free\": it behaves as if the actuator were disconnected at the master.",
            damping_claimed=False, jitter_claimed=False, free_handle=True,
        ),
        _jitter_limits(figs),
        _reduced_zeros(figs["fig8a"]),
        _sum_rule(problems["fig7a"], e_cross.gain),
        *_triad_claims(figs),
        *_lag_claims(figs["fig9a"]),
        _force_gain_offsets_lag(figs["fig9b"]),
    )
    eff5 = _effector(problems["fig5a"])
    return Reproduction(
        tuple(figs[k] for k in FIGURES), tuple(numbers), stiff, lag, claims,
        _fig5a_body(eff5.params), true_delay(problems["fig9a"]),
        digital_limits(problems["fig4a"], problems["fig7a"]),
    )
