"""The results of the paper's reproduction: frozen dataclasses, the frequency bands, the paper's numbers.

Modes are told apart by their natural frequency ``|s|``, never by the index of a pole:
the actuator/load interaction lies in :data:`ACTUATOR_LOAD_BAND` (30–600 rad/s), the
actuator/structure "jitter" in :data:`JITTER_BAND` (600–2000 rad/s).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..analysis.locus import RootLocus
from ..errors import RequestError
from ..problem_file import Problem

__all__ = [
    "ACTUATOR_LOAD_BAND", "JITTER_BAND", "FIGURES", "PAPER_EFFECTOR_LIMIT", "PAPER_TELEOP_LIMIT",
    "PAPER_LAG_GAIN", "PAPER_LAG_OMEGA", "LAG_COMPARISON_GAINS", "Verdict", "Measure", "Claim",
    "PaperNumber", "FigureLocus", "StiffnessComparison", "DigitalRow", "DigitalLimits", "LagPoint", "LagFit", "Reproduction",
    "DelayRow", "TrueDelay",
]

CArray = NDArray[np.complex128]

ACTUATOR_LOAD_BAND: tuple[float, float] = (30.0, 600.0)
"""Natural frequencies (rad/s) of the actuator/load interaction."""
JITTER_BAND: tuple[float, float] = (600.0, 2000.0)
"""Natural frequencies (rad/s) of the actuator/structure interaction (the "jitter")."""

FIGURES: tuple[str, ...] = (
    "fig4a", "fig4b", "fig5a", "fig5b", "fig7a", "fig7b", "fig8a", "fig8b", "fig9a", "fig9b",
)
"""The figure parts of the paper, each a problem file ``problems/<key>.toml``."""

PAPER_EFFECTOR_LIMIT = 32805.0
"""V/m; section 4.1: the actuator/structure poles of the effector cross at Kp = 32805 V/m."""
PAPER_TELEOP_LIMIT = 22806.0
"""V/m; section 4.1: the teleoperator's cross at Kp,master = 22806 V/m (Kp,slave = 10000 V/m)."""
PAPER_LAG_GAIN = 8084.0
"""V/m; section 5: the actuator/load poles of the model with lags cross at 8084 V/m ..."""
PAPER_LAG_OMEGA = 125.0
"""rad/s; ... and 125 rad/s (section 5)."""

LAG_COMPARISON_GAINS: tuple[float, ...] = (1000.0, 2000.0, 3000.0, 4000.0, 5000.0, 6000.0,
                                           7000.0, 8000.0)
"""master.Kp values (V/m, slave.Kp as in Figure 9(A)) at which poles with and without the lag
are compared: below the lag's actuator/load crossing at 8084 V/m."""

_COINCIDE = 1e-8
"""Relative distance below which a pole and a zero coincide (a pole-zero-pole triad)."""
_JITTER_SHIFT_MAX = 0.10
"""Largest relative move of the jitter poles that still counts as "almost unchanged"."""


class Verdict(enum.Enum):
    """Whether a statement of the paper holds in the computed model."""

    HOLDS = "holds"
    PARTLY = "holds in part"
    FAILS = "does not hold"


@dataclass(frozen=True)
class Measure:
    """One computed quantity behind a verdict."""

    name: str
    value: float
    unit: str


@dataclass(frozen=True)
class Claim:
    """A qualitative statement of the paper and what the model says about it.

    Attributes
    ----------
    key
        Short identifier (``"softening_effector"``).
    section
        Where the paper says it (``"3.1, Figure 4(B)"``).
    statement
        The statement, paraphrased.
    verdict
        The outcome of the check.
    how
        What was computed.
    measures
        The numbers the verdict rests on.
    note
        What holds and what does not, where the verdict is partial or negative.
    """

    key: str
    section: str
    statement: str
    verdict: Verdict
    how: str
    measures: tuple[Measure, ...]
    note: str = ""


