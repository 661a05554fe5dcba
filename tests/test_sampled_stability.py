"""Stability of loops under a digital controller (issue 10, item 2): the unit-circle spectrum,
exact crossings, limits, loci and margins of :mod:`teleop_design.analysis.sampled`.

References, none from the code under test:

- a mass–damper effector (``m`` = 1 kg, ``b`` = 2 N·s/m, a force command) discretized by
  python-control (``control.c2d(..., method="zoh")``) with the backward-difference PD law
  and its computation delay added by hand, its stability limit found by bisection on the
  eigenvalue moduli;
- the continuous loop (``spectrum``/``stability_limits`` of the same system without a
  controller; those are checked against the paper in ``test_crossings.py``), approached at
  first order in ``Ts``;
- the continuous exact-delay roots (``analysis.delay.delay_spectrum``) of a teleoperator
  with a 2 ms channel;
- dense scans of the spectral radius along a path (an eigenvalue count on a grid, bisected:
  not the pencils under test), and the Stein method against the low-rank pencil.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from teleop_design import Effector, StateSpaceDevice, Teleoperator
from teleop_design.analysis.crossings import crossings, stability_limits, unstable_count
from teleop_design.analysis.delay import delay_spectrum
from teleop_design.analysis.locus import root_locus
from teleop_design.analysis.path import path_along
from teleop_design.analysis.poles import spectrum
from teleop_design.analysis.sampled.margins import (
    common_gain_margin_sampled,
    contact_range_sampled,
    delay_margin_sampled,
    margins_sampled,
)
from teleop_design.analysis.sampled.stability import (
    SampledPath,
    sampled_crossings,
    scale_path_sampled,
)
from teleop_design.errors import RequestError
from teleop_design.models.digital import DigitalController

M, B = 1.0, 2.0  # kg, N·s/m
KD = 5.0  # N·s/m (the device's command is a force: 1 V -> 1 N)
TEN_KHZ_GAINS = {"master.Kp": 1e4, "slave.Kp": 1e4, "master.Kd": 20.0, "slave.Kd": 20.0}
TABLE1_GAINS = {"Kp": 1e4, "Kd": 20.0}


def mass_damper() -> Effector:
    A = np.array([[0.0, 1.0], [0.0, -B / M]])
    Bm = np.array([[0.0, 0.0], [1.0 / M, 1.0 / M]])
    dev = StateSpaceDevice(A, Bm, np.array([[1.0, 0.0]]), None, inputs=("u", "F_ext"),
                           outputs=("x",), ports=dict(command="u", position="x",
                                                      interaction_force="F_ext",
                                                      interaction_position="x"))
    return Effector(dev)


def by_hand(Kp: float, Ts: float, tc: float) -> np.ndarray:
    """The mass–damper's transition, built here: python-control's ZOH discretization over the
    two pieces of the period (before and after the command computed at ``t_k`` arrives at
    ``t_k + tc``) and u_k = −Kp x_k − KD (x_k − x_{k−1}) / Ts. State [x, v, x_{k−1}, u_{k−1}]
    (``tc = Ts``: the command held over the next period is u_{k−1})."""
    plant = control.ss([[0.0, 1.0], [0.0, -B / M]], [[0.0], [1.0 / M]], np.eye(2),
                       np.zeros((2, 1)))

    def zoh(t: float) -> tuple[np.ndarray, np.ndarray]:
        if t == 0:
            return np.eye(2), np.zeros((2, 1))
        d = control.c2d(plant, t, method="zoh")
        return np.asarray(d.A), np.asarray(d.B)

    Phi1, Gam1 = zoh(tc)  # [t_k, t_k + tc): the previous command
    Phi2, Gam2 = zoh(Ts - tc)  # [t_k + tc, t_{k+1}): the new one
    Phi = Phi2 @ Phi1
    G_old, G_new = Phi2 @ Gam1, Gam2
    K = np.array([[-Kp - KD / Ts, 0.0]])  # u_k = K ξ + (KD/Ts) x_{k−1}
    F = np.zeros((4, 4))
    F[:2, :2] = Phi + G_new @ K
    F[:2, 2:3] = G_new * (KD / Ts)
    F[:2, 3:4] = G_old
    F[2, 0] = 1.0
    F[3, :2], F[3, 2] = K[0], KD / Ts
    return F


def bisect_limit(rho, lo: float, hi: float, rel: float = 1e-13) -> float:
    """The value between ``lo`` (stable) and ``hi`` (unstable) where ``rho`` reaches 1."""
    assert rho(lo) < 1 <= rho(hi)
    while hi - lo > rel * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rho(mid) < 1 else (lo, mid)
    return 0.5 * (lo + hi)


def first_limit(rho, grid: np.ndarray) -> float:
    vals = np.array([rho(k) for k in grid])
    i = int(np.argmax(vals >= 1))
    assert i > 0 and vals[i] >= 1
    return bisect_limit(rho, grid[i - 1], grid[i])


def scan_crossings(path: SampledPath, grid: np.ndarray) -> list[float]:
    """Changes of the count of |z| > 1 on a grid, bisected to 1e-13 relative."""
    F0, F1 = path.A0, path.A1

    def count(k: float) -> int:
        return int(np.sum(np.abs(np.linalg.eigvals(F0 + k * F1)) > 1.0))

    out = []
    counts = [count(k) for k in grid]
    for a, b, ca, cb in zip(grid[:-1], grid[1:], counts[:-1], counts[1:]):
        if ca != cb:
            while abs(b - a) > 1e-13 * max(abs(a), abs(b)):
                m = 0.5 * (a + b)
                a, b = (m, b) if count(m) == ca else (a, m)
            out.append(0.5 * (a + b))
    return out


def crossing_tolerance(path: SampledPath, c) -> float:
    """Relative accuracy of a crossing's value: 1e-9 (both refinements reach 1e-12), or the
    crossing's own condition where it is worse: the eigenvalues' backward error
    ``100 N ε ‖F‖₂`` over how fast the crossing eigenvalue's modulus moves with ``k``. A
    slow real pole through ``z = 1`` (``s = 0``) moves by ``Ts`` times its continuous rate:
    the teleoperator's at k = -10019 V/m by 7e-9 per V/m, which leaves 7 digits."""
    F = path.matrix(c.gain)
    N = F.shape[0]
    target = np.exp(1j * c.omega * path.Ts)

    def modulus(k: float) -> float:
        z = np.linalg.eigvals(path.matrix(k))
        return float(np.abs(z[np.argmin(np.abs(z - target))]))

    h = 1e-6 * abs(c.gain)
    slope = abs(modulus(c.gain + h) - modulus(c.gain - h)) / (2 * h)
    noise = 100 * N * np.finfo(float).eps * np.linalg.norm(F, 2)
    return max(1e-9, noise / max(slope, 1e-300) / abs(c.gain))


