"""Exact delays: characteristic roots, delay margins and crossings along a gain.

Every result of ``teleop_design.analysis.delay`` is checked against a closed form or against
an independent route:

- closed forms of scalar delay equations (the Lambert-W roots; Hayes' stability region of
  ``dx/dt = −b x − a x(t − τ)``), derived in the comments;
- the delay margin of a loop as its phase margin over its crossover frequency, from
  python-control's ``control.margin`` and from the closed form of ``K/(s(s+1))``;
- Padé models of rising order (``Channel("pade", T, order=n)``, a rational model whose
  poles come from ``numpy.linalg.eigvals``, no code of ``delay.py``) converging to the exact
  roots, and bracketing the exact crossings and margins;
- bisection on the spectral abscissa (the collocation + Newton route) against the
  unit-circle eigenvalue problem and the frequency sweep, which are different algorithms.

Units: s (delays), rad/s (frequencies, roots), V/m (Kp).
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import lambertw

from teleop_design.analysis.delay import (
    characteristic_roots,
    delay_crossings,
    delay_limits,
    delay_locus,
    delay_margin,
    delay_spectrum,
    gain_crossings,
    matrix_delay_margin,
)
from teleop_design.analysis.poles import spectrum
from teleop_design.errors import RequestError
from teleop_design.models import Channel, Effector, Teleoperator
from teleop_design.params import preset

REL = 1e-8  # the promise on the roots, relative
GAINS = {"master.Kp": 1e4, "slave.Kp": 1e4}  # V/m, the paper's Figure 7(A)/9(A) setting
SOFT = {"master.Kp": 5e3, "slave.Kp": 5e3}  # V/m, stable with a few ms of delay


def _tele(model: str, T: float, order: int = 3, **kw) -> Teleoperator:
    p = preset("paper")
    return Teleoperator(p, p, to_slave=Channel(model, T, order), to_master=Channel(model, T, order), **kw)


def _pade_abscissa(system: Teleoperator, gains: dict, order: int = 10) -> float:
    """Spectral abscissa of the Padé model of every exact delay of ``system`` (numpy eig)."""
    def pade(ch: Channel) -> Channel:
        d = ch.delay
        if d == 0:
            return ch
        if ch.model in ("none", "delay"):
            return Channel("pade", d, order)
        raise AssertionError("only none/delay channels here")

    s = system.with_channels(to_slave=pade(system.to_slave), to_master=pade(system.to_master))
    A = s.closed_loop(gains).realize().A
    return float(np.max(np.linalg.eigvals(A).real))


# ------------------------------------------------------------------ scalar closed forms


@pytest.mark.parametrize("a, T", [(1.0, 1.0), (1.5, 1.0), (0.2, 1.0), (3.0, 0.2), (800.0, 1e-3)])
def test_scalar_roots_are_lambert_w_branches(a: float, T: float) -> None:
    # dx/dt = −a x(t − T): s = −a e^(−sT), so (sT) e^(sT) = −aT and sT = W_k(−aT), one root
    # per branch k of the Lambert W function (Corless et al., Adv. Comput. Math. 5, 1996;
    # Asl and Ulsoy, J. Dyn. Syst. Meas. Control 125, 2003).
    r = characteristic_roots(np.zeros((1, 1)), [(T, -a * np.eye(1))], count=9)
    exact = np.array([lambertw(-a * T, k) / T for k in range(-8, 9)])
    assert r.converged and r.n_nodes >= 10
    assert r.roots.size >= 9
    for s in r.roots:
        assert np.min(np.abs(exact - s)) <= REL * abs(s)
    # the rightmost root is the principal branch (k = 0, and k = −1 its conjugate for aT > 1/e)
    assert abs(r.spectral_abscissa - lambertw(-a * T, 0).real / T) <= REL * abs(r.roots[0])
    assert np.all(r.residuals <= 1e-13)
    # stable exactly when aT < π/2 (Hayes, J. London Math. Soc. 25, 1950)
    assert (r.spectral_abscissa < 0) == (a * T < math.pi / 2)


@pytest.mark.parametrize("method", ["kronecker", "sweep"])
@pytest.mark.parametrize("a", [1.0, 37.0, 1000.0])
def test_scalar_delay_margin_is_pi_over_2a(a: float, method: str) -> None:
    # s = jω in jω = −a e^(−jωτ): |ω| = a and e^(−jaτ) = −j, so τ* = π/(2a), ω = a.
    m = matrix_delay_margin(np.zeros((1, 1)), [(0.0, -a * np.eye(1))], method=method)
    assert m.method == method
    assert m.margin == pytest.approx(math.pi / (2 * a), rel=1e-12)
    assert m.total_delay == pytest.approx(math.pi / (2 * a), rel=1e-12)
    assert m.omega == pytest.approx(a, rel=1e-12)
    (c,) = delay_crossings(np.zeros((1, 1)), -a * np.eye(1))
    assert c.omega == pytest.approx(a, rel=1e-12)
    assert c.tau == pytest.approx(math.pi / (2 * a), rel=1e-12)
    assert c.period == pytest.approx(2 * math.pi / a, rel=1e-12)
    assert c.direction == "unstable"


@pytest.mark.parametrize("a, b", [(2.0, 1.0), (2.0, -1.0), (5.0, 0.0), (1.0, -0.5)])
def test_hayes_margin(a: float, b: float) -> None:
    # dx/dt = −b x − a x(t − τ) with a > |b|: at s = jω, jω + b = −a e^(−jωτ), so
    # ω² = a² − b², cos ωτ = −b/a, sin ωτ = ω/a: τ* = arccos(−b/a)/√(a² − b²)
    # (Hayes 1950; Stépán, Retarded Dynamical Systems, 1989). With b < 0 the system is
    # unstable already at τ = 0 when a < −b; here a > |b| so it is stable at τ = 0.
    w = math.sqrt(a * a - b * b)
    tau = math.acos(-b / a) / w
    for method in ("kronecker", "sweep"):
        m = matrix_delay_margin(-b * np.eye(1), [(0.0, -a * np.eye(1))], method=method)
        assert m.margin == pytest.approx(tau, rel=1e-12)
        assert m.omega == pytest.approx(w, rel=1e-12)


def test_delay_independent_stability_and_unstable_start() -> None:
    # b ≥ a > 0: |jω + b| > a for every ω, so no root reaches the axis: stable for every τ.
    m = matrix_delay_margin(-2.0 * np.eye(1), [(0.0, -1.0 * np.eye(1))])
    assert m.margin is None and m.omega is None and m.total_delay is None
    assert delay_crossings(-2.0 * np.eye(1), -1.0 * np.eye(1)) == ()
    # unstable without extra delay: x' = 0.5 x(t) − 0.2 x(t − τ) has a real root > 0 at τ = 0
    m = matrix_delay_margin(0.5 * np.eye(1), [(0.0, -0.2 * np.eye(1))])
    assert m.margin == 0.0 and m.method == "spectrum"
    # and with a present delay: x' = −a x(t − T) with aT = 2 > π/2 is already unstable
    m = matrix_delay_margin(np.zeros((1, 1)), [(2.0, -1.0 * np.eye(1))])
    assert m.margin == 0.0


def test_present_delay_is_counted() -> None:
    # x' = −a x(t − T − Δ): the margin is τ* − T with τ* = π/(2a).
    a, T = 10.0, 0.05
    for method in ("kronecker", "sweep"):
        m = matrix_delay_margin(np.zeros((1, 1)), [(T, -a * np.eye(1))], method=method)
        assert m.margin == pytest.approx(math.pi / (2 * a) - T, rel=1e-11)
        assert m.total_delay == pytest.approx(math.pi / (2 * a), rel=1e-12)


# ------------------------------------------------------------------ phase margin / crossover


@pytest.mark.parametrize("K", [0.5, 2.0, 30.0])
def test_delay_margin_is_phase_margin_over_crossover(K: float) -> None:
    # L(s) = K/(s(s+1)) in unity negative feedback with the delay in the loop:
    # x1' = x2, x2' = −x2 + K u, u = −x1(t − τ). The loop keeps its gain and loses ωτ of
    # phase, so it first reaches −180° at the crossover ωc when ωc τ = PM: τ* = PM/ωc.
    # Closed form: ωc² √(1 + ωc²) = K, i.e. ωc² = (√(1 + 4K²) − 1)/2, PM = π/2 − atan ωc.
    A = np.array([[0.0, 1.0], [0.0, -1.0]])
    A_d = np.array([[0.0, 0.0], [-K, 0.0]])
    _, pm_deg, _, wc = control.margin(control.tf([K], [1.0, 1.0, 0.0]))
    wc_closed = math.sqrt((math.sqrt(1 + 4 * K * K) - 1) / 2)
    pm_closed = math.pi / 2 - math.atan(wc_closed)
    assert wc == pytest.approx(wc_closed, rel=1e-9)  # python-control agrees with the closed form
    for method in ("kronecker", "sweep"):
        m = matrix_delay_margin(A, [(0.0, A_d)], method=method)
        assert m.omega == pytest.approx(wc, rel=1e-9)
        assert m.margin == pytest.approx(math.radians(pm_deg) / wc, rel=1e-9)
        assert m.margin == pytest.approx(pm_closed / wc_closed, rel=1e-12)


# ------------------------------------------------------------------ the teleoperator


@pytest.mark.parametrize("T", [1e-3, 3e-3])
def test_pade_models_converge_to_exact_roots(T: float) -> None:
    # The [n/n] Padé approximant of e^(−x) has error ~ (n!)²/((2n)!(2n+1)!) |x|^(2n+1), so
    # the roots of the Padé model converge to the exact ones as n rises, down to the rounding
    # floor of the larger rational model (about 1e-10 relative here).
    exact = delay_spectrum(_tele("delay", T).closed_loop(SOFT), count=6)
    assert exact.converged and np.all(exact.residuals <= 1e-13)
    errs, sa_errs = [], []
    for n in range(1, 9):
        poles = spectrum(_tele("pade", T, n).closed_loop(SOFT)).poles
        errs.append(max(np.min(np.abs(poles - s)) / abs(s) for s in exact.roots))
        sa_errs.append(abs(np.max(poles.real) - exact.spectral_abscissa))
    last = 6 if T > 2e-3 else 4  # where the Padé error reaches the rounding floor
    assert all(e2 < 0.5 * e1 for e1, e2 in zip(errs[:last], errs[1:last]))
    assert errs[0] > 1e-5 and min(errs) < 1e-9
    assert errs[-1] < 1e-9
    assert sa_errs[-1] < 1e-9 * max(abs(exact.spectral_abscissa), 1.0) * 100


def test_delay_spectrum_without_delay_is_the_spectrum() -> None:
    loop = _tele("delay", 0.0).closed_loop(GAINS)
    assert not loop.has_delay
    r = delay_spectrum(loop)
    want = spectrum(_tele("none", 0.0).closed_loop(GAINS)).poles
    assert r.n_nodes == 0 and r.roots.size == want.size
    for s in r.roots:
        assert np.min(np.abs(want - s)) <= 1e-12 * abs(s)


@pytest.mark.parametrize("directions", ["both", "to_slave"])  # to_master: the round-trip test
def test_delay_margin_against_bisection_and_pade(directions: str) -> None:
    system = _tele("none", 0.0)
    m = delay_margin(system, SOFT, directions=directions)
    assert m.margin is not None and m.margin > 0 and m.method == "kronecker"

    def with_extra(d: float) -> Teleoperator:
        from dataclasses import replace

        ch = {"both": ("to_slave", "to_master")}.get(directions, (directions,))
        return replace(system, **{c: Channel("none", 0.0, extra_delay=d) for c in ch})

    def sa(d: float) -> float:
        return delay_spectrum(with_extra(d).closed_loop(SOFT), count=1).spectral_abscissa

    # bisection on the sign of the spectral abscissa (collocation + Newton, another route)
    lo, hi = 0.0, 2 * m.margin
    assert sa(lo) < 0 < sa(hi)
    while hi - lo > 1e-9 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sa(mid) < 0 else (lo, mid)
    assert m.margin == pytest.approx(0.5 * (lo + hi), rel=1e-8)
    # a Padé model of order 10 of the extra delay brackets it too (numpy eig only)
    assert _pade_abscissa(with_extra(m.margin * (1 - 1e-5)), SOFT) < 0
    assert _pade_abscissa(with_extra(m.margin * (1 + 1e-5)), SOFT) > 0
    # the roots at the margin sit on the axis at ±jω
    r = delay_spectrum(with_extra(m.margin).closed_loop(SOFT), count=2)
    assert abs(r.roots[0].real) <= 1e-8 * abs(r.roots[0])
    assert abs(abs(r.roots[0].imag) - m.omega) <= 1e-8 * m.omega


def test_round_trip_structure() -> None:
    # Master and slave meet only through the channels, so with block-diagonal local loops
    # det M(s) = det M_m det(M_s − B_s M_m⁻¹ B_m e^(−s(T_ms + T_sm))): it depends on the
    # round-trip delay alone. The margin each way alone is then twice the margin with both,
    # and a present delay T each way leaves margin + T the same.
    none = _tele("none", 0.0)
    both = delay_margin(none, GAINS, directions="both")
    one = delay_margin(none, GAINS, directions="to_slave")
    other = delay_margin(none, GAINS, directions="to_master")
    assert one.margin == pytest.approx(2 * both.margin, rel=1e-10)
    assert other.margin == pytest.approx(one.margin, rel=1e-10)
    assert one.omega == pytest.approx(both.omega, rel=1e-10)
    T = 1e-4
    delayed = delay_margin(_tele("delay", T), GAINS, directions="both")
    assert delayed.method == "kronecker"
    assert delayed.margin == pytest.approx(both.margin - T, rel=1e-9)
    assert delayed.total_delay == pytest.approx(both.margin, rel=1e-10)
    # one direction with the other still delayed: two distinct delays, the frequency sweep
    alone = delay_margin(_tele("delay", T), GAINS, directions="to_master")
    assert alone.method == "sweep"
    assert alone.margin == pytest.approx(one.margin - 2 * T, rel=1e-9)
    # different delays each way, both extended
    p = preset("paper")
    mixed = Teleoperator(p, p, to_slave=Channel("delay", 2 * T), to_master=Channel("delay", T))
    mm = delay_margin(mixed, GAINS, directions="both")
    assert mm.method == "sweep"
    assert mm.margin == pytest.approx((one.margin - 3 * T) / 2, rel=1e-9)
    assert mm.total_delay == pytest.approx(2 * T + mm.margin, rel=1e-12)


def test_margin_shifts_the_terms_of_the_chosen_channel() -> None:
    # Built independently: the term each channel contributes, from a loop in which only that
    # channel is delayed, and the undelayed part as the delay-free loop minus both terms.
    # The margin of "to_slave" alone with both channels at T is then that of
    # dx/dt = A x + M_m x(t − T) + M_s x(t − T − Δ). The matrices agree to round-off (the
    # same products summed in other groupings), and the crossing is a simple root refined by
    # Newton's method, so the margins agree to 1e-9 relative.
    T = 1e-4
    p = preset("paper")
    only = {name: Teleoperator(p, p, **{name: Channel("delay", T)})
            for name in ("to_slave", "to_master")}
    M = {name: t.closed_loop(GAINS).realize().delayed[0].matrix for name, t in only.items()}
    A = _tele("none", 0.0).closed_loop(GAINS).realize().A - M["to_slave"] - M["to_master"]
    for name, other in (("to_slave", "to_master"), ("to_master", "to_slave")):
        want = matrix_delay_margin(A, [(T, M[name])], [(T, M[other])])
        got = delay_margin(_tele("delay", T), GAINS, directions=name)
        assert got.margin == pytest.approx(want.margin, rel=1e-9)
        assert got.omega == pytest.approx(want.omega, rel=1e-9)
    # both: every term shifted, as one
    want = matrix_delay_margin(A, [(T, M["to_slave"] + M["to_master"])])
    assert delay_margin(_tele("delay", T), GAINS).margin == pytest.approx(want.margin, rel=1e-9)
    # a closed loop does not know its delay-free channels: the Teleoperator is needed
    with pytest.raises(RequestError) as e:
        delay_margin(_tele("delay", T).closed_loop(GAINS))
    assert e.value.key == "system"


def test_kronecker_and_sweep_agree_on_the_teleoperator() -> None:
    systems = (_tele("none", 0.0), _tele("lag", 2e-4), _tele("delay", 1e-4), _tele("pade", 2e-4, 4))
    for system in systems:
        a = delay_margin(system, SOFT, method="kronecker")
        b = delay_margin(system, SOFT, method="sweep")
        assert a.method == "kronecker" and b.method == "sweep"
        assert a.margin == pytest.approx(b.margin, rel=1e-10)
        assert a.omega == pytest.approx(b.omega, rel=1e-10)
    # 18 states (two Padé channels of order 4): 'auto' takes the sweep
    assert delay_margin(systems[-1], SOFT).method == "sweep"


def test_no_coupling_no_margin() -> None:
    # With every gain zero the sides do not see each other: no delay can destabilize.
    m = delay_margin(_tele("none", 0.0), {})
    assert m.margin is None and m.method == "spectrum"


def test_delay_margin_requests() -> None:
    with pytest.raises(RequestError, match="effector has no channel"):
        delay_margin(Effector(preset("paper")), {"Kp": 1e4})
    with pytest.raises(RequestError, match="directions"):
        delay_margin(_tele("none", 0.0), GAINS, directions="sideways")  # type: ignore[arg-type]
    with pytest.raises(RequestError, match="kronecker"):
        delay_margin(_tele("delay", 1e-4), GAINS, directions="to_slave", method="kronecker")
    with pytest.raises(RequestError, match="method"):
        matrix_delay_margin(np.zeros((1, 1)), [(0.0, np.eye(1))], method="guess")  # type: ignore[arg-type]
    with pytest.raises(RequestError, match="delay must be finite"):
        characteristic_roots(np.zeros((1, 1)), [(-1.0, np.eye(1))])
    with pytest.raises(RequestError, match="shape"):
        characteristic_roots(np.zeros((2, 2)), [(1.0, np.eye(1))])
    with pytest.raises(RequestError, match="count"):
        characteristic_roots(np.zeros((1, 1)), [(1.0, np.eye(1))], count=0)
    # already unstable (the lag of 1 ms each way at Kp = 1e4 V/m per side): margin 0
    m = delay_margin(_tele("lag", 1e-3), GAINS)
    assert m.margin == 0.0 and m.method == "spectrum"


# ------------------------------------------------------------------ along a gain


def test_delay_limits_without_delay_is_the_paper() -> None:
    # Paper, section 4.1: Kf = 0, Kp,slave = 10000 V/m, the actuator/structure poles cross at
    # Kp,master = 22806 V/m (no delay).
    lim = delay_limits(_tele("delay", 0.0).closed_loop(GAINS), "master.Kp", 0.0, 1e5)
    assert len(lim.crossings) == 1
    assert lim.crossings[0].gain == pytest.approx(22806, abs=0.5)
    assert lim.stable_intervals == ((0.0, lim.crossings[0].gain),)


@pytest.mark.parametrize(
    "orders, T, vary",
    [((5, 5), 1e-4, "master.Kp"), ((5, 5), 1e-3, "master.Kp"), ((5, 5), 1e-3, "slave.Kd"),
     ((3, 5), 1e-3, "master.Kp"), ((2, 5), 1e-3, "master.Kp")],
)
def test_delay_crossings_bracketed_by_pade(orders: tuple[int, int], T: float, vary: str) -> None:
    p = preset("paper")
    system = Teleoperator(p, p, *orders, Channel("delay", T), Channel("delay", T))
    loop = system.closed_loop(GAINS)
    high = 1e5 if vary.endswith("Kp") else 30.0
    lim = delay_limits(loop, vary, 0.0, high)
    assert lim.crossings
    pade = Teleoperator(p, p, *orders, Channel("pade", T, 10), Channel("pade", T, 10))
    for c in lim.crossings:
        assert c.method == "delay" and 0 <= c.gain <= high
        lo, hi = (c.gain * (1 - 1e-6), c.gain * (1 + 1e-6))
        before = spectrum(pade.closed_loop({**GAINS, vary: lo})).poles
        after = spectrum(pade.closed_loop({**GAINS, vary: hi})).poles
        b = before[np.argmin(np.abs(before - 1j * c.omega))]
        a = after[np.argmin(np.abs(after - 1j * c.omega))]
        assert abs(b.imag - c.omega) <= 1e-5 * c.omega
        # the pair crosses in the reported direction between the two values
        if c.direction == "unstable":
            assert b.real < 0 < a.real
        else:
            assert a.real < 0 < b.real
    # each interval's stability agrees with the Padé model at its midpoint
    bounds = sorted({0.0, high, *(c.gain for c in lim.crossings)})
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        mid = 0.5 * (lo + hi)
        stable = np.max(spectrum(pade.closed_loop({**GAINS, vary: mid})).poles.real) < 0
        inside = any(a <= mid <= b for a, b in lim.stable_intervals)
        assert stable == inside


def test_delay_limits_requests() -> None:
    loop = _tele("delay", 1e-3).closed_loop(GAINS)
    with pytest.raises(RequestError, match="finite"):
        delay_limits(loop, "master.Kp", 0.0, math.inf)
    with pytest.raises(RequestError, match="unknown gain"):
        delay_limits(loop, "master.Kq", 0.0, 1.0)
    p = preset("paper")
    reduced = Teleoperator(p, p, 2, 3, Channel("delay", 1e-3), Channel("delay", 1e-3))
    with pytest.raises(RequestError, match="algebraic part"):
        delay_limits(reduced.closed_loop(GAINS), "master.Kf", 0.0, 1.0)


def test_gain_crossings_alone_are_delay_limits_crossings() -> None:
    # gain_crossings leaves out only the intervals' midpoint roots: the same crossings (bit
    # for bit: the same computation), each bracketed by a Padé model of the delay (order 10
    # at 1 ms: its poles near the axis agree to 1e-5 relative, as the test above), and the
    # same refusals
    T = 1e-3
    loop = _tele("delay", T).closed_loop(GAINS)
    found = gain_crossings(loop, "master.Kp", 0.0, 1e5)
    assert found and found == delay_limits(loop, "master.Kp", 0.0, 1e5).crossings
    pade = _tele("pade", T, 10)
    for c in found:
        def near(k: float, c=c) -> complex:
            poles = spectrum(pade.closed_loop({**GAINS, "master.Kp": k})).poles
            return poles[np.argmin(np.abs(poles - 1j * c.omega))]

        b, a = near(c.gain * (1 - 1e-6)), near(c.gain * (1 + 1e-6))
        assert abs(b.imag - c.omega) <= 1e-5 * c.omega
        assert (b.real < 0 < a.real) if c.direction == "unstable" else (a.real < 0 < b.real)
    with pytest.raises(RequestError, match="finite"):
        gain_crossings(loop, "master.Kp", 0.0, math.inf)
    with pytest.raises(RequestError, match="unknown gain"):
        gain_crossings(loop, "master.Kq", 0.0, 1.0)


def test_tied_gains_cross_like_pade() -> None:
    # Kp tied on both sides (a rank-two gain): each crossing is bracketed by a Padé model.
    T = 5e-4
    lim = delay_limits(_tele("delay", T).closed_loop({}), ("master.Kp", "slave.Kp"), 0.0, 3e4)
    assert lim.vary == "master.Kp = slave.Kp"  # tied, not a sum and lim.crossings
    pade = _tele("pade", T, 10)
    for c in lim.crossings:
        def near(k: float, c=c) -> complex:
            poles = spectrum(pade.closed_loop({"master.Kp": k, "slave.Kp": k})).poles
            return poles[np.argmin(np.abs(poles - 1j * c.omega))]

        b, a = near(c.gain * (1 - 1e-6)), near(c.gain * (1 + 1e-6))
        assert abs(b.imag - c.omega) <= 1e-5 * c.omega
        assert (b.real < 0 < a.real) if c.direction == "unstable" else (a.real < 0 < b.real)


def test_delay_locus() -> None:
    loop = _tele("delay", 1e-3).closed_loop(GAINS)
    loc = delay_locus(loop, "master.Kp", 0.0, 1e4, points=12, count=4)
    assert loc.unit == "V/m" and loc.vary == "master.Kp"
    assert loc.roots.shape == (loc.gains.size, 4)
    assert np.all(np.diff(loc.gains) > 0)
    for c in loc.limits.crossings:
        i = int(np.argmin(np.abs(loc.gains - c.gain)))
        assert loc.gains[i] == c.gain
        row = loc.roots[i]
        assert np.min(np.abs(row - 1j * c.omega)) <= 1e-7 * c.omega
    # the rightmost branch is the spectral abscissa along the gain
    sa = [delay_spectrum(loop, {**GAINS, "master.Kp": k}, count=1).spectral_abscissa
          for k in loc.gains[::4]]
    assert np.allclose(np.max(loc.roots[::4].real, axis=1), sa, rtol=1e-9, atol=1e-9)


# ------------------------------------------------------------------ invariants


@settings(max_examples=25, deadline=None)
@given(
    a=st.floats(0.1, 100.0),
    b=st.floats(0.05, 0.9),
    sign=st.sampled_from([-1.0, 1.0]),
    c=st.floats(-5.0, 5.0),
    scale=st.floats(-3.0, 3.0),
)
def test_margin_methods_agree_and_scaling_is_invariant(
    a: float, b: float, sign: float, c: float, scale: float
) -> None:
    # A damped oscillator with delayed position feedback; a diagonal change of units
    # (x1 in 10^scale units) leaves the characteristic equation, roots and margin unchanged.
    A = np.array([[0.0, 1.0], [-a, -2 * 0.3 * math.sqrt(a)]])
    A_d = np.array([[0.0, 0.0], [sign * b * a, c * math.sqrt(a) * 0.1]])
    D = np.diag([10.0**scale, 1.0])
    Di = np.linalg.inv(D)
    k = matrix_delay_margin(A, [(0.0, A_d)], method="kronecker")
    s = matrix_delay_margin(Di @ A @ D, [(0.0, Di @ A_d @ D)], method="sweep")
    if k.margin is None or s.margin is None:
        assert k.margin is None and s.margin is None
    else:
        assert k.margin == pytest.approx(s.margin, rel=1e-9)
    r1 = characteristic_roots(A, [(0.1, A_d)], count=3)
    r2 = characteristic_roots(Di @ A @ D, [(0.1, Di @ A_d @ D)], count=3)
    assert r1.roots.size == r2.roots.size
    for z in r1.roots[:2]:
        assert np.min(np.abs(r2.roots - z)) <= 1e-9 * max(abs(z), 1.0)


def _winding_count(A: np.ndarray, delayed, alpha: float, R: float, n: int = 10000) -> int:
    """Zeros of det M(s) in the box alpha < Re s < R, |Im s| < R, by the argument principle:
    the winding number of det M along the box's boundary (phase steps checked below 1 rad)."""
    t = np.linspace(0.0, 1.0, n, endpoint=False)
    edges = [  # counter-clockwise
        alpha + (R - alpha) * t - 1j * R,  # along the bottom
        R + 1j * R * (2 * t - 1),  # up the right side
        R - (R - alpha) * t + 1j * R,  # back along the top
        alpha + 1j * R * (1 - 2 * t),  # down the left side
    ]
    s = np.concatenate(edges + [edges[0][:1]])
    eye = np.eye(A.shape[0])
    M = s[:, None, None] * eye - A
    for tau, Ad in delayed:
        M = M - np.exp(-s * tau)[:, None, None] * Ad
    sign, _ = np.linalg.slogdet(M)
    steps = np.angle(sign[1:] / sign[:-1])
    assert np.max(np.abs(steps)) < 1.0, "contour too coarse for the argument principle"
    return int(round(np.sum(steps) / (2 * np.pi)))


