"""The paper's numbers and claims, computed.

Biggers, Jacobsen & Davis, *Linear Analysis of a Force Reflective Teleoperator*
(``../shared/paper/``). Each figure part is a problem file (``problems/fig4a.toml`` …
``fig9b.toml``); this module takes those problems already parsed
(:func:`teleop_design.problem_file.load_problem`) and returns frozen results: the root locus of
each figure part, the paper's numbers beside the computed ones, the stiffness comparison
behind "half as stiff", the lag behind Figure 9's crossing, and a verdict on each qualitative
statement. It reads and writes no files; :mod:`teleop_design.report` turns the results into
figures and Markdown.

Modes are told apart by their natural frequency ``|s|``, never by the index of a pole:
the actuator/load interaction lies in :data:`ACTUATOR_LOAD_BAND` (30–600 rad/s), the
actuator/structure "jitter" in :data:`JITTER_BAND` (600–2000 rad/s). A branch of a locus is
assigned to a band by its pole at the start of the locus and then followed along the branch.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from ._threads import with_single_blas_thread
from .analysis.criteria import static_contact
from .analysis.crossings import Crossing, crossings, stability_limits
from .analysis.locus import RootLocus, root_locus
from .analysis.path import Path, path_along
from .analysis.poles import damping
from .errors import RequestError
from .models.channel import Channel
from .models.system import Effector, Teleoperator
from .params import Params
from .problem_file import Problem

__all__ = [
    "ACTUATOR_LOAD_BAND", "JITTER_BAND", "FIGURES", "Verdict", "Measure", "Claim",
    "PaperNumber", "FigureLocus", "StiffnessComparison", "LagPoint", "LagFit", "Reproduction",
    "figure_locus", "compare_stiffness",
    "band_crossing", "fit_lag", "triads", "triad_separation", "reproduce",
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


# --------------------------------------------------------------------------- building blocks


def _teleoperator(problem: Problem) -> Teleoperator:
    if not isinstance(problem.system, Teleoperator):
        raise RequestError(f"{problem.source}: needs a teleoperator problem")
    return problem.system


def _effector(problem: Problem) -> Effector:
    if not isinstance(problem.system, Effector):
        raise RequestError(f"{problem.source}: needs an effector problem")
    return problem.system


def _locus_request(problem: Problem) -> tuple[str, float, float]:
    if problem.locus is None:
        raise RequestError(f"{problem.source}: the problem has no [locus] table (what to vary)")
    return problem.locus.vary, problem.locus.low, problem.locus.high


def figure_locus(problem: Problem) -> RootLocus:
    """The root locus a figure's problem file asks for (its ``[locus]`` table).

    Raises
    ------
    RequestError
        The problem has no ``[locus]`` table, or the request is invalid.
    """
    vary, low, high = _locus_request(problem)
    return root_locus(path_along(problem.system, problem.gains, vary), low, high)


def _in_band(s: CArray, band: tuple[float, float]) -> NDArray[np.bool_]:
    mag = np.abs(s)
    return (s.imag > 1e-9 * mag) & (mag >= band[0]) & (mag < band[1])


def _band_poles(poles: CArray, band: tuple[float, float]) -> CArray:
    """The complex poles (upper half-plane) whose natural frequency lies in ``band``."""
    poles = np.asarray(poles)
    return poles[_in_band(poles, band)]


def _band_branches(locus: RootLocus, band: tuple[float, float]) -> list[int]:
    """Branches of ``locus`` whose starting pole is complex (upper half) and in ``band``."""
    return [int(j) for j in np.flatnonzero(_in_band(np.asarray(locus.start), band))]


def band_crossing(cs: Sequence[Crossing], band: tuple[float, float],
                  direction: str = "unstable") -> Crossing | None:
    """The first crossing in ``cs`` (by gain) in ``direction`` with ω in ``band`` (rad/s)."""
    hits = [c for c in cs if c.direction == direction and band[0] <= c.omega < band[1]]
    return min(hits, key=lambda c: c.gain) if hits else None


def _first_unstable(cs: Sequence[Crossing]) -> Crossing | None:
    hits = [c for c in cs if c.direction == "unstable"]
    return min(hits, key=lambda c: c.gain) if hits else None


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


def _with_lag(system: Teleoperator, T: float) -> Teleoperator:
    ch = Channel("lag", T) if T > 0 else Channel()
    return dataclasses.replace(system, to_slave=ch, to_master=ch)


def _lag_point(problem: Problem, T: float) -> LagPoint | None:
    vary, low, high = _locus_request(problem)
    lagged = _with_lag(_teleoperator(problem), T)
    cs = crossings(path_along(lagged, problem.gains, vary), low, high)
    c = band_crossing(cs, ACTUATOR_LOAD_BAND)
    if c is None:
        return None
    j = band_crossing(cs, JITTER_BAND)
    first = _first_unstable(cs)
    return LagPoint(float(T), float(c.gain), float(c.omega),
                    math.nan if j is None else float(j.gain), first is c)


def fit_lag(problem: Problem, *, gain: float = PAPER_LAG_GAIN, omega: float = PAPER_LAG_OMEGA,
            omega_tolerance: float = 0.5, T_low: float = 1e-4, T_high: float = 1.0,
            n_scan: int = 121) -> LagFit:
    """Find the lag ``T`` (same each way) that puts the actuator/load crossing at ``gain``.

    For each ``T`` the exact crossings along the problem's path (Figure 9(A): master.Kp with
    slave.Kp = 10000 V/m) are computed and the first one to instability with ω in
    :data:`ACTUATOR_LOAD_BAND` is taken. A logarithmic scan of ``T`` over ``[T_low, T_high]``
    brackets every sign change of ``gain(T) − gain`` and of ``ω(T) − omega``, and Brent's
    method solves each to full precision. Roots closer together than the scan's spacing
    (a factor ``(T_high/T_low)^(1/(n_scan−1))``) would be missed.

    Parameters
    ----------
    problem
        A teleoperator problem with a ``[locus]`` table; its channels are replaced by lags.
    gain, omega
        The targets, V/m and rad/s.
    omega_tolerance
        How far (rad/s) the frequency may be from ``omega`` for the gain solution to count as
        reproducing both numbers.
    T_low, T_high, n_scan
        The scan, s.

    Raises
    ------
    RequestError
        The problem is not a teleoperator, or the scan is invalid.
    """
    if not isinstance(problem.system, Teleoperator):
        raise RequestError(f"{problem.source}: Figure 9's lag needs a teleoperator problem")
    if not (0 < T_low < T_high) or n_scan < 3:
        raise RequestError(f"invalid lag scan: T from {T_low} to {T_high} s in {n_scan} points")
    Ts = np.geomspace(T_low, T_high, n_scan)
    pts = [_lag_point(problem, T) for T in Ts]

    def solve(field: str, target: float) -> list[LagPoint]:
        vals = [math.nan if p is None else getattr(p, field) - target for p in pts]
        out: list[LagPoint] = []
        for a, b, fa, fb in zip(Ts[:-1], Ts[1:], vals[:-1], vals[1:]):
            if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:
                continue

            def f(T: float) -> float:
                p = _lag_point(problem, T)
                return math.nan if p is None else getattr(p, field) - target

            try:
                T = brentq(f, a, b, xtol=1e-16, rtol=4 * np.finfo(float).eps)
            except ValueError:
                continue
            p = _lag_point(problem, T)
            # a jump of the crossing between a and b would fake a root: keep true roots only
            if p is not None and abs(getattr(p, field) - target) <= 1e-7 * abs(target):
                out.append(p)
        return out

    by_gain = solve("gain", gain)
    by_omega = solve("omega", omega)
    good = [p for p in by_gain if abs(p.omega - omega) <= omega_tolerance]
    reproduced = min(good, key=lambda p: abs(p.omega - omega)) if good else None
    T_file = problem.system.to_slave.T if problem.system.to_slave.model == "lag" else 0.0
    at_problem = _lag_point(problem, T_file) if T_file > 0 else None
    return LagFit(
        gain, omega, omega_tolerance, tuple(float(T) for T in Ts),
        tuple(math.nan if p is None else p.gain for p in pts),
        tuple(math.nan if p is None else p.omega for p in pts),
        tuple(by_gain), tuple(by_omega), reproduced, at_problem,
    )


# --------------------------------------------------------------------------- triads


def triad_separation(locus: RootLocus) -> NDArray[np.float64]:
    """For each zero of the locus, how far the nearest pole gets from it along the locus.

    ``sep(z) = max_k min_j |p_j(k) − z| / |z|`` over the computed values ``k``: zero where a
    pole sits on ``z`` at every value (a fixed pole cancelled by the zero). Empty where the
    locus has no zeros.
    """
    if locus.zeros is None or locus.zeros.size == 0:
        return np.zeros(0)
    z = np.asarray(locus.zeros)
    d = np.min(np.abs(locus.poles[:, :, None] - z[None, None, :]), axis=1)  # (K, zeros)
    return np.max(d, axis=0) / np.maximum(np.abs(z), 1.0)


def triads(locus: RootLocus, rel: float = _COINCIDE) -> tuple[complex, ...]:
    """Zeros of the locus on which a pole sits at every computed value (pole-zero-pole triads).

    A triad is a pole that does not move, a zero on it, and the pole that does (paper,
    section 4.1). A zero counts when its :func:`triad_separation` is at most ``rel``.
    """
    if locus.zeros is None:
        return ()
    sep = triad_separation(locus)
    return tuple(complex(z) for z, d in zip(np.asarray(locus.zeros), sep) if d <= rel)


def _closest_zero(points: CArray, zeros: CArray | None) -> float:
    """Largest (over ``points``) relative distance to the nearest zero."""
    if zeros is None or zeros.size == 0 or points.size == 0:
        return math.inf
    return float(max(np.min(np.abs(zeros - p)) / abs(p) for p in points))


def _effector_poles(params: Params, order: int, kf: float) -> CArray:
    """Poles of one effector with Kp = 0 and force gain ``kf``: "the poles of the effector"."""
    return path_along(Effector(params, order), {"Kf": kf}, "Kp").poles(0.0)


# --------------------------------------------------------------------------- claims


def _softening(key: str, section: str, fl: FigureLocus, statement: str, *,
               damping_claimed: bool, jitter_claimed: bool, free_handle: bool = False) -> Claim:
    """Softening along a force-gain locus.

    The actuator/load branch (started in the band) must shrink in ``|s|`` monotonically up to
    the first crossing (or the end of the locus). Where the paper also says the poles become
    less damped, both readings are checked: the decay rate ``−Re s`` and the damping ratio.
    Where it says the actuator/structure poles go unstable, their crossing must be the first.
    With ``free_handle`` the branch must end (within 1 %) on the poles of the master's bare
    load, ``(M5 + M6) s² + (B5 + B6) s + (K5 + Ke) = 0``: the actuator "disconnected".
    """
    L = fl.locus
    lim = _first_unstable(L.limits.crossings)
    end = L.gains.size if lim is None else int(np.searchsorted(L.gains, lim.gain, "right"))
    at = "the stability limit" if lim is not None else "the end of the locus"
    al = _band_branches(L, ACTUATOR_LOAD_BAND)
    measures: list[Measure] = []
    mono = decay_falls = zeta_falls = bool(al)
    for j in al:
        br = L.poles[:end, j]
        mag = np.abs(br)
        mono &= bool(np.all(np.diff(mag) <= 1e-9 * mag[:-1]))
        decay = -br.real
        decay_falls &= bool(decay[-1] < decay[0])
        z = damping(br)
        zeta_falls &= bool(z[-1] < z[0])
        measures += [
            Measure("actuator/load |s| at the start", float(mag[0]), "rad/s"),
            Measure(f"actuator/load |s| at {at}", float(mag[-1]), "rad/s"),
            Measure("actuator/load decay rate −Re s at the start", float(decay[0]), "1/s"),
            Measure(f"actuator/load decay rate −Re s at {at}", float(decay[-1]), "1/s"),
            Measure("actuator/load damping ratio at the start", float(z[0]), "1"),
            Measure(f"actuator/load damping ratio at {at}", float(z[-1]), "1"),
            Measure(f"actuator/load |s| at the largest {L.vary} computed "
                    f"({L.gains[-1]:.3g} {L.unit})", float(abs(L.poles[-1, j])), "rad/s"),
        ]
    notes = ["the actuator/load poles' magnitude falls monotonically"
             if mono else "the actuator/load poles' magnitude does not fall monotonically"]
    ok = mono
    if damping_claimed:
        notes.append(
            ("their decay rate −Re s falls" if decay_falls else "their decay rate does not fall")
            + (" and so does their damping ratio" if zeta_falls else
               ", but their damping ratio rises (less damped in decay rate only)")
        )
    jc = band_crossing(L.limits.crossings, JITTER_BAND)
    if jc is not None:
        measures += [Measure(f"jitter crossing {L.vary}", jc.gain, L.unit),
                     Measure("jitter crossing ω", jc.omega, "rad/s")]
    if jitter_claimed:
        first = jc is not None and lim is jc
        ok &= first
        notes.append("the actuator/structure poles are the first to cross" if first
                     else "the actuator/structure poles do not cross first")
    if free_handle:
        sysm = fl.problem.system
        p = sysm.master if isinstance(sysm, Teleoperator) else sysm.params
        bare = np.roots([p.M5 + p.M6, p.B5 + p.B6, p.K5 + p.Ke])
        last = L.poles[-1, al] if al else np.zeros(0, complex)
        d = _closest_zero(last, bare)
        ok &= d <= 0.01
        measures.append(Measure("relative distance of the branch end to the bare-load poles "
                                f"({bare[0].real:.4g} ± {abs(bare[0].imag):.4g}j rad/s)", d, "1"))
        notes.append("the branch ends on the poles of the master's bare load" if d <= 0.01
                     else "the branch does not end on the bare load's poles")
    if not ok:
        verdict = Verdict.FAILS
    elif damping_claimed and not (decay_falls and zeta_falls):
        verdict = Verdict.PARTLY if decay_falls or zeta_falls else Verdict.FAILS
    else:
        verdict = Verdict.HOLDS
    return Claim(
        key, section, statement, verdict,
        f"Along the locus of {fl.key}, the branch that starts in the actuator/load band "
        f"({ACTUATOR_LOAD_BAND[0]:g}–{ACTUATOR_LOAD_BAND[1]:g} rad/s) is followed up to the first "
        "crossing (or the end); crossings are classified by frequency band.",
        tuple(measures), "; ".join(notes) + ".",
    )


def _load_poles_to_zeros(fl: FigureLocus) -> Claim:
    L = fl.locus
    zs = _band_poles(L.zeros if L.zeros is not None else np.zeros(0, complex), ACTUATOR_LOAD_BAND)
    end = L.poles[-1]
    dist = [float(np.min(np.abs(end - z)) / abs(z)) for z in zs]
    no_cross = band_crossing(L.limits.crossings, ACTUATOR_LOAD_BAND) is None and band_crossing(
        L.limits.crossings, ACTUATOR_LOAD_BAND, "stable") is None
    ok = bool(zs.size) and no_cross and max(dist) < 0.01
    ms = [Measure("actuator/load zero, imaginary part", float(z.imag), "rad/s") for z in zs]
    ms += [Measure("actuator/load zero, real part", float(z.real), "rad/s") for z in zs]
    ms += [Measure("relative distance of the nearest pole at the last value", d, "1") for d in dist]
    ms += [Measure("last value computed", float(L.gains[-1]), L.unit)]
    return Claim(
        "load_poles_approach_zeros", "3.1, Figure 4(A)",
        "As Kp rises the actuator/load poles become less damped and grow, but do not cross the "
        "imaginary axis: they approach the open-loop zeros set by the structure's damping.",
        Verdict.HOLDS if ok else Verdict.FAILS,
        "No crossing of the Figure 4(A) locus lies in the actuator/load band; the distance from "
        "each complex zero in that band to the nearest pole at the locus' last value.",
        tuple(ms),
    )


def _reduced_zeros(fl: FigureLocus) -> Claim:
    L = fl.locus
    sysm = _teleoperator(fl.problem)
    slave = _effector_poles(sysm.slave, sysm.slave_order, fl.problem.gains.get("slave.Kf", 0.0))
    slave_js = _band_poles(slave, JITTER_BAND)
    zs = _band_poles(L.zeros if L.zeros is not None else np.zeros(0, complex), JITTER_BAND)
    on_slave = _closest_zero(slave_js, zs)
    ms = [Measure("slave effector's actuator/structure pole (Kp = 0), |s|",
                  float(abs(slave_js[0])) if slave_js.size else math.nan, "rad/s"),
          Measure("relative distance of that pole to the nearest zero", on_slave, "1")]
    ok = bool(zs.size) and on_slave <= _COINCIDE
    for z in zs:
        j = int(np.argmin(np.abs(L.poles[-1] - z)))
        d = float(abs(L.poles[-1, j] - z) / abs(z))
        from_load = abs(L.start[j]) < ACTUATOR_LOAD_BAND[1]
        ok &= d <= 0.01 and from_load
        ms += [Measure("start of the branch ending at that zero, |s|", float(abs(L.start[j])),
                       "rad/s"),
               Measure(f"its relative distance to the zero at {L.vary} = {L.gains[-1]:.3g} "
                       f"{L.unit}", d, "1")]
    return Claim(
        "reduced_load_poles_to_slave_zeros", "4.2, Figure 8(A)",
        "In the reduced model the master's actuator/load poles approach open-loop zeros due to "
        "the slave's actuator/structure interaction, not the master's own structural zeros "
        "(which this model no longer has).",
        Verdict.HOLDS if ok else Verdict.FAILS,
        "The complex zeros of the Figure 8(A) loop in the jitter band against the poles of the "
        "slave's third-order effector at Kp = 0; the branch that ends at each zero and where it "
        "starts.",
        tuple(ms),
    )


def _jitter_limits(figs: Mapping[str, FigureLocus]) -> Claim:
    ms = []
    ok = True
    for key in ("fig4a", "fig7a", "fig8a"):
        L = figs[key].locus
        first = _first_unstable(L.limits.crossings)
        inband = first is not None and JITTER_BAND[0] <= first.omega < JITTER_BAND[1]
        ok &= inband
        if first is not None:
            ms += [Measure(f"{key}: first crossing {L.vary}", first.gain, L.unit),
                   Measure(f"{key}: first crossing ω", first.omega, "rad/s")]
    return Claim(
        "jitter_limits", "4.1 and 4.2",
        "The same mode, the actuator/structure interaction (high-frequency jitter), is the first "
        "to cross for the effector, the teleoperator and the reduced teleoperator.",
        Verdict.HOLDS if ok else Verdict.FAILS,
        f"The first crossing to instability of Figures 4(A), 7(A) and 8(A), classified by "
        f"frequency: jitter band {JITTER_BAND[0]:g}–{JITTER_BAND[1]:g} rad/s.",
        tuple(ms),
    )


def _sum_rule(fig7a: Problem, effector_limit: float,
              slave_gains: Sequence[float] = (0.0, 5000.0, 10000.0, 20000.0, 30000.0)) -> Claim:
    ms = []
    worst = 0.0
    for ks in slave_gains:
        p = path_along(fig7a.system, {**fig7a.gains, "slave.Kp": ks}, "master.Kp")
        c = _first_unstable(crossings(p, 0.0, np.inf))
        if c is None:
            worst = math.inf
            continue
        total = c.gain + ks
        worst = max(worst, abs(total - effector_limit) / effector_limit)
        ms.append(Measure(f"master.Kp limit + slave.Kp, slave.Kp = {ks:g} V/m", total, "V/m"))
    ms.append(Measure("largest relative difference from the effector limit", worst, "1"))
    return Claim(
        "sum_rule", "4.1",
        "The position gains add: at the teleoperator's limit Kp,master + Kp,slave equals the "
        "effector's limit.",
        Verdict.HOLDS if worst <= 1e-9 else Verdict.FAILS,
        "The exact master.Kp limit of the Figure 7(A) teleoperator at several slave.Kp, plus "
        "slave.Kp, against the Figure 4(A) limit (relative tolerance 1e-9).",
        tuple(ms),
        "Exact for identical sides without a channel: the difference of the two sides' states "
        "obeys one effector's equations with Kp = Kp,master + Kp,slave, and their sum the open "
        "loop's.",
    )


def _triad_claims(figs: Mapping[str, FigureLocus]) -> tuple[Claim, ...]:
    out = []
    f7 = figs["fig7a"]
    tel = _teleoperator(f7.problem)
    eff = _effector_poles(tel.master, tel.master_order, f7.problem.gains.get("master.Kf", 0.0))
    t7 = triads(f7.locus)
    sep7 = triad_separation(f7.locus)
    on_zero = _closest_zero(eff, f7.locus.zeros)
    cancelled = _closest_zero(eff, np.asarray(t7)) if t7 else math.inf
    ok = len(t7) == eff.size and cancelled <= _COINCIDE
    out.append(Claim(
        "triads_tenth_order", "4.1, Figure 7(A)",
        "For each pole of the fifth-order effector there is a pole-zero-pole triad in the "
        "tenth-order teleoperator: a zero on the effector's pole, a pole that stays there and "
        "one that migrates.",
        Verdict.HOLDS if ok else Verdict.FAILS,
        "Zeros of the master.Kp loop of Figure 7(A) on which a pole sits at every computed gain "
        f"(relative distance ≤ {_COINCIDE:g}), against the poles of one effector (Kp = 0).",
        (Measure("effector poles", float(eff.size), "count"),
         Measure("triads", float(len(t7)), "count"),
         Measure("largest distance of an effector pole to a zero (relative)", on_zero, "1"),
         Measure("largest separation of a triad's fixed pole from its zero along the locus "
                 "(relative)", float(np.max(sep7[sep7 <= _COINCIDE])) if t7 else math.inf, "1")),
    ))
    for key, section, why in (
        ("fig9a", "5, Figure 9(A)", "the lag"),
        ("fig8a", "4.2, Figure 8(A)", "the unequal reduced models"),
    ):
        fl = figs[key]
        tr = triads(fl.locus)
        sep = triad_separation(fl.locus)
        out.append(Claim(
            f"triads_absent_{key}", section,
            f"The pole-zero-pole triads are no longer present with {why}.",
            Verdict.HOLDS if not tr else Verdict.FAILS,
            f"Triads of the {key} locus as above; for each zero, the largest relative distance "
            "from it to the nearest pole along the locus, and the smallest such distance over the "
            "zeros (0 for a triad).",
            (Measure("triads", float(len(tr)), "count"),
             Measure("zeros", float(sep.size), "count"),
             Measure("closest approach to a triad (smallest separation over the zeros)",
                     float(np.min(sep)) if sep.size else math.inf, "1"),
             Measure("natural frequency of that zero",
                     float(abs(np.asarray(fl.locus.zeros)[np.argmin(sep)])) if sep.size
                     else math.nan, "rad/s")),
        ))
    return tuple(out)


def _lag_claims(fig9a: FigureLocus) -> tuple[Claim, ...]:
    prob = fig9a.problem
    tel = _teleoperator(prob)
    vary, _, _ = _locus_request(prob)
    with_lag = path_along(tel, prob.gains, vary)
    without = path_along(_with_lag(tel, 0.0), prob.gains, vary)
    jit_shift = 0.0
    al_shift = 0.0
    more_damped = True
    higher = True
    rows = []
    for g in LAG_COMPARISON_GAINS:
        a, b = without.poles(g), with_lag.poles(g)
        ja, jb = _band_poles(a, JITTER_BAND), _band_poles(b, JITTER_BAND)
        if ja.size and jb.size:
            jit_shift = max(jit_shift, max(float(np.min(np.abs(jb - s)) / abs(s)) for s in ja))
        la, lb = _band_poles(a, ACTUATOR_LOAD_BAND), _band_poles(b, ACTUATOR_LOAD_BAND)
        if la.size and lb.size:
            al_shift = max(al_shift, max(float(np.min(np.abs(lb - s)) / abs(s)) for s in la))
            za, zb = damping(la), damping(lb)
            k = int(np.argmax(zb))
            more_damped &= bool(zb[k] > np.max(za))
            higher &= bool(abs(lb[k]) > np.max(np.abs(la)))
            rows.append((g, float(np.max(za)), float(zb[k]), float(np.max(np.abs(la))),
                         float(abs(lb[k])), float(np.min(zb))))
    T = tel.to_slave.T
    ms_d = []
    for g, za, zb, wa, wb, zmin in rows:
        ms_d += [Measure(f"master.Kp = {g:g} V/m: damping ratio without lag", za, "1"),
                 Measure(f"master.Kp = {g:g} V/m: damping ratio with lag (most damped)", zb, "1"),
                 Measure(f"master.Kp = {g:g} V/m: |s| without lag", wa, "rad/s"),
                 Measure(f"master.Kp = {g:g} V/m: |s| with lag (most damped pair)", wb, "rad/s"),
                 Measure(f"master.Kp = {g:g} V/m: least damping ratio with lag", zmin, "1")]
    gains_txt = f"master.Kp = {LAG_COMPARISON_GAINS[0]:g}…{LAG_COMPARISON_GAINS[-1]:g} V/m"
    damped = Claim(
        "lag_damps_load_poles", "5, Figure 9(A)",
        "The lag shifts some actuator/load poles to the left: more damped, with a higher natural "
        "frequency, at equal gains.",
        Verdict.HOLDS if more_damped and higher else (
            Verdict.PARTLY if more_damped else Verdict.FAILS),
        f"Poles of the Figure 9(A) path (T = {T * 1e3:.4g} ms) and of the same teleoperator without "
        f"lag at {gains_txt}: the most damped actuator/load pair with lag against the "
        "actuator/load pair without.",
        tuple(ms_d),
        ("The most damped actuator/load pair with lag is better damped than without at every "
         "gain compared" if more_damped else "The lag does not raise the damping at every gain")
        + ("; its natural frequency is higher." if higher else
           "; but its natural frequency is lower, not higher.")
        + (f" Another actuator/load pair loses damping with the lag (least damping ratio "
           f"{rows[-1][5]:.3g} against {rows[-1][1]:.3g} without, at master.Kp = "
           f"{rows[-1][0]:g} V/m): the pair that crosses at the Figure 9 gain."
           if rows and rows[-1][5] < rows[-1][1] else ""),
    )
    jitter = Claim(
        "lag_leaves_jitter", "5, Figure 9(A)",
        "The actuator/structure (jitter) poles remain relatively unchanged by the lag.",
        Verdict.HOLDS if jit_shift <= _JITTER_SHIFT_MAX and jit_shift < al_shift else Verdict.FAILS,
        f"At {gains_txt}, each pole without lag is matched to the nearest with lag in the same "
        f"band; the largest move relative to |s|. Threshold for \"almost unchanged\": "
        f"{_JITTER_SHIFT_MAX:.0%} and less than the actuator/load poles move.",
        (Measure("largest relative move of a jitter pole", jit_shift, "1"),
         Measure("largest relative move of an actuator/load pole", al_shift, "1")),
    )
    return damped, jitter


def _force_gain_offsets_lag(fig9b: FigureLocus) -> Claim:
    L = fig9b.locus
    iv = L.limits.stable_intervals
    starts_unstable = not iv or iv[0][0] > L.limits.low
    ok = starts_unstable and bool(iv)
    ms = [Measure(f"stable {L.vary} interval {k + 1}: from", a, L.unit) for k, (a, _) in
          enumerate(iv)]
    ms += [Measure(f"stable {L.vary} interval {k + 1}: to", b, L.unit) for k, (_, b) in
           enumerate(iv)]
    cs = band_crossing(L.limits.crossings, ACTUATOR_LOAD_BAND, "stable")
    if cs is not None:
        ms.append(Measure("actuator/load poles return to the left half-plane at ω", cs.omega,
                          "rad/s"))
    return Claim(
        "force_gain_offsets_lag", "6 (conclusions), Figure 9(B)",
        "The degradation the delay causes can be minimized by increasing the force gain.",
        Verdict.HOLDS if ok else Verdict.FAILS,
        f"Stability along the Figure 9(B) locus ({L.vary}, lag as in Figure 9(A), both position "
        "gains as in the file): unstable without force feedback, and the stable intervals of "
        f"{L.vary}.",
        tuple(ms),
        "With the lag the teleoperator is unstable at these position gains without force "
        "feedback (the actuator/load poles have crossed); the master's force gain brings them "
        "back, until the actuator/structure poles cross." if ok else "",
    )


def _fig5a_body(params: Params, kps: Sequence[float] = (1e3, 1e4, 1e5, 1e6)) -> tuple[Measure, ...]:
    p = path_along(Effector(params, 2), {"Kf": 0.0}, "Kp")
    out = []
    for k in kps:
        s = p.poles(k)
        s = s[s.imag > 0]
        if s.size:
            out.append(Measure(f"Re s of the complex pair at Kp = {k:g} V/m", float(s[0].real),
                               "rad/s"))
    return tuple(out)


# --------------------------------------------------------------------------- everything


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
    )


# --------------------------------------------------------------------------- a true delay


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


def _mode(omega: float | None) -> str:
    if omega is None:
        return "none"
    if JITTER_BAND[0] <= omega <= JITTER_BAND[1]:
        return "jitter"
    if ACTUATOR_LOAD_BAND[0] <= omega <= ACTUATOR_LOAD_BAND[1]:
        return "actuator/load"
    return "other"


def _band_damping(roots: CArray, band: tuple[float, float]) -> float | None:
    r = roots[_in_band(roots, band) & (roots.imag > 0)]
    if r.size == 0:
        return None
    return float(np.min(-r.real / np.abs(r)))


def true_delay(
    problem: Problem,
    Ts: Sequence[float] = (1e-4, 2.5e-4, 5e-4, 1e-3, 2e-3, 5e-3),
    *,
    compare_kp: float = 5000.0,
    search_top: float = 4e4,
) -> TrueDelay:
    """Section 5 with a true delay: lag against pure delay at each T, both directions.

    Parameters
    ----------
    problem
        Figure 9(A)'s problem (its gains, with master.Kp varied; its channel is replaced).
    Ts
        The times compared, s.
    compare_kp
        master.Kp (V/m) at which drag and damping are compared (slave.Kp from the problem).
    search_top
        The crossings along master.Kp are searched over (0, search_top] V/m.
    """
    from .analysis.criteria import free_space_impedance
    from .analysis.delay import characteristic_roots, delay_limits, delay_margin
    from .analysis.lmi import loop_delay_bound

    base = _teleoperator(problem)
    gains = dict(problem.gains)
    at = {**gains, "master.Kp": compare_kp}
    rows = []
    for T in Ts:
        lagged = _with_lag(base, T)
        delayed = dataclasses.replace(
            base, to_slave=Channel("delay", T), to_master=Channel("delay", T)
        )
        lim_lag = stability_limits(path_along(lagged, gains, "master.Kp"), 0.0, search_top)
        lim_del = delay_limits(delayed.closed_loop(gains), "master.Kp", 1.0, search_top)
        cl, cd = _first_unstable(lim_lag.crossings), _first_unstable(lim_del.crossings)
        r_lag = lagged.closed_loop(at).realize()
        r_del = delayed.closed_loop(at).realize()
        roots_lag = characteristic_roots(r_lag.A, r_lag.delayed).roots
        roots_del = characteristic_roots(r_del.A, r_del.delayed, count=r_del.A.shape[0]).roots
        rows.append(DelayRow(
            T,
            None if cl is None else cl.gain, None if cl is None else cl.omega,
            _mode(None if cl is None else cl.omega),
            None if cd is None else cd.gain, None if cd is None else cd.omega,
            _mode(None if cd is None else cd.omega),
            float(free_space_impedance(lagged, at).drag),
            float(free_space_impedance(delayed, at).drag),
            _band_damping(roots_lag, JITTER_BAND), _band_damping(roots_del, JITTER_BAND),
            _band_damping(roots_lag, ACTUATOR_LOAD_BAND), _band_damping(roots_del, ACTUATOR_LOAD_BAND),
        ))
    bare = dataclasses.replace(base, to_slave=Channel(), to_master=Channel())
    dm = delay_margin(bare, at)
    probe = dataclasses.replace(
        base, to_slave=Channel("delay", 1e-3), to_master=Channel("delay", 1e-3)
    )
    lk = loop_delay_bound(probe.closed_loop(at))
    certified = lk.status.name == "CERTIFIED"
    return TrueDelay(
        tuple(rows), at, search_top, dm.margin, dm.omega,
        float(lk.tau) if certified else None, lk.status.name,
    )