# ------------------------------------------------------------------ (a) against c2d by hand


@pytest.mark.parametrize("tc_fraction", [0.0, 0.3, 1.0])
def test_mass_damper_kp_limit_matches_c2d_by_hand(tc_fraction):
    Ts = 1e-3
    tc = tc_fraction * Ts
    sys = mass_damper().with_controller(DigitalController(Ts, compute_delay=tc))
    lim = stability_limits(path_along(sys, {"Kd": KD}, "Kp"), 0.0, np.inf)
    first = lim.crossings[0]
    assert first.method == "exact" and first.direction == "unstable"

    def rho(k: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(by_hand(k, Ts, tc)))))

    ref = first_limit(rho, np.geomspace(10.0, 1e7, 300))
    # The bisection brackets the reference to 1e-13; the moduli near the crossing move by
    # about 1e-4 per 1 % of Kp, so rounding in the eigenvalues (1e-15) is ~1e-11 in Kp.
    assert first.gain == pytest.approx(ref, rel=1e-9)
    assert lim.stable_intervals[0] == (0.0, pytest.approx(ref, rel=1e-9))
    # the crossing's frequency: the angle of the reference's eigenvalue on the circle
    z = np.linalg.eigvals(by_hand(ref, Ts, tc))
    theta = abs(np.angle(z[np.argmin(np.abs(np.abs(z) - 1))]))
    assert first.omega == pytest.approx(theta / Ts, rel=1e-6)  # θ at a 1e-13 bracket
    # the longer the computation delay, the lower the limit (a check that can fail if the
    # delay were ignored: the three limits are 13935, 8710 and 4643 V/m)
    assert first.omega <= np.pi / Ts