@pytest.mark.parametrize("T, gains", [(5e-3, GAINS), (1e-2, GAINS)])
def test_no_root_is_missed(T: float, gains: dict) -> None:
    # Completeness of the node rule, checked by the argument principle (no collocation):
    # the roots right of a line Re s = α between two returned roots are exactly the returned
    # ones. Every root right of α lies in |s| ≤ ρ(|A| + |A_d| e^(−αT)) (Perron root), so the box
    # of that half-width encloses them all.
    loop = _tele("delay", T).closed_loop(gains)
    r = loop.realize()
    roots = delay_spectrum(loop, count=12)
    assert roots.converged
    re = np.unique(np.round(roots.roots.real, 9))[::-1]
    alpha = 0.5 * (re[-1] + re[-2])  # between the two leftmost distinct real parts returned
    S = np.abs(r.A) + sum(np.abs(M) * math.exp(-alpha * t) for t, M in r.delayed)
    R = 1.05 * float(np.max(np.abs(np.linalg.eigvals(S))))
    inside = int(np.sum(roots.roots.real > alpha))
    assert _winding_count(r.A, r.delayed, alpha, R) == inside


# --------------------------------------------------------------------------- limits (issue 7)


def _delay_tele(T: float, **kw) -> Teleoperator:
    ch = Channel("delay", T)
    return Teleoperator(to_slave=ch, to_master=ch, **kw)


