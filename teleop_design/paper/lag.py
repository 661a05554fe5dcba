"""Section 5: which lag reproduces Figure 9's crossing, and the same section with a true delay."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import brentq

from ..analysis.crossings import crossings, stability_limits
from ..analysis.path import path_along
from ..errors import RequestError
from ..models.channel import Channel
from ..models.system import Teleoperator
from ..problem_file import Problem
from .locus import _first_unstable, _in_band, _locus_request, _teleoperator, band_crossing
from .results import (
    ACTUATOR_LOAD_BAND,
    JITTER_BAND,
    PAPER_LAG_GAIN,
    PAPER_LAG_OMEGA,
    CArray,
    DelayRow,
    LagFit,
    LagPoint,
    TrueDelay,
)

__all__ = ["fit_lag", "true_delay"]

def _with_lag(system: Teleoperator, T: float) -> Teleoperator:
    return system.with_channels(Channel("lag", T) if T > 0 else Channel())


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
    from ..analysis.criteria import free_space_impedance
    from ..analysis.delay import characteristic_roots, delay_limits, delay_margin
    from ..analysis.lmi import loop_delay_bound

    base = _teleoperator(problem)
    gains = dict(problem.gains)
    at = {**gains, "master.Kp": compare_kp}
    rows = []
    for T in Ts:
        lagged = _with_lag(base, T)
        delayed = base.with_channels(Channel("delay", T))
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
    bare = base.with_channels(Channel())
    dm = delay_margin(bare, at)
    probe = base.with_channels(Channel("delay", 1e-3))
    lk = loop_delay_bound(probe.closed_loop(at))
    certified = lk.status.name == "CERTIFIED"
    return TrueDelay(
        tuple(rows), at, search_top, dm.margin, dm.omega,
        float(lk.tau) if certified else None, lk.status.name,
    )