def test_spectrum_of_mass_damper_is_the_hand_built_one():
    Ts, Kp = 1e-3, 3000.0
    sys = mass_damper().with_controller(DigitalController(Ts, compute_delay=0.3 * Ts))
    sp = spectrum(sys, {"Kp": Kp, "Kd": KD})
    ref = np.linalg.eigvals(by_hand(Kp, Ts, 0.3 * Ts))
    # the hand model has the same state count here ([x, v, x_{k-1}, u_{k-1}]): the moduli
    # sorted agree to rounding (eigenvalues of a 4 x 4 well-conditioned matrix)
    np.testing.assert_allclose(np.sort(np.abs(sp.poles_z)), np.sort(np.abs(ref)), atol=1e-12)
    assert sp.sample_period == Ts and sp.stability == "stable" and sp.stable
    assert sp.spectral_radius == pytest.approx(np.max(np.abs(ref)), abs=1e-12)
    assert sp.spectral_abscissa == pytest.approx(np.log(np.max(np.abs(ref))) / Ts, abs=1e-8)
    unstable = spectrum(sys, {"Kp": 2e4, "Kd": KD})
    assert unstable.stability == "unstable" and unstable.spectral_radius > 1


# ------------------------------------------------------------------ (b) Ts -> 0


def test_table1_effector_converges_to_continuous_at_first_order():
    eff = Effector()
    cont_lim = stability_limits(path_along(eff, TABLE1_GAINS, "Kp"), 0.0, np.inf)
    k_cont = cont_lim.crossings[0].gain  # 134043 V/m
    sa_cont = spectrum(eff, TABLE1_GAINS).spectral_abscissa
    err_k, err_sa = [], []
    for Ts in (1e-4, 1e-5, 1e-6):
        dig = eff.with_controller(DigitalController(Ts))
        lim = stability_limits(path_along(dig, TABLE1_GAINS, "Kp"), 0.0, np.inf)
        err_k.append(k_cont - lim.crossings[0].gain)
        err_sa.append(spectrum(dig, TABLE1_GAINS).spectral_abscissa - sa_cont)
    # the sampling (hold + difference: about Ts of lag) lowers the limit and moves the
    # rightmost pole right, each by O(Ts): error ratios near 10 for each tenfold step
    # (measured 8.2 and 9.8 for the limit, 10.1 and 10.0 for the abscissa: the Ts² term
    # still shows at 1e-4 s, where the error is 23 % of the limit)
    assert all(e > 0 for e in err_k + err_sa)
    assert 7.0 < err_k[0] / err_k[1] < 12.0 and 9.0 < err_k[1] / err_k[2] < 11.0
    assert 9.0 < err_sa[0] / err_sa[1] < 11.0 and 9.5 < err_sa[1] / err_sa[2] < 10.5


# ------------------------------------------------------------------ (c) delays in samples


def test_channel_delay_fraction_is_continuous_across_a_whole_sample():
    Ts = 1e-4
    ctrl = DigitalController(Ts)
    tele = Teleoperator()
    whole = spectrum(tele.with_delay(21 * Ts).with_controller(ctrl), TEN_KHZ_GAINS)
    almost = spectrum(tele.with_delay((21 - 1e-6) * Ts).with_controller(ctrl), TEN_KHZ_GAINS)
    half = spectrum(tele.with_delay(20.5 * Ts).with_controller(ctrl), TEN_KHZ_GAINS)
    # 20 samples + 0.999999 Ts is 21 samples to first order in 1e-6 Ts: the rightmost poles
    # move by about 1e-6 of their distance per sample (|Δs| per sample ~ 1e-2 rad/s here)
    for s_w, s_a in zip(whole.poles[-6:], almost.poles[-6:]):
        assert abs(s_w - s_a) <= 1e-6 * max(1.0, abs(s_w))
    # a half sample moves them by much more than that (a check the fraction can fail)
    assert np.max(np.abs(whole.poles[-6:] - half.poles[-6:])) > 1e-4