def test_count_is_validated():
    """count=10**6 used to Newton-refine every eigenvalue of the largest collocation for
    minutes; it is at most 10 roots per state."""
    loop = _delay_tele(0.002).closed_loop({"master.Kp": 2000.0, "slave.Kp": 2000.0})
    n = loop.n_dynamic
    for bad in (10**6, 10 * n + 1, 0, -1, 2.5, True, "3"):
        with pytest.raises(RequestError) as e:
            delay_spectrum(loop, count=bad)
        assert e.value.key == "count"
    assert delay_spectrum(loop, count=2 * n).roots.size >= 2 * n


def test_unknown_or_non_finite_gains_are_refused():
    """delay_spectrum(loop, {"bogus": 1.0}) used to compute with every gain zero."""
    loop = _delay_tele(0.002).closed_loop({"master.Kp": 2000.0})
    with pytest.raises(RequestError) as e:
        delay_spectrum(loop, {"bogus": 1.0})
    assert e.value.key == "bogus"
    with pytest.raises(RequestError, match="did you mean 'master.Kp'") as e:
        delay_spectrum(loop, {"master.kp": 1.0})
    with pytest.raises(RequestError) as e:
        delay_spectrum(loop, {"slave.Kp": math.nan})
    assert e.value.key == "slave.Kp"