@dataclass(frozen=True)
class PaperNumber:
    """A number the paper prints beside the one computed here.

    ``tolerance`` is one unit of the paper's last printed digit (absolute, same unit);
    ``paper`` is ``None`` where the paper gives no value.
    """

    name: str
    section: str
    paper: float | None
    computed: float
    unit: str
    tolerance: float

    @property
    def difference(self) -> float:
        """``computed − paper`` (NaN where the paper gives no value)."""
        return math.nan if self.paper is None else self.computed - self.paper

    @property
    def agrees(self) -> bool | None:
        """Whether the two agree within the tolerance (``None`` without a paper value)."""
        return None if self.paper is None else abs(self.difference) <= self.tolerance


@dataclass(frozen=True)
class FigureLocus:
    """One figure part: its problem and its locus."""

    key: str
    problem: Problem
    locus: RootLocus


@dataclass(frozen=True)
class StiffnessComparison:
    """Static stiffness of one effector against the teleoperator's intersystem stiffness.

    Index ``i`` of the tuples is the gain ``fractions[i]`` times each system's largest stable
    position gain: ``Kp = f · effector_limit`` for the effector, ``Kp,master = Kp,slave =
    f · symmetric_limit`` for the teleoperator (force reflection ratio about one).

    Attributes
    ----------
    effector_limit
        Largest stable Kp of the effector (Kf = Kd = 0), V/m.
    symmetric_limit
        Largest stable common Kp of master and slave (Kf = Kd = 0), V/m.
    fractions
        Fractions of the limits compared.
    effector_stiffness
        ``F_ext / x5`` at zero frequency (x_d = 0), N/m.
    intersystem_stiffness
        ``F_h / x_h`` at zero frequency with the slave's load held fixed, N/m.
    force_reflection
        Force the slave applies to the fixed environment over the operator's force.
    servo_constant
        ``c = Km·G/R``, N/V: the force the drive exerts per volt at zero speed, so that a
        position gain acts at zero frequency as a spring ``c·Kp`` (N/m).
    effector_closed_form, intersystem_closed_form
        The same stiffnesses from the series-spring closed forms (Kf = Kd = 0, identical
        sides, Kp each for the teleoperator): ``K5 + Ke + (1/K4 + 1/(c Kp))⁻¹`` and
        ``K5 + Ke + (2/K4 + 1/(c Kp))⁻¹``, N/m; NaN where a force gain or unequal sides make
        them inapplicable.
    """

    effector_limit: float
    symmetric_limit: float
    fractions: tuple[float, ...]
    effector_stiffness: tuple[float, ...]
    intersystem_stiffness: tuple[float, ...]
    force_reflection: tuple[float, ...]
    servo_constant: float
    effector_closed_form: tuple[float, ...]
    intersystem_closed_form: tuple[float, ...]

    @property
    def ratios(self) -> tuple[float, ...]:
        """Intersystem over effector stiffness at each fraction."""
        return tuple(t / e for t, e in zip(self.intersystem_stiffness, self.effector_stiffness))


@dataclass(frozen=True)
class DigitalRow:
    """The stability limits at one sample rate (``rate`` ``None``: the continuous controller).

    Attributes
    ----------
    rate
        Sample rate, Hz.
    effector_limit, effector_omega
        Largest stable Kp of the effector (V/m) and its crossing frequency (rad/s).
    teleop_limit, teleop_omega
        Largest stable Kp,master of the teleoperator (V/m) and its crossing frequency.
    """

    rate: float | None
    effector_limit: float
    effector_omega: float
    teleop_limit: float
    teleop_omega: float


@dataclass(frozen=True)
class DigitalLimits:
    """The paper's limits under a digital controller beside the continuous ones."""

    continuous: DigitalRow
    rows: tuple[DigitalRow, ...]


@dataclass(frozen=True)
class LagPoint:
    """The actuator/load crossing of the Figure 9(A) path at one lag ``T``.

    Attributes
    ----------
    T
        Lag time constant, s (the same in both directions).
    gain
        Value of the varied gain at the crossing, V/m.
    omega
        Crossing frequency, rad/s.
    jitter_gain
        Where the actuator/structure poles cross on the same path, V/m (NaN if they do not).
    first
        Whether this is the first loss of stability along the path.
    """

    T: float
    gain: float
    omega: float
    jitter_gain: float
    first: bool