def test_one_sample_of_compute_delay_is_the_hand_built_unit_delay():
    # compute_delay = Ts: the command of t_k is held over [t_{k+1}, t_{k+2}); the hand model
    # (tc = Ts) keeps u_{k-1} as a state and applies it for the whole period
    Ts = 1e-3
    sys = mass_damper().with_controller(DigitalController(Ts, compute_delay=Ts))
    for Kp in (1e3, 4e3, 6e3):
        sp = spectrum(sys, {"Kp": Kp, "Kd": KD})
        ref = np.abs(np.linalg.eigvals(by_hand(Kp, Ts, Ts)))
        # the library adds no state here either: moduli agree to rounding
        np.testing.assert_allclose(np.sort(np.abs(sp.poles_z))[-4:], np.sort(ref), atol=1e-12)
    # and it is not the undelayed loop
    ref0 = np.abs(np.linalg.eigvals(by_hand(4e3, Ts, 0.0)))
    assert abs(np.max(ref0) - spectrum(sys, {"Kp": 4e3, "Kd": KD}).spectral_radius) > 1e-3


# ------------------------------------------------------------------ (d) against dense scans


def test_table1_crossings_along_kd_match_a_dense_scan():
    dig = Effector().with_controller(DigitalController(1e-3))
    path = path_along(dig, TABLE1_GAINS, "Kd")
    assert isinstance(path, SampledPath)
    cs = crossings(path, -1e4, 1e4)
    grid = np.r_[-np.geomspace(1e4, 1e-3, 1500), np.geomspace(1e-3, 1e4, 1500)]
    ref = scan_crossings(path, grid)
    # both refine to 1e-12 (pencil + Newton) and 1e-13 (bisection); the grid's ratio 1.0185
    # separates the crossings (the closest two are a factor 6.7 apart): measured -5981.5,
    # -612.95 (at Nyquist), -2.860, -0.3842, 67.601 V·s/m
    assert len(cs) == len(ref) == 5
    for c, r in zip(cs, ref):
        assert c.gain == pytest.approx(r, rel=1e-9)
    for c in cs:
        h = 1e-6 * abs(c.gain)
        before, after = unstable_count(path, c.gain - h), unstable_count(path, c.gain + h)
        assert (after > before) == (c.direction == "unstable")


def test_low_rank_crossings_of_a_delayed_teleoperator_match_a_dense_scan():
    # slave.Kp acts through the local and the delayed command parts: F1 has rank 2
    dig = Teleoperator().with_delay(2e-3).with_controller(DigitalController(1e-4))
    path = path_along(dig, TEN_KHZ_GAINS, "slave.Kp")
    assert np.linalg.matrix_rank(path.A1) == 2
    cs = crossings(path, -2e5, 2e5)
    assert {c.method for c in cs} == {"exact"}
    grid = np.r_[-np.geomspace(2e5, 1e2, 500), np.geomspace(1e2, 2e5, 500)]
    ref = scan_crossings(path, grid)
    # measured: -10019.15 (z = 1), -1775.79 (5.3 rad/s, θ = 5e-4 beside the pencil's
    # trivial double zero at z = 1), 13715.37, 127294.0, 136651.3 V/m
    assert len(cs) == len(ref) == 5
    for c, r in zip(cs, ref):
        assert c.gain == pytest.approx(r, rel=crossing_tolerance(path, c))
    assert cs[1].omega == pytest.approx(5.333, rel=1e-3)