def test_stated_limit_of_the_collocation_on_a_closed_form():
    """dx/dt = −a x(t − τ): R(0) = a bounds the roots right of the axis, and the stated limit
    is R(0)·τ ≤ RT_LIMIT = 2e4 (the completeness contour's length). At aτ = 100 and 200
    (inside; the old full node rule refused 200) the rightmost roots are the Lambert-W closed
    form s = W_0(−aτ)/τ (Newton-refined to a backward error below 1e-10, so 1e-8 relative is
    safe for this well-separated simple root); at aτ = 3e4 (outside) a strict call refuses
    with the delay named."""
    a = 1.0
    for tau in (100.0, 200.0):
        r = characteristic_roots(np.array([[0.0]]), [(tau, np.array([[-a]]))], count=2, strict=True)
        w = complex(lambertw(-a * tau, 0)) / tau
        assert r.converged and r.check == "count"
        assert r.roots[0] == pytest.approx(complex(w.real, abs(w.imag)), rel=1e-8)
    with pytest.raises(RequestError, match="stated limit of 2e") as e:
        characteristic_roots(np.array([[0.0]]), [(3e4, np.array([[-a]]))], strict=True)
    assert e.value.key == "channel.T"


@pytest.mark.parametrize("T", [10.0, 1e6, 1e300])
def test_long_exact_delays_stop_at_the_stated_limit(T):
    """An exact delay of 10 s (and 1e6, 1e300 s: OverflowError before) on the paper's
    teleoperator: its rates reach R ≈ 5165 rad/s, so the limit R·τ ≤ 2e4 is about 3.87 s;
    every analysis of the delay system refuses at once, naming the delay.
    Beyond the channel range (1e4 s, ranges.py) the channel itself refuses; past it
    (beyond_ranges), the analyses still do."""
    from teleop_design.errors import ModelError
    from teleop_design.ranges import CHANNEL_RANGES, beyond_ranges

    if T not in CHANNEL_RANGES["T"]:
        with pytest.raises(ModelError) as e:
            _delay_tele(T)
        assert e.value.key == "channel.T"
    with beyond_ranges():
        t = _delay_tele(T)
        g = {"master.Kp": 2000.0, "slave.Kp": 2000.0}
        with pytest.raises(RequestError, match="at most 3.87 s") as e:
            delay_spectrum(t.closed_loop(g))
        assert e.value.key == "channel.T"
        with pytest.raises(RequestError) as e:
            delay_margin(t, g)
        assert e.value.key == "channel.T"
        with pytest.raises(RequestError) as e:
            delay_limits(t.closed_loop(g), "master.Kp", 0.0, 4000.0)
        assert e.value.key == "channel.T"


