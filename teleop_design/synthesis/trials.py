"""Simulated trials of one design: the operator slewing the master, and the slave striking a wall.

Both run the nominal system in the time domain (:func:`~teleop_design.analysis.simulate.simulate`,
exact delays); :func:`~teleop_design.synthesis.verification.verify` calls them.

*slew*: the operator's hand, a spring–damper (``hand_stiffness`` N/m, ``hand_damping``
N·s/m), pulls the handle along a smooth reference: the speed rises to ``speed`` along a
minimum-jerk (quintic) profile in ``ramp`` seconds, cruises, falls back to rest, then holds.
At constant speed ``v`` the steady response of ``Z(s) = k_fs + b_fs s + m_fs s² + …`` is
``F_h = k_fs x_h + b_fs v`` exactly, so ``(F_h − k_fs x_h) / v_h`` measured in the cruise is
an independent value of the slew drag ``b_fs`` (time domain against Taylor series).

*wall*: the operator pushes the master with a constant force (``forces[0]``, then
``forces[1]``, each reached along a quintic rise) and the slave, free at first, strikes a
unilateral wall ``gap`` metres in front of it (brought in to half the slave's static
travel under ``forces[0]`` where ``forces[1]`` reaches it, so that it presses on the wall
at both levels): force on the slave
``F_e = −(Kw (x_e − x_wall) + Bw v_e)`` only while ``x_e > x_wall`` (a wall pushes, never
pulls). The change of the steady wall force between the two levels over the change of the
operator's force is the static force reflection ratio seen through a wall of stiffness
``Kw`` (springs to ground at the ports, Table 1's ``K5``, take part of the absolute forces,
not of the change).

How long each run lasts follows from the design: the holds last six time constants of the
slowest mode of the linear loop coupled to the hand (free space) or to the wall (contact),
within ``[0.3, 3]`` s (``hold`` overrides it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..analysis.criteria import ContactRange
from ..analysis.poles import spectrum
from ..analysis.simulate import PiecewiseAffineInputs, Simulation, simulate
from ..errors import RequestError
from ..models.channel import Channel
from ..models.system import System, Teleoperator

__all__ = ["CONSISTENCY", "SlewSettings", "WallSettings", "SlewResult", "WallResult",
           "slew_trial", "wall_trial"]

Array = NDArray[np.float64]

CONSISTENCY = 0.05
"""Relative tolerance between a time-domain measurement (drag, force reflection) and the
Taylor-series value it checks. At the default step (2e-5 s) the zero-order hold adds about
``step/2`` of delay, which moves the drag by well under 1 %; the rest is the decay of the
transient within the measuring window."""
_SETTLED = 0.02  # a run is settled when its last window varies by < 2 % of its force scale
_HOLD_LIMITS = (0.3, 3.0)  # s: automatic holds, six time constants clipped to this range
_TIME_CONSTANTS = 6.0
_DEFAULT_KW = 1e5  # N/m: wall stiffness when the problem sets no Ke_max


@dataclass(frozen=True)
class SlewSettings:
    """The operator slewing the master in free space.

    Attributes
    ----------
    speed
        Cruise speed of the hand's reference, m/s.
    ramp
        Time to reach the cruise speed (and to stop), s, along a quintic (minimum-jerk) profile.
    cruise
        Time at constant speed, s (``None``: six time constants of the hand-coupled loop's
        slowest mode, within [0.3, 3] s).
    hold
        Time at rest after the move, s (``None``: as ``cruise``).
    hand_stiffness
        Stiffness of the hand holding the handle, N/m.
    hand_damping
        Damping of the hand, N·s/m.
    step
        Integration step, s (shortened to the shortest channel delay if that is shorter).
    """

    speed: float = 0.2
    ramp: float = 0.1
    cruise: float | None = None
    hold: float | None = None
    hand_stiffness: float = 2000.0
    hand_damping: float = 50.0
    step: float = 2e-5

    def __post_init__(self) -> None:
        _positive(self, ("speed", "ramp", "hand_stiffness", "step"), ("cruise", "hold"))
        _non_negative(self, ("hand_damping",))


@dataclass(frozen=True)
class WallSettings:
    """The slave striking a stiff wall while the operator pushes the master.

    Attributes
    ----------
    gap
        Distance from the slave's rest position to the wall, m. Where the slave's static
        free-space travel under ``forces[1]`` exceeds it but the travel under ``forces[0]``
        is less than twice it, the wall is brought in to half the travel under
        ``forces[0]``, so that the slave presses on it at both force levels (the result's
        ``settings`` hold the gap used); a wall ``forces[1]`` cannot reach stays (the slave
        does not reach it, and the design is not verified).
    stiffness
        Wall stiffness ``Kw``, N/m (``None``: the problem's ``Ke_max``, else 1e5 N/m).
    damping
        Wall damping ``Bw``, N·s/m.
    forces
        The operator's two force levels, N (the second reached at the end of the first hold).
    rise
        Time to reach each force level, s (quintic profile).
    hold
        Time held at each level after contact, s (``None``: six time constants of the contact
        loop's slowest mode, within [0.3, 3] s).
    step
        Integration step, s (shortened to the shortest channel delay if that is shorter).
    """

    gap: float = 0.01
    stiffness: float | None = None
    damping: float = 0.0
    forces: tuple[float, float] = (10.0, 20.0)
    rise: float = 0.05
    hold: float | None = None
    step: float = 2e-5

    def __post_init__(self) -> None:
        _positive(self, ("gap", "rise", "step"), ("stiffness", "hold"))
        _non_negative(self, ("damping",))
        f = self.forces
        if (len(f) != 2 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in f)
                or not 0 < f[0] < f[1]):
            raise RequestError(f"forces must be two increasing positive forces in N, got {f!r}")


def _positive(obj: Any, names: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
    for n in names + optional:
        v = getattr(obj, n)
        if v is None and n in optional:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise RequestError(f"{type(obj).__name__}.{n} must be positive and finite, got {v!r}")


def _non_negative(obj: Any, names: tuple[str, ...]) -> None:
    for n in names:
        v = getattr(obj, n)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
            raise RequestError(f"{type(obj).__name__}.{n} must be non-negative and finite, got {v!r}")


@dataclass(frozen=True)
class SlewResult:
    """The slew in free space (SI units).

    Attributes
    ----------
    simulation
        The run: inputs ``F_h`` (the hand's force) and ``F_e`` (0); outputs ``x_h``, ``x_e``, ….
    reference
        The hand's reference position at each sample, m.
    settings
        The settings used, with ``cruise`` and ``hold`` resolved.
    peak_force
        Largest operator force ``|F_h|``, N.
    cruise_speed
        Mean handle speed over the measuring window (the last 40 % of the cruise), m/s.
    cruise_force
        Mean ``F_h`` there, N.
    free_stiffness
        ``k_fs``, the residual spring of the free-space impedance, N/m.
    spring_force
        ``k_fs`` times the mean handle position there, N (the springs to ground).
    drag_measured
        ``(cruise_force − spring_force) / cruise_speed``, N·s/m.
    drag_predicted
        ``b_fs`` of the free-space impedance series, N·s/m.
    drag_error
        ``|drag_measured / drag_predicted − 1|``.
    peak_tracking_error
        Largest ``|x_h − x_e|``, m.
    cruise_tracking_error
        Mean ``x_h − x_e`` over the measuring window, m.
    final_tracking_error
        ``x_h − x_e`` at the end of the hold, m.
    bounded
        All values finite, and no output grows from the second-last window of the hold to the
        last (neither its deviation from the mean nor its second difference).
    settled
        The operator force varies by less than 2 % of its peak over the last window.
    """

    simulation: Simulation
    reference: Array
    settings: SlewSettings
    peak_force: float
    cruise_speed: float
    cruise_force: float
    free_stiffness: float
    spring_force: float
    drag_measured: float
    drag_predicted: float
    drag_error: float
    peak_tracking_error: float
    cruise_tracking_error: float
    final_tracking_error: float
    bounded: bool
    settled: bool

    @property
    def drag_consistent(self) -> bool:
        """Whether the measured drag agrees with ``b_fs`` within :data:`CONSISTENCY`."""
        return bool(self.drag_error <= CONSISTENCY)


@dataclass(frozen=True)
class WallResult:
    """The slave striking a unilateral wall (SI units).

    Attributes
    ----------
    simulation
        The run: inputs ``F_h`` (operator) and ``F_e`` (the wall's force on the slave, ≤ 0).
    settings
        The settings used, with ``stiffness`` and ``hold`` resolved.
    wall_position
        ``x_wall``, m from the slave's rest position.
    contact
        Whether the slave reached the wall.
    contact_time
        Time of first contact, s (``None`` without contact).
    strike_speed
        Slave speed at first contact, m/s.
    peak_force
        Largest force on the wall, N.
    bounces
        Times contact was lost after the first contact.
    settling_time
        From first contact until the wall force stays within 5 % of its steady value at the
        first force level, s (``None`` if it does not).
    steady_wall_force
        Mean wall force at the end of each hold, N.
    steady_ratio
        ``steady_wall_force[1] / forces[1]``: wall force over operator force (1).
    incremental_ratio
        ``(steady_wall_force[1] − steady_wall_force[0]) / (forces[1] − forces[0])`` (1).
    predicted_ratio
        The static force reflection ratio (rigid environment) of
        :func:`~teleop_design.analysis.criteria.static_contact` (1).
    ratio_error
        ``|incremental_ratio / predicted_ratio − 1|``.
    in_contact_range
        Whether the wall stiffness lies in a stable interval of the contact range.
    bounded
        All values finite, and no output grows from the second-last window of the hold to the
        last (neither its deviation from the mean nor its second difference).
    settled
        The wall force varies by less than 2 % of the final operator force over the last window.
    """

    simulation: Simulation
    settings: WallSettings
    wall_position: float
    contact: bool
    contact_time: float | None
    strike_speed: float | None
    peak_force: float
    bounces: int
    settling_time: float | None
    steady_wall_force: tuple[float, float]
    steady_ratio: float
    incremental_ratio: float
    predicted_ratio: float
    ratio_error: float
    in_contact_range: bool
    bounded: bool
    settled: bool
    pressed: tuple[bool, bool] = (True, True)
    """Whether the slave pressed on the wall throughout the measuring window of each force
    level (the ratio of the changes means nothing otherwise)."""

    @property
    def wall_force(self) -> Array:
        """The force on the wall at each sample, N (``−F_e``)."""
        return -self.simulation.input("F_e")

    @property
    def ratio_consistent(self) -> bool:
        """Whether the incremental ratio agrees with the static one within :data:`CONSISTENCY`."""
        return bool(self.ratio_error <= CONSISTENCY)


def _smoothstep(u: Array) -> Array:
    """The quintic ``10u³ − 15u⁴ + 6u⁵`` on [0, 1] (0 before, 1 after)."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def _smoothstep_integral(u: Array) -> Array:
    """``∫₀ᵘ smoothstep``: ``2.5u⁴ − 3u⁵ + u⁶`` on [0, 1], ``u − 1/2`` after."""
    u = np.asarray(u, float)
    c = np.clip(u, 0.0, 1.0)
    inside = c**4 * (2.5 - 3.0 * c + c**2)
    return np.where(u > 1.0, u - 0.5, inside)


_SURROGATE_PADE = 4  # Padé order standing in for a pure delay when sizing the simulations


def _decay_rate(system: Teleoperator, gains: Mapping[str, float]) -> float:
    """``−Re`` of the rightmost pole, 1/s (≤ 0 for an unstable loop), with each pure-delay
    channel replaced by its Padé approximant (order 4): only used to choose how long the
    simulations run, so a rational surrogate of the slow modes is enough (their ``ω T`` is
    well below 1), and it costs one small eigenvalue problem instead of a delay spectrum."""
    def rational(ch: Channel) -> Channel:
        if ch.model != "delay":
            return replace(ch, extra_delay=0.0)
        return Channel("pade", ch.T + ch.extra_delay, _SURROGATE_PADE)

    surrogate = system.with_channels(to_slave=rational(system.to_slave),
                                     to_master=rational(system.to_master))
    return -float(spectrum(surrogate.closed_loop(gains)).spectral_abscissa)


def _auto_hold(rate: float) -> float:
    """Six time constants of the slowest mode; for an unstable loop, long enough for its
    growth to reach a factor of 100 (both within [0.3, 3] s)."""
    if rate > 0:
        return float(np.clip(_TIME_CONSTANTS / rate, *_HOLD_LIMITS))
    growth = -rate
    return _HOLD_LIMITS[1] if growth == 0 else float(np.clip(math.log(100.0) / growth, *_HOLD_LIMITS))


def _step_for(system: System, gains: Mapping[str, float], step: float) -> float:
    taus = [tau for tau, _ in system.closed_loop(gains).realize().delayed if tau > 0]
    return min(step, min(taus)) if taus else step


def _window_stats(y: Array, k_end: int, width: int) -> tuple[float, float]:
    """Mean over ``[k_end − width, k_end)`` and the largest deviation from it there."""
    last = y[max(k_end - width, 0):k_end]
    m = float(np.mean(last))
    return m, float(np.max(np.abs(last - m)))


def _bounded(sim: Simulation, width: int) -> bool:
    """Whether the run stays finite and no output grows over its last two windows.

    Each output is compared between the last window and the one before, by its largest
    deviation from the last window's mean (the level) and by its largest second difference
    (which weighs a mode at ``ω`` by ``(ω h)²`` and so exposes a growing fast mode under a
    decaying slow transient). A decaying response shrinks in both; a growing one does not.
    """
    if not (np.all(np.isfinite(sim.x)) and np.all(np.isfinite(sim.w)) and np.all(np.isfinite(sim.z))):
        return False
    n = sim.t.size
    if n < 2 * width + 2:
        return True
    last = sim.z[n - width:]
    prev = sim.z[n - 2 * width:n - width]
    scale = np.max(np.abs(sim.z), axis=0)
    floor = 1e-9 * np.where(scale > 0, scale, 1.0)
    mean = last.mean(axis=0)
    level = (np.max(np.abs(last - mean), axis=0), np.max(np.abs(prev - mean), axis=0))
    curve = (np.max(np.abs(np.diff(last, 2, axis=0)), axis=0),
             np.max(np.abs(np.diff(prev, 2, axis=0)), axis=0))
    for now, before in (level, curve):
        if np.any((now > before) & (now > floor)):
            return False
    return True


def slew_trial(
    system: Teleoperator, gains: Mapping[str, float], s: SlewSettings, k_fs: float, b_fs: float
) -> SlewResult:
    hand = system.with_port_load("master", s.hand_stiffness, s.hand_damping)
    auto = _auto_hold(_decay_rate(hand, gains))
    cruise = auto if s.cruise is None else s.cruise
    hold = cruise if s.hold is None else s.hold
    s = replace(s, cruise=cruise, hold=hold)
    step = _step_for(system, gains, s.step)
    duration = 2 * s.ramp + cruise + hold
    K = int(np.ceil(duration / step)) + 1
    t = np.arange(K) * step
    r = s.ramp
    x_ref = s.speed * r * (_smoothstep_integral(t / r) - _smoothstep_integral((t - r - cruise) / r))
    v_ref = s.speed * (_smoothstep(t / r) - _smoothstep((t - r - cruise) / r))
    loop = system.closed_loop(gains)
    names = [o.name for o in loop.outputs]
    ih, iv = names.index("x_h"), names.index("v_h")
    kh, bh = s.hand_stiffness, s.hand_damping
    # F_h = kh (x_ref − x_h) + bh (v_ref − v_h): one affine law, stepped in blocks
    gain = np.zeros((2, len(names)))
    gain[0, ih], gain[0, iv] = -kh, -bh
    ref = np.zeros((K, 2))
    ref[:, 0] = kh * x_ref + bh * v_ref
    hand_force = PiecewiseAffineInputs(ref, (gain,), (np.zeros(2),))
    sim = simulate(loop, hand_force, duration, step=step)
    F = sim.input("F_h")
    xh, vh, xe = sim.output("x_h"), sim.output("v_h"), sim.output("x_e")
    n = sim.t.size
    a = min(int((r + 0.6 * cruise) / step), n - 1)
    b = max(min(int((r + cruise) / step), n), a + 1)
    speed = float(np.mean(vh[a:b]))
    force = float(np.mean(F[a:b]))
    spring = float(k_fs * np.mean(xh[a:b]))
    measured = (force - spring) / speed if speed != 0 else math.nan
    err = abs(measured / b_fs - 1.0) if b_fs != 0 and math.isfinite(measured) else math.inf
    e = xh - xe
    peak = float(np.max(np.abs(F))) if np.all(np.isfinite(F)) else math.inf
    width = max(int(0.25 * hold / step), 2)
    _, dev_last = _window_stats(F, n, width)
    bounded = _bounded(sim, width)
    settled = bool(bounded and dev_last <= _SETTLED * peak)
    return SlewResult(
        sim, x_ref[:n], s, peak, speed, force, float(k_fs), spring, float(measured), float(b_fs),
        float(err), float(np.max(np.abs(e))), float(np.mean(e[a:b])), float(e[-1]),
        bounded, settled,
    )


def _approach_time(s: WallSettings, k_fs: float, b_fs: float, m_fs: float) -> float:
    """A generous estimate of the time the slave takes to reach the wall, s (``inf``: the
    operator's first force cannot push the handle that far against the springs to ground)."""
    f, x = s.forces[0], s.gap
    if k_fs * x >= 0.95 * f:
        return math.inf
    b = max(b_fs, 1e-3)
    viscous = (b / k_fs) * -math.log1p(-k_fs * x / f) if k_fs > 0 else b * x / f
    inertial = math.sqrt(2.0 * max(m_fs, 0.0) * x / f)
    return 1.5 * (viscous + inertial) + s.rise


def _free_travel(system: Teleoperator, gains: Mapping[str, float], force: float) -> float:
    """Static slave displacement ``x_e`` (m) in free space under an operator force ``force``
    (N): the DC solution of the closed loop, delays at ``e^0 = 1``; ``inf`` where the loop
    has no static equilibrium (no spring to ground)."""
    loop = system.closed_loop(gains)
    r = loop.realize()
    names_in = [i.name for i in loop.inputs]
    names_out = [o.name for o in loop.outputs]
    A0 = r.A + sum((M for _, M in r.delayed), np.zeros_like(r.A))
    w = np.zeros(r.B.shape[1])
    w[names_in.index("F_h")] = force
    try:
        x = np.linalg.solve(A0, -r.B @ w)
    except np.linalg.LinAlgError:
        return math.inf
    ie = names_out.index("x_e")
    xe = float(r.C[ie] @ x + r.D[ie] @ w)
    return abs(xe) if math.isfinite(xe) else math.inf


_GAP_SHARE = 0.5  # the wall at most half the slave's free travel under the first force


def wall_trial(
    system: Teleoperator,
    gains: Mapping[str, float],
    s: WallSettings,
    fs: Any,
    ratio: float,
    contact: ContactRange,
) -> WallResult:
    kw = float(s.stiffness)  # type: ignore[arg-type]
    bw = s.damping
    # Both force levels must press on the wall, else the ratio of the changes is taken
    # between free space and contact: where the slave's static travel under the second force
    # reaches the wall, the wall comes in to half its travel under the first force. A wall
    # the second force cannot reach stays where it is (the slave does not reach it: a
    # design the operator cannot push 'gap' metres is rejected).
    travel = _free_travel(system, gains, s.forces[0])
    reach = travel * s.forces[1] / s.forces[0]
    if math.isfinite(travel) and reach > s.gap > _GAP_SHARE * travel:
        s = replace(s, gap=_GAP_SHARE * travel)
    slave = system.device("slave")
    stiff = system.in_contact(slave.parameter("Ke") + kw, slave.parameter("B6") + bw)
    hold = _auto_hold(_decay_rate(stiff, gains)) if s.hold is None else s.hold
    s = replace(s, hold=hold)
    approach = _approach_time(s, fs.stiffness, fs.drag, fs.mass)
    if not math.isfinite(approach):
        approach = 1.0  # the wall is out of reach: show the approach, report no contact
    t2 = approach + hold
    duration = t2 + s.rise + hold
    step = _step_for(system, gains, s.step)
    K = int(np.ceil(duration / step)) + 1
    t = np.arange(K) * step
    f1, f2 = s.forces
    fh = f1 * _smoothstep(t / s.rise) + (f2 - f1) * _smoothstep((t - t2) / s.rise)
    loop = system.closed_loop(gains)
    names = [o.name for o in loop.outputs]
    ie, iv = names.index("x_e"), names.index("v_e")
    x_wall = s.gap

    def touching(z: Array) -> NDArray[np.int_]:
        # the wall pushes (mode 1) where the slave is past it and the push is positive:
        # F_e = −(kw (x_e − x_wall) + bw v_e) then, else 0 (mode 0)
        d = z[:, ie] - x_wall
        return ((d > 0.0) & (kw * d + bw * z[:, iv] > 0.0)).astype(int)

    wall_gain = np.zeros((2, len(names)))
    wall_gain[1, ie], wall_gain[1, iv] = -kw, -bw
    push = PiecewiseAffineInputs(np.c_[fh, np.zeros(K)], (np.zeros((2, len(names))), wall_gain),
                                 (np.zeros(2), np.array([0.0, kw * x_wall])), touching)
    sim = simulate(loop, push, duration, step=step)
    Fw = -sim.input("F_e")
    n = sim.t.size
    touching = Fw > 0
    if np.any(touching):
        k0 = int(np.argmax(touching))
        contact_time: float | None = float(sim.t[k0])
        strike = float(sim.output("v_e")[k0])
        bounces = int(np.sum(touching[k0:-1] & ~touching[k0 + 1:]))
    else:
        k0, contact_time, strike, bounces = n, None, None, 0
    width = max(int(0.25 * hold / step), 2)
    k_t2 = min(int(t2 / step), n)
    w1, _ = _window_stats(Fw, k_t2, width)
    w2, dev_last = _window_stats(Fw, n, width)
    pressed = (bool(np.all(Fw[max(k_t2 - width, 0):k_t2] > 0)),
               bool(np.all(Fw[max(n - width, 0):n] > 0)))
    settling = None
    if contact_time is not None and w1 > 0:
        off = np.abs(Fw[k0:k_t2] - w1) > 0.05 * w1
        if off.size and not off[-1]:
            settling = float((np.flatnonzero(off)[-1] + 1 if np.any(off) else 0) * step)
    incr = (w2 - w1) / (f2 - f1)
    err = abs(incr / ratio - 1.0) if ratio and math.isfinite(incr) else math.inf
    in_range = any(lo <= kw < hi for lo, hi in contact.stable_intervals)
    peak = float(np.max(Fw)) if np.all(np.isfinite(Fw)) else math.inf
    bounded = _bounded(sim, width)
    settled = bool(bounded and dev_last <= _SETTLED * f2)
    return WallResult(
        sim, s, x_wall, contact_time is not None, contact_time, strike, peak, bounces, settling,
        (float(w1), float(w2)), float(w2 / f2), float(incr), float(ratio), float(err),
        bool(in_range), bounded, settled, pressed,
    )