def test_stein_low_rank_and_scan_agree_on_a_rank_two_path():
    # a random stable F0 (radius 0.9) and a rank-two F1: three algorithms on one path
    rng = np.random.default_rng(7)
    N = 6
    F0 = rng.standard_normal((N, N))
    F0 *= 0.9 / np.max(np.abs(np.linalg.eigvals(F0)))
    F1 = rng.standard_normal((N, 2)) @ rng.standard_normal((2, N)) / N
    path = SampledPath("k", "1", 0.0, np.eye(N), F0, F1, lambda k: F0 + k * F1, N,
                       -np.inf, Ts=1e-3)
    low = sampled_crossings(path, -50.0, 50.0)
    stein = sampled_crossings(path, -50.0, 50.0, method="stein")
    scan = scan_crossings(path, np.r_[-np.geomspace(50, 1e-4, 3000), np.geomspace(1e-4, 50, 3000)])
    assert {c.method for c in low} == {"exact"} and {c.method for c in stein} == {"kronecker"}
    assert len(low) == len(stein) == len(scan) >= 2
    for a, b, c in zip(low, stein, scan):
        tol = crossing_tolerance(path, a)  # 1e-9 here: the crossings are well conditioned
        assert a.gain == pytest.approx(c, rel=tol) and b.gain == pytest.approx(c, rel=tol)
        assert a.direction == b.direction and a.omega == pytest.approx(b.omega, rel=1e-6)


def test_common_gain_margin_of_a_digital_effector_matches_a_scan():
    dig = Effector().with_controller(DigitalController(1e-3))
    path = scale_path_sampled(dig.sampled_loop(TABLE1_GAINS))
    scan = scan_crossings(path, np.geomspace(1e-3, 100.0, 2000))
    m = common_gain_margin_sampled(dig, TABLE1_GAINS)
    assert m.upper_ratio == pytest.approx(scan[0], rel=1e-9)  # 1e-12 and 1e-13 refinements


def test_contact_range_of_a_digital_teleoperator():
    # the continuous teleoperator is stable in contact with any Ke (contact_range: no
    # critical Ke); at 1 kHz the sampled law loses it near 8.8e5 N/m and regains it above
    # 4.5e6 N/m, at 10 kHz it holds to 1e7 N/m
    tele = Teleoperator()
    dig = tele.with_controller(DigitalController(1e-3))
    cr = contact_range_sampled(dig, TEN_KHZ_GAINS, Ke_max=1e7)
    assert cr.searched_to == 1e7 and cr.vary == "slave.Ke"
    assert cr.critical_Ke is not None and 5e5 < cr.critical_Ke < 2e6
    assert {c.method for c in cr.crossings} == {"continuation"}
    # rebuilt through in_contact (not the path's with_parameters): each end of each interval
    # is a change of stability, bracketed to 1e-12 (checked at 1e-8 either side)
    for c in cr.crossings:
        below = spectrum(dig.in_contact(c.gain * (1 - 1e-8)), TEN_KHZ_GAINS).stable
        above = spectrum(dig.in_contact(c.gain * (1 + 1e-8)), TEN_KHZ_GAINS).stable
        assert below is (c.direction == "unstable") and above is (c.direction == "stable")
    fast = contact_range_sampled(tele.with_controller(DigitalController(1e-4)), TEN_KHZ_GAINS,
                                 Ke_max=1e7)
    assert fast.critical_Ke is None and fast.stable_intervals == ((0.0, 1e7),)


# ------------------------------------------------------------------ (e) teleoperator, delay


def test_teleoperator_10khz_matches_continuous_exact_delay_roots():
    tele = Teleoperator().with_delay(2e-3)
    ref = delay_spectrum(tele, TEN_KHZ_GAINS).roots
    ref = ref[np.argsort(-ref.real)][:4]  # the rightmost: -0.678 and -2.1±... rad/s
    errs = []
    for Ts in (1e-4, 5e-5):
        s = spectrum(tele.with_controller(DigitalController(Ts)), TEN_KHZ_GAINS).poles
        s = s[np.isfinite(s)]
        got = np.array([s[np.argmin(np.abs(s - r))] for r in ref])
        errs.append(np.abs(got - ref))
    # at 10 kHz the rightmost is within 3e-5 of -0.678 rad/s, the 1013 rad/s pair within
    # 1.2 % (measured); first order in Ts: halving Ts halves each error (measured 1.994 to
    # 2.003; the Ts² term allowed 10 %)
    assert np.all(errs[0] <= 0.02 * np.abs(ref)) and errs[0][0] <= 1e-4 * abs(ref[0])
    ratio = errs[0] / errs[1]
    assert np.all((ratio > 1.8) & (ratio < 2.2))