def test_gains_that_raise_the_rates_are_refused():
    """slave Kp = 1e12 V/m (rates near 4e5 rad/s) or master Kf = −1e4 V/N with a 2 ms delay
    used to run for minutes. 1e12 V/m is outside the gain range (ranges.py): refused naming
    the gain. At the range's end, 1e10 V/m (with the master's Kp zero), and with master
    Kf = −1e4 V/N, the delayed signal drives nothing that feeds back through the other
    channel: the delay does not enter det M, and the roots are the eigenvalues of the
    undelayed matrix, found at once (they took 68 s at 800 nodes before a refusal). With the
    master's Kp at 2000 V/m the loop closes through the delay, R·τ ≈ 180 is inside the stated
    limit, but the rightmost roots need more nodes than allowed: refused naming the delay."""
    t = _delay_tele(0.002)
    with pytest.raises(RequestError) as e:
        delay_spectrum(t.closed_loop({"slave.Kp": 1e12}))
    assert e.value.key == "slave.Kp"
    for g in ({"slave.Kp": 1e10}, {"master.Kp": 2000.0, "master.Kf": -1e4}):
        r = delay_spectrum(t.closed_loop(g))
        A = t.closed_loop(g).realize().A
        want = np.linalg.eigvals(A)
        assert r.check == "no delay" and r.converged and r.n_nodes == 0
        # independent: numpy's eigenvalues of the undelayed matrix, and a Padé-10 model of
        # the channel (its own poles are stable, near −order/T), whose spectral abscissa is
        # the loop's unstable root: 1e-8 relative covers LAPACK's backward error at rates
        # near 1e5 rad/s (condition ~1e2)
        assert r.spectral_abscissa == pytest.approx(float(np.max(want.real)), rel=1e-8)
        assert _pade_abscissa(t, g) == pytest.approx(r.spectral_abscissa, rel=1e-8)
        for z in r.roots:
            assert np.min(np.abs(want - z)) <= 1e-8 * max(abs(z), 1.0)
    g = {"master.Kp": 2000.0, "slave.Kp": 1e10}
    with pytest.raises(RequestError) as e:  # its rightmost roots need far more nodes
        delay_spectrum(t.closed_loop(g), count=1, max_nodes=40)
    assert e.value.key == "channel.T"