@dataclass(frozen=True)
class LagFit:
    """Which lag reproduces Figure 9's crossing (8084 V/m at 125 rad/s).

    Attributes
    ----------
    paper_gain, paper_omega
        The paper's values, V/m and rad/s.
    omega_tolerance
        Half a unit of the paper's last digit of ω (rad/s): within it ω "reads" as 125.
    scan_T, scan_gain, scan_omega
        The scan over T (s) behind the root brackets; NaN where the path has no
        actuator/load crossing.
    by_gain
        Every T found with the crossing gain equal to ``paper_gain``.
    by_omega
        Every T found with the crossing frequency equal to ``paper_omega``.
    reproduced
        The ``by_gain`` solution whose frequency is within ``omega_tolerance`` of
        ``paper_omega``, or ``None`` if none is.
    at_problem
        The crossing at the problem's own T (the problem file's value).
    """

    paper_gain: float
    paper_omega: float
    omega_tolerance: float
    scan_T: tuple[float, ...]
    scan_gain: tuple[float, ...]
    scan_omega: tuple[float, ...]
    by_gain: tuple[LagPoint, ...]
    by_omega: tuple[LagPoint, ...]
    reproduced: LagPoint | None
    at_problem: LagPoint | None


@dataclass(frozen=True)
class Reproduction:
    """Everything :func:`reproduce` computes.

    Attributes
    ----------
    figures
        Each figure part's problem and locus, in the order of :data:`FIGURES`.
    numbers
        The paper's numbers beside the computed ones.
    stiffness
        Effector against teleoperator stiffness ("half as stiff").
    lag
        The lag behind Figure 9's crossing.
    claims
        The paper's qualitative statements and their verdicts.
    """

    figures: tuple[FigureLocus, ...]
    numbers: tuple[PaperNumber, ...]
    stiffness: StiffnessComparison
    lag: LagFit
    claims: tuple[Claim, ...]
    fig5a_body_reading: tuple[Measure, ...]
    """Figure 5(A) read as the body text says (Kf = 0, varying Kp): the real parts of the
    complex poles at several Kp, which the caption's reading replaces."""
    true_delay: TrueDelay | None = None
    """Section 5 redone with a pure delay instead of the lag."""
    digital: DigitalLimits | None = None
    """The limits at 1, 5 and 20 kHz beside the continuous ones (:mod:`.digital`)."""

    def figure(self, key: str) -> FigureLocus:
        """The figure part ``key`` (``"fig4a"``, …)."""
        for f in self.figures:
            if f.key == key:
                return f
        raise RequestError(f"no figure {key!r} (figures: {', '.join(f.key for f in self.figures)})")

    def claim(self, key: str) -> Claim:
        """The claim ``key``."""
        for c in self.claims:
            if c.key == key:
                return c
        raise RequestError(f"no claim {key!r} (claims: {', '.join(c.key for c in self.claims)})")


@dataclass(frozen=True)
class DelayRow:
    """Section 5 at one T: the paper's lag beside a pure delay of the same T (each way).

    Crossing gains are master.Kp (V/m) at the first loss of stability along master.Kp, with its
    frequency (rad/s) and mode (``"jitter"``, ``"actuator/load"`` or ``"other"``); drags are the
    slew drag b_fs (N·s/m) at the comparison gain; damping ratios those of the jitter and
    actuator/load roots at the comparison gain (negative: unstable).
    """

    T: float
    lag_gain: float | None
    lag_omega: float | None
    lag_mode: str
    delay_gain: float | None
    delay_omega: float | None
    delay_mode: str
    lag_drag: float
    delay_drag: float
    lag_jitter_damping: float | None
    delay_jitter_damping: float | None
    lag_load_damping: float | None
    delay_load_damping: float | None


@dataclass(frozen=True)
class TrueDelay:
    """The paper's section 5 redone with the exact delay ``e^{−sT}`` instead of a lag.

    ``rows`` compare lag and delay at several T; ``gains`` are those of the comparison (V/m);
    ``delay_margin`` is the exact smallest destabilizing delay each way at ``gains`` with no
    channel (s) and ``lk_bound`` the delay the Lyapunov–Krasovskii LMI certifies (s; a lower
    bound, ``None`` if the solve did not certify), with ``lk_status``.
    """

    rows: tuple[DelayRow, ...]
    gains: Mapping[str, float]
    search_top: float
    delay_margin: float | None
    delay_margin_omega: float | None
    lk_bound: float | None
    lk_status: str