def test_delay_margin_brackets_the_change_of_stability():
    Ts = 1e-4
    tele = Teleoperator().with_delay(2e-3)
    dig = tele.with_controller(DigitalController(Ts))
    dm = delay_margin_sampled(dig, TEN_KHZ_GAINS, resolution=8)
    # measured 2.4953 ms at 10 kHz, 2.5535 ms at 20 kHz; the continuous counterpart's is
    # 2.6116 ms (analysis.delay.delay_margin): the sampling's lag of about Ts comes off it
    assert dm.margin is not None and dm.method == "scan"
    assert 2.4e-3 < dm.margin < 2.6116e-3
    # rebuilt independently of the search (the channels' delay set by with_delay, not the
    # extra delay on the delayed terms): stable just below, unstable just above. 1e-6 of the
    # margin moves the radius by about 1e-9, above the eigenvalues' error (1e-12 here) but
    # inside the spectrum's conservative β ≤ 2δ band of this non-normal F: the moduli decide
    for factor, outside in ((1 - 1e-6, False), (1 + 1e-6, True)):
        sys = tele.with_delay(2e-3 + factor * dm.margin).with_controller(DigitalController(Ts))
        assert (spectrum(sys, TEN_KHZ_GAINS).spectral_radius > 1) is outside
    assert dm.total_delay == pytest.approx(2e-3 + dm.margin, rel=1e-12)
    assert 0 < dm.omega <= np.pi / Ts


# ------------------------------------------------------------------ the public entry points


def test_margins_loci_and_bad_input():
    dig = Effector().with_controller(DigitalController(1e-3))
    m = margins_sampled(dig, TABLE1_GAINS)
    lim = stability_limits(path_along(dig, TABLE1_GAINS, "Kp"), -np.inf, np.inf)
    assert m.stable and m.gain_margins["Kp"].interval == lim.stable_intervals[0]
    assert not m.delay_applicable and m.delay_margin is None
    assert 0 < m.min_damping < 1
    loc = root_locus(path_along(dig, TABLE1_GAINS, "Kp"), 0.0, 1e5)
    assert np.all(np.isfinite(loc.poles))
    # the branches are continuous in z: each step moves a pole by a small part of the radius
    z = np.exp(loc.poles * 1e-3)
    assert np.max(np.abs(np.diff(z, axis=0))) < 0.2
    k = loc.limits.crossings[0].gain
    i = int(np.searchsorted(loc.gains, k))
    assert np.max(loc.poles[i - 1].real) < 0 <= np.max(loc.poles[i].real)
    with pytest.raises(RequestError):
        path_along(dig, TABLE1_GAINS, "nope")
    with pytest.raises(RequestError):
        sampled_crossings(path_along(dig, TABLE1_GAINS, "Kp"), 1.0, 0.0)


def test_teleoperator_limit_is_the_effector_limit_minus_the_slave_gain_at_every_rate():
    # paper, section 4.1 (continuous): with Kf = 0 and Kp,slave = 10000 V/m the sum
    # Kp,master + Kp,slave at the crossing equals the effector's limit (32805 V/m): the
    # coupled pair's actuator/structure mode is the effector's with the summed stiffness.
    # The same algebra holds for the sampled law (both sides sample at once, no channel
    # delay): measured 10267 = 266.9 + 10000 at 1 kHz, 21971 at 5 kHz, 29159 at 20 kHz
    for Ts in (1e-3, 2e-4, 5e-5):
        ctrl = DigitalController(Ts)
        eff = stability_limits(path_along(Effector().with_controller(ctrl), {}, "Kp"), 0.0,
                               np.inf).crossings[0]
        tele = stability_limits(path_along(Teleoperator().with_controller(ctrl),
                                           {"slave.Kp": 1e4}, "master.Kp"), 0.0,
                                np.inf).crossings[0]
        # both exact to 1e-12: 1e-9 relative on the sum
        assert tele.gain + 1e4 == pytest.approx(eff.gain, rel=1e-9)
        assert tele.omega == pytest.approx(eff.omega, rel=1e-9)