# --------------------------------------------------------------------------- issue 11


def _lambert(a: complex, b: float, tau: float, ks=range(-6, 7)) -> np.ndarray:
    """Roots of s = a + b e^(−sτ) (a scalar x' = a x + b x(t − τ), or one eigen-direction of
    commuting A, A_d): (s − a) τ e^((s − a)τ) = b τ e^(−aτ), so s = a + W_k(b τ e^(−aτ))/τ,
    one root per branch k (Corless et al., Adv. Comput. Math. 5, 1996)."""
    z = b * tau * np.exp(-a * tau)
    return np.array([a + lambertw(z, k) / tau for k in ks])


def _oscillator_system(w: float, eps: float, tau: float) -> tuple[np.ndarray, list]:
    """Block diagonal: the scalar x' = −x(t − τ) and the 2 x 2 oscillator
    x' = [[0, w], [−w, 0]] x + ε x(t − τ); A_d = diag(−1, ε, ε) commutes with the block of
    A, so the roots are the Lambert-W roots of each eigenvalue λ ∈ {0, ±jw}: b = −1 for 0,
    b = ε for ±jw."""
    A = np.zeros((3, 3))
    A[1, 2], A[2, 1] = w, -w
    return A, [(tau, np.diag([-1.0, eps, eps]))]


def _nearest_rel(found: np.ndarray, exact: np.ndarray) -> float:
    return float(max(np.min(np.abs(exact - z)) / abs(z) for z in found))


def test_rightmost_roots_at_a_long_delay_are_the_lambert_w_roots():
    # x' = a x + b x(t − 1 s): the 9 rightmost roots against the closed form. 1e-10: each
    # root is Newton-refined on the exact equation to a backward error below 1e-10, and
    # these simple roots are well conditioned (|M'(s)| ≥ 1), so the forward error is
    # about 1e-14 relative.
    for a, b in ((0.0, -1.0), (-0.5, 2.0), (-3.0, -2.5)):
        r = characteristic_roots(np.array([[a]]), [(1.0, np.array([[b]]))], count=9)
        assert r.converged and r.check == "count"
        exact = _lambert(a, b, 1.0, range(-10, 11))
        assert _nearest_rel(r.roots, exact) <= 1e-10
        # and they are the rightmost: no branch of the closed form right of the leftmost
        assert np.sum(exact.real > r.roots.real.min() + 1e-9) <= r.roots.size


def test_two_by_two_oscillator_roots_and_the_safeguard():
    # The oscillator's roots at ±100j + W_0(ε τ e^(∓100jτ))/τ are the rightmost ones
    # (|ε| < 1: the other branches lie left), at |s| τ = 100: a collocation of 10 nodes
    # resolves only |s| τ ≤ 7, so the coarse rule alone misses them; the count on det M
    # catches it and the nodes are doubled until they are found.
    from teleop_design.analysis.delay.roots import _roots_at

    A, terms = _oscillator_system(100.0, 0.5, 1.0)
    coarse, _, _, _ = _roots_at(A, terms, 10, 3)
    assert np.all(np.abs(coarse) < 10.0)  # the coarse rule's roots are all near the origin
    r = characteristic_roots(A, terms, count=3)
    exact = np.r_[_lambert(100j, 0.5, 1.0), _lambert(-100j, 0.5, 1.0), _lambert(0.0, -1.0, 1.0)]
    assert r.converged and r.check == "count" and r.n_nodes > 10
    assert _nearest_rel(r.roots, exact) <= 1e-10  # as in the test above
    top = exact[np.argsort(-exact.real)][:2]
    assert np.all(np.abs(r.roots[:2] - top[np.argsort(-top.imag)]) <= 1e-10 * 100)


def test_undelayed_states_driven_by_a_delayed_one_keep_their_roots():
    # x1' = a x1 + b x1(t − τ) drives x2..x5' = d x1 + B x (B = [[−0.1, 40], [−40, −0.1]] ⊕
    # diag(0.2, −1.5), no delay): M(s) is block triangular, so det M(s) = (s − a − b e^(−sτ))
    # det(s I − B) and the roots are the Lambert-W roots of (a, b) and the eigenvalues of B,
    # −0.1 ± 40j, 0.2, −1.5. Only x1 is read delayed (one history of the five states is
    # kept), and ±40j at |s| τ = 40 lies beyond the band of the first 10 nodes: the count
    # finds it missing and the nodes grow to reach it.
    a, b, tau = -0.5, 2.0, 1.0
    B = np.zeros((4, 4))
    B[:2, :2] = [[-0.1, 40.0], [-40.0, -0.1]]
    B[2, 2], B[3, 3] = 0.2, -1.5
    A = np.zeros((5, 5))
    A[0, 0] = a
    A[1:, 1:] = B
    A[1:, 0] = [1.0, -2.0, 0.5, 3.0]
    Ad = np.zeros((5, 5))
    Ad[0, 0] = b
    r = characteristic_roots(A, [(tau, Ad)], count=9)
    assert r.converged and r.check == "count" and r.n_nodes > 10
    exact = np.r_[_lambert(a, b, tau, range(-10, 11)), -0.1 + 40j, -0.1 - 40j, 0.2, -1.5]
    # 1e-10 as in the Lambert-W test above: Newton-refined simple roots, |M'(s)| ≥ 1
    assert _nearest_rel(r.roots, exact) <= 1e-10
    assert np.any(np.abs(r.roots - (-0.1 + 40j)) <= 1e-10 * 40)
    # the rightmost ones: no root of the closed form right of the leftmost returned is left out
    assert np.sum(exact.real > r.roots.real.min() + 1e-9) <= r.roots.size


def test_dense_and_arnoldi_give_the_same_rightmost_roots():
    # The eigensolver only seeds Newton's method on the exact equation: both paths must
    # give the same refined roots (1e-10 relative, as above), on the oscillator (a matrix
    # of 3·161 rows) and on the paper's teleoperator at 100 ms.
    A, terms = _oscillator_system(100.0, 0.5, 1.0)
    d = characteristic_roots(A, terms, count=5, solver="dense")
    a = characteristic_roots(A, terms, count=5, solver="arnoldi")
    assert d.converged and a.converged
    assert d.roots.size == a.roots.size and _nearest_rel(d.roots, a.roots) <= 1e-10
    r = _tele("delay", 0.1).closed_loop(GAINS).realize()
    d = characteristic_roots(r.A, r.delayed, count=4, solver="dense", max_nodes=200)
    a = characteristic_roots(r.A, r.delayed, count=4, solver="arnoldi", max_nodes=200)
    assert d.converged and a.converged
    assert d.roots.size == a.roots.size and _nearest_rel(d.roots, a.roots) <= 1e-10


def test_order_two_slave_with_an_exact_delay_has_a_contact_range():
    """An order-2 slave is a descriptor loop (its force sensor feeds through the command), and
    Ke enters its force-gain term too; the contact range used to be refused ("changes the
    loop's structure"). Checked against the spectral abscissa of the delay system built with
    each Ke directly (no crossing code)."""
    from teleop_design.analysis.criteria import contact_range

    g = {"master.Kp": 2000.0, "slave.Kp": 2000.0, "slave.Kf": 0.02}
    t = _delay_tele(0.002, slave_order=2)
    cr = contact_range(t, g, Ke_max=1e8)
    assert cr.searched_to == 1e8
    for ke in (0.0, 1e2, 1e4, 1e6, 3e7, 1e8 * (1 - 1e-9)):
        sa = delay_spectrum(t.in_contact(ke), g).spectral_abscissa
        inside = any(a <= ke < b for a, b in cr.stable_intervals)
        assert inside == (sa < 0), (ke, sa, cr.stable_intervals)


def test_a_delay_on_no_cycle_leaves_the_polynomial_roots():
    """x1' = −x1 + 5 x2(t − τ), x2' = −2 x2: the delayed entry couples x2 into x1 but nothing
    feeds back, so det M(s) = (s + 1)(s + 2) for every τ (the matrix is triangular): exactly
    the roots −1 and −2, with no collocation (n_nodes 0), even at R·τ far beyond the stated
    limit (τ = 1e6 s). A feedback x2' = −2 x2 + x1 closes the loop through the delay and the
    collocation runs (n_nodes > 0)."""
    A = np.array([[-1.0, 0.0], [0.0, -2.0]])
    Ad = np.array([[0.0, 5.0], [0.0, 0.0]])
    for tau in (0.01, 1e6):
        r = characteristic_roots(A, [(tau, Ad)], count=2, strict=True)
        assert r.check == "no delay" and r.n_nodes == 0
        # the closed form (s + 1)(s + 2): LAPACK's eigenvalues of a triangular matrix are its
        # diagonal to rounding, so 1e-12 relative
        assert sorted(r.roots.real) == pytest.approx([-2.0, -1.0], rel=1e-12)
    A[1, 0] = 1.0
    r = characteristic_roots(A, [(0.01, Ad)], count=2)
    assert r.n_nodes > 0 and r.check == "count"
