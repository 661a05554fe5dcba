"""Performance criteria against hand derivations and independent numerical routes.

Hand derivations (SI; c = Km·G/R in N/V is the DC force per volt, kt = Km·G):

Second-order effector (model.md §1, "rigid structure, no inductance"): one mass
``Mt = Jm G² + M5 + M6`` with damping ``Bt = Bm G² + B5 + B6 + kt²/R`` and spring ``KL = K5 + Ke``,
pushed by ``c·u`` and ``F_ext``; the force sensor reads ``F = ML s² x + BL s x + KL x − F_ext``.
With ``u = −Kp Sp x − Kd Sp s x − Kf Sf F`` and ``φ = c Kf Sf``::

    (1 + φ) F_ext = [(Mt + φ ML) s² + (Bt + c Sp Kd + φ BL) s + KL (1 + φ) + c Sp Kp] x

so ``Z = F_ext/x`` is exactly quadratic: ``k = KL + c Sp Kp/(1+φ)``,
``b = (Bt + c Sp Kd + φ BL)/(1+φ)``, ``m = (Mt + φ ML)/(1+φ)``, higher coefficients 0.

Two second-order effectors (model.md §2), ``P(s) = Mt s² + Bt s + K5`` per side and
``Q_i(s) = c Sp (Kp_i + Kd_i s)`` (Kf = 0): the slave follows ``(P + Q_s) x_s = Q_s L x_m`` and
the operator pushes ``F_h = (P + Q_m) x_m − Q_m L x_s`` (``L`` the channel, 1 without one), so::

    Z = P + Q_m − Q_m Q_s L² / (P + Q_s)

With ``L = 1``: ``Z = P (P + Q_s + Q_m)/(P + Q_s)``; with ``K5 = 0`` and Kd = 0 its slew drag is
``b_fs = Bt (1 + g_m/g_s)`` (``g = c Sp Kp``; both masses and dampers are dragged along) and its
mass ``m_fs = Mt (1 + g_m/g_s) − g_m Bt²/g_s²``. With a first-order lag ``L = 1/(1 + T s)`` each
way and ``K5 = 0``: ``L² = 1 − 2Ts + …`` gives ``b_fs = Bt (1 + g_m/g_s) + 2 g_m T``: the lag adds
``2 g_m T``, which grows with the master's position gain (the paper's section 5 claim).

Intersystem stiffness with the slave held (x_s = 0), order 2 with Kf: the master's DC balance
``0 = c u_m − K5 x_h + F_h`` with ``u_m = −Kp_m Sp x_h − Kf_m Sf (K5 x_h − F_h)`` gives
``k_is = K5 + c Sp Kp_m / (1 + φ_m)``; the slave's ``0 = c u_s + F_e`` with
``u_s = Kp_s Sp x_h − Kf_s Sf F_s`` and ``F_s = −F_e`` gives the force on the environment
``−F_e = c Sp Kp_s / (1 + φ_s)`` per metre.

Order 5 (Sp = Sf = 1, L = 0 at DC: ``i = u/R``, drive balance ``c u = F``): the slave's
structure ``F_s = K4 x3s = c u_s`` with ``u_s = Kp_s (x3m − x3s) − Kf_s F_s`` gives
``x3s = a_s x3m``, ``a_s = c Kp_s / (K4 (1 + φ_s) + c Kp_s)``; the master's gives the controller
spring ``g = c Kp_m (1 − a_s)/(1 + φ_m)`` in series with ``K4`` and parallel with ``K5``::

    k_is = K5 + 1 / (1/g + 1/K4),   force on the environment = K4 a_s x3m

Independent numerical routes: the reference model of ``conftest.py`` (python-control, written
from model.md without the library) evaluated at complex ``s`` by python-control, and the Taylor
coefficients recovered by the Cauchy integral on a circle (trapezoidal rule, exact to rounding
for a radius well inside the disc of analyticity).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_design.analysis.criteria import (
    contact_range,
    criteria,
    force_bandwidth,
    force_reflection_ratio,
    free_space_impedance,
    intersystem_stiffness,
    static_contact,
)
from teleop_design.analysis.margins import min_damping, spectral_abscissa
from teleop_design.analysis.poles import spectrum
from teleop_design.analysis.twoport import llewellyn, port_problem
from teleop_design.errors import RequestError
from teleop_design.models import Affine, Channel, ClosedLoop, Effector, Teleoperator
from teleop_design.params import preset

P = preset()
REL = 1e-9  # closed forms against the state-space route (both exact: rounding only)


def _c(p):
    return p.Km * p.G / p.R


def _bt(p):
    return p.Bm * p.G**2 + p.B5 + p.B6 + (p.Km * p.G) ** 2 / p.R


def _mt(p):
    return p.Jm * p.G**2 + p.M3 + p.M5 + p.M6


# --------------------------------------------------------------------------- hand derivations


@pytest.mark.parametrize(
    "gains", [{"Kp": 1e4}, {"Kp": 8e3, "Kd": 30.0}, {"Kp": 5e3, "Kf": 0.02, "Kd": 10.0}]
)
def test_second_order_effector_closed_form(gains):
    p = preset().replace(Sp=1.3, Sf=0.7, M6=0.4, B6=2.0, Ke=50.0)
    c, phi = _c(p), _c(p) * gains.get("Kf", 0.0) * p.Sf
    ML, BL, KL = p.M5 + p.M6, p.B5 + p.B6, p.K5 + p.Ke
    k = KL + c * p.Sp * gains["Kp"] / (1 + phi)
    b = (_bt(p) + c * p.Sp * gains.get("Kd", 0.0) + phi * BL) / (1 + phi)
    m = (_mt(p) + phi * ML) / (1 + phi)
    e = Effector(p, order=2)
    fs = free_space_impedance(e, gains, terms=5)
    assert fs.stiffness == pytest.approx(k, rel=REL)
    assert fs.drag == pytest.approx(b, rel=REL)
    assert fs.mass == pytest.approx(m, rel=REL)
    # exactly quadratic: the cubic and quartic coefficients vanish (to rounding, N·s³/m, N·s⁴/m)
    assert abs(fs.coefficients[3]) < 1e-12 * m and abs(fs.coefficients[4]) < 1e-12 * m
    assert intersystem_stiffness(e, gains) == pytest.approx(k, rel=REL)


@pytest.mark.parametrize("K5", [113.2, 0.0])
@pytest.mark.parametrize(
    "gains",
    [
        {"master.Kp": 1e4, "slave.Kp": 1e4},
        {"master.Kp": 7e3, "slave.Kp": 1.2e4},
        {"master.Kp": 7e3, "slave.Kp": 1.2e4, "master.Kd": 20.0, "slave.Kd": 5.0},
    ],
)
def test_two_second_order_effectors_series(K5, gains):
    """Z = P (P + Qs + Qm)/(P + Qs), its Taylor series by power-series division."""
    p = preset().replace(K5=K5)
    c = _c(p)
    P = np.array([K5, _bt(p), _mt(p)])  # ascending powers of s
    Qm = c * p.Sp * np.array([gains["master.Kp"], gains.get("master.Kd", 0.0)])
    Qs = c * p.Sp * np.array([gains["slave.Kp"], gains.get("slave.Kd", 0.0)])
    num = np.polynomial.polynomial.polymul(P, np.polynomial.polynomial.polyadd(
        np.polynomial.polynomial.polyadd(P, Qs), Qm))
    den = np.polynomial.polynomial.polyadd(P, Qs)
    ref = _series_divide(num, den, 4)
    t = Teleoperator(p, p, master_order=2, slave_order=2)
    fs = free_space_impedance(t, gains, terms=4)
    # k_fs = 0 exactly where K5 = 0: rounding measured against the controller spring c·Kp
    assert fs.stiffness == pytest.approx(ref[0], rel=REL, abs=1e-14 * (Qm[0] + Qs[0]))
    assert fs.drag == pytest.approx(ref[1], rel=REL)
    assert fs.mass == pytest.approx(ref[2], rel=REL)
    assert fs.coefficients[3] == pytest.approx(ref[3], rel=1e-7)
    if K5 == 0 and "master.Kd" not in gains:
        gm, gs = Qm[0], Qs[0]
        assert fs.drag == pytest.approx(_bt(p) * (1 + gm / gs), rel=REL)
        assert fs.mass == pytest.approx(_mt(p) * (1 + gm / gs) - gm * _bt(p) ** 2 / gs**2, rel=REL)


def _series_divide(num, den, terms):
    """Taylor coefficients of num/den (ascending powers), long division."""
    num = np.r_[num, np.zeros(terms)]
    out = []
    rem = num.astype(float).copy()
    for k in range(terms):
        q = rem[k] / den[0]
        out.append(q)
        rem[k : k + len(den)] -= q * np.asarray(den)
    return out


@pytest.mark.parametrize(
    "gains",
    [
        {"master.Kp": 1e4, "slave.Kp": 1e4},
        {"master.Kp": 6e3, "slave.Kp": 1.4e4, "master.Kf": 0.02, "slave.Kf": 0.01},
    ],
)
def test_static_contact_order2_closed_form(gains):
    p = preset().replace(Sp=1.1, Sf=0.9)
    c = _c(p)
    phim = c * gains.get("master.Kf", 0.0) * p.Sf
    phis = c * gains.get("slave.Kf", 0.0) * p.Sf
    k = p.K5 + c * p.Sp * gains["master.Kp"] / (1 + phim)
    f_env = c * p.Sp * gains["slave.Kp"] / (1 + phis)
    sc = static_contact(Teleoperator(p, p, master_order=2, slave_order=2), gains)
    assert sc.stiffness == pytest.approx(k, rel=REL)
    assert sc.environment_force == pytest.approx(f_env, rel=REL)
    assert sc.force_reflection_ratio == pytest.approx(f_env / k, rel=REL)


@pytest.mark.parametrize(
    "gains",
    [
        {"master.Kp": 1e4, "slave.Kp": 1e4},
        {"master.Kp": 1.5e4, "slave.Kp": 8e3, "master.Kf": 0.03, "slave.Kf": 0.01, "slave.Kd": 4.0},
    ],
)
def test_static_contact_order5_structures_count(gains):
    p = preset()
    c = _c(p)
    phim = c * gains.get("master.Kf", 0.0)
    phis = c * gains.get("slave.Kf", 0.0)
    a_s = c * gains["slave.Kp"] / (p.K4 * (1 + phis) + c * gains["slave.Kp"])
    g = c * gains["master.Kp"] * (1 - a_s) / (1 + phim)
    k = p.K5 + 1.0 / (1.0 / g + 1.0 / p.K4)
    x3m = 1.0 - (k - p.K5) / p.K4  # F_m = K4 (x3m − x_h) = −(k − K5)
    f_env = p.K4 * a_s * x3m
    t = Teleoperator()
    sc = static_contact(t, gains)
    assert sc.stiffness == pytest.approx(k, rel=REL)
    assert sc.environment_force == pytest.approx(f_env, rel=REL)
    # The paper (section 4): the ratio is Kp,slave/Kp,master to first order.
    ratio = force_reflection_ratio(t, gains)
    assert ratio == pytest.approx(f_env / k, rel=REL)
    if not any(k.endswith("Kf") for k in gains):
        assert ratio == pytest.approx(gains["slave.Kp"] / gains["master.Kp"], rel=0.01)
    # An order-3 slave has its load fixed by the model; the DC equations are the same, and its
    # structure force (not a multiplier) is the force on the environment.
    sc3 = static_contact(Teleoperator(slave_order=3), gains)
    assert sc3.stiffness == pytest.approx(k, rel=REL)
    assert sc3.environment_force == pytest.approx(f_env, rel=REL)


def test_holding_force_is_the_structure_force():
    """−F_e (the Lagrange multiplier) equals the slave's structure force ``slave.F`` at DC."""
    t = Teleoperator()
    g = {"master.Kp": 1.2e4, "slave.Kp": 9e3, "slave.Kf": 0.01}
    prob = port_problem(
        t.closed_loop(g), free=("F_h", "F_e"), prescribed=("x_h", "x_e"),
        cases=({"x_h": 1.0},), read=("slave.F",),
    )
    F_h, F_e, F_s = prob.series(1)[0, :, 0]
    assert -F_e == pytest.approx(F_s, rel=REL)
    assert static_contact(t, g).environment_force == pytest.approx(F_s, rel=REL)


def test_fixed_handle_is_a_request_error():
    with pytest.raises(RequestError, match="order-3 master"):
        intersystem_stiffness(Teleoperator(master_order=3), {"master.Kp": 1e4})
    with pytest.raises(RequestError, match="order-3 effector"):
        intersystem_stiffness(Effector(order=3), {"Kp": 1e4})
    with pytest.raises(RequestError, match="terms"):
        free_space_impedance(Teleoperator(), {}, terms=2)
    with pytest.raises(RequestError, match="teleoperator"):
        force_bandwidth(Effector(), {"Kp": 1e4})


# --------------------------------------------------------------------------- independent route


def _cauchy(f, radius, terms, n=64):
    """Taylor coefficients of f at 0 from n samples on |s| = radius (trapezoidal rule)."""
    theta = 2 * np.pi * np.arange(n) / n
    z = radius * np.exp(1j * theta)
    vals = np.array([f(s) for s in z])
    return [complex(np.mean(vals * np.exp(-1j * k * theta)) / radius**k) for k in range(terms)]


@pytest.mark.parametrize(
    "case",
    [
        dict(orders=(5, 5), gains={"master.Kp": 1e4, "slave.Kp": 1e4}, K5=113.2, lag=0.0),
        dict(orders=(5, 5), gains={"master.Kp": 8e3, "slave.Kp": 1.1e4, "master.Kf": 0.02,
                                   "slave.Kd": 10.0}, K5=0.0, lag=0.0),
        dict(orders=(5, 2), gains={"master.Kp": 5e3, "slave.Kp": 5e3}, K5=113.2, lag=1e-3),
        dict(orders=(2, 5), gains={"master.Kp": 5e3, "slave.Kp": 7e3, "master.Kf": 0.01},
             K5=0.0, lag=0.0),
    ],
    ids=["paper", "K5=0,Kf,Kd", "lag", "2+5,Kf"],
)
def test_free_space_series_against_python_control(ref, case):
    """Z = 1/(x_h/F_h) of the reference model at complex s; coefficients by the Cauchy integral.

    Radius 1 rad/s: Z's poles (the clamped-handle system's poles, here above 50 rad/s) are far
    outside, so the trapezoidal rule with 64 points is exact to rounding. Tolerance 1e-7 relative
    on each coefficient (the reference model is not balanced; measured <= 1e-9).
    """
    p = preset().replace(K5=case["K5"])
    ch = ("lag", case["lag"]) if case["lag"] else ("none",)
    sys = ref.teleop_loop(p, p, case["orders"], case["gains"], to_slave=ch, to_master=ch)
    Y = ref.siso(sys, "F_h", "m_x5")
    coeffs = _cauchy(lambda s: 1.0 / complex(Y(s)), 1.0, 4)
    chan = Channel("lag", case["lag"]) if case["lag"] else Channel()
    t = Teleoperator(p, p, *case["orders"], to_slave=chan, to_master=chan)
    fs = free_space_impedance(t, case["gains"], terms=4)
    # a zero stiffness (K5 = 0) is zero to 1e-12 of the controller spring c·Kp (N/m)
    spring = _c(p) * max(v for n, v in case["gains"].items() if n.endswith("Kp"))
    for k in range(4):
        assert abs(coeffs[k].imag) < 1e-8 * max(abs(coeffs[k]), 1.0)
        tol = 1e-7 * abs(coeffs[k].real) + (1e-12 * spring if k == 0 else 0.0)
        assert abs(fs.coefficients[k] - coeffs[k].real) <= tol, k


def test_free_space_with_exact_delay_matches_pade(ref):
    """With a pure delay, the moments use e^(−sτ)'s Taylor series; a Padé [6/6] model of the
    same delay agrees through s² to its truncation error (the [n/n] Padé approximant matches
    e^(−x) through x^(2n)), checked to 1e-9 relative."""
    T = 0.4e-3
    g = {"master.Kp": 6e3, "slave.Kp": 6e3}
    exact = free_space_impedance(
        Teleoperator(to_slave=Channel("delay", T), to_master=Channel("delay", T)), g, terms=4
    )
    pade = free_space_impedance(
        Teleoperator(to_slave=Channel("pade", T, 6), to_master=Channel("pade", T, 6)), g, terms=4
    )
    for a, b in zip(exact.coefficients, pade.coefficients):
        assert a == pytest.approx(b, rel=1e-9)
    assert exact.drag > free_space_impedance(Teleoperator(), g).drag


# --------------------------------------------------------------------------- the paper's claim


@pytest.mark.parametrize("kp", [2e3, 5e3])
def test_true_delay_and_lag_give_the_same_slew_drag(kp):
    """A lag 1/(1 + Ts) and a delay e^(−sT) agree to first order in s (both 1 − sT + …), and
    b_fs is the first-order coefficient of Z: the same drag (1e-9 relative), so the paper's
    lag-based drag conclusion holds for a true delay. The apparent mass differs (second order:
    T² for the lag, T²/2 for the delay)."""
    T = 5e-4
    g = {"master.Kp": kp, "slave.Kp": kp}
    lag = free_space_impedance(
        Teleoperator(to_slave=Channel("lag", T), to_master=Channel("lag", T)), g)
    dly = free_space_impedance(
        Teleoperator(to_slave=Channel("delay", T), to_master=Channel("delay", T)), g)
    assert dly.drag == pytest.approx(lag.drag, rel=1e-9)
    assert dly.stiffness == pytest.approx(lag.stiffness, rel=1e-9)
    assert abs(dly.mass - lag.mass) > 1e-6 * lag.mass


def test_lag_adds_drag_closed_form():
    """Two order-2 effectors, K5 = 0, lags T each way: b_fs = Bt (1 + g_m/g_s) + 2 g_m T."""
    p = preset().replace(K5=0.0)
    c, Bt = _c(p), _bt(p)
    for T in (0.0, 2e-4, 1e-3):
        for kpm, kps in ((2e3, 2e3), (5e3, 3e3), (1e4, 1e4)):
            ch = Channel("lag", T) if T else Channel()
            t = Teleoperator(p, p, 2, 2, to_slave=ch, to_master=ch)
            fs = free_space_impedance(t, {"master.Kp": kpm, "slave.Kp": kps})
            gm, gs = c * kpm, c * kps
            assert fs.drag == pytest.approx(Bt * (1 + gm / gs) + 2 * gm * T, rel=REL)


def test_paper_claim_lag_raises_slew_drag_that_gain_cannot_remove():
    """The paper's section 5 on the full tenth-order model (Table 1) with a first-order lag T
    in each direction ("the slew drag is increased by the delay and increasing the appropriate
    gains to minimize the effect is impossible"). What is checked, over the stable gain sets of
    a grid (tied Kp from 1e3 to 2e4 V/m, Kf from 0 to 0.04 V/N, T from 0.2 to 2 ms):

    1. at fixed gains b_fs rises strictly with T;
    2. at every gain set the lagged drag exceeds the unlagged drag at the same gains (no gain
       removes the lag's added drag), and the added drag rises strictly with Kp;
    3. with Kf = 0 no Kp on the grid brings the lagged drag down to the unlagged drag at any Kp
       of the grid (min over Kp with the lag > max over Kp without it).

    (Kf lowers the drag with and without the lag, as the paper's conclusion says; item 2 holds
    at every Kf.)
    """
    kps = np.geomspace(1e3, 2e4, 7)
    kfs = (0.0, 0.01, 0.02, 0.04)
    Ts = (0.0, 2e-4, 5e-4, 1e-3, 2e-3)

    def system(T):
        ch = Channel("lag", T) if T else Channel()
        return Teleoperator(to_slave=ch, to_master=ch)

    drag = np.full((len(Ts), len(kps), len(kfs)), np.nan)
    for i, T in enumerate(Ts):
        t = system(T)
        for j, kp in enumerate(kps):
            for k, kf in enumerate(kfs):
                g = {"master.Kp": kp, "slave.Kp": kp, "master.Kf": kf, "slave.Kf": kf}
                if spectrum(t.closed_loop(g)).stable:
                    drag[i, j, k] = free_space_impedance(t, g).drag
    stable = np.isfinite(drag)
    assert stable[1:].sum() >= 30  # enough stable lagged points for the claim to mean something
    # 1. rises with T at fixed gains (where stable at both T)
    d = np.diff(drag, axis=0)
    assert np.all(d[np.isfinite(d)] > 0)
    # 2. lagged above unlagged at the same gains; the excess rises with Kp
    excess = drag[1:] - drag[:1]
    assert np.all(excess[np.isfinite(excess)] > 0)
    dk = np.diff(excess, axis=1)
    assert np.all(dk[np.isfinite(dk)] > 0)
    # 3. Kf = 0: no Kp brings it back
    no_lag_max = np.nanmax(drag[0, :, 0])
    for i in range(1, len(Ts)):
        if np.any(stable[i, :, 0]):
            assert np.nanmin(drag[i, :, 0]) > no_lag_max
    # Kf lowers the drag (the paper's conclusion), with and without the lag
    dkf = np.diff(drag, axis=2)
    assert np.all(dkf[np.isfinite(dkf)] < 0)


# --------------------------------------------------------------------------- bandwidth


def test_force_bandwidth_order2_closed_form():
    """Two order-2 effectors, master clamped (x_m = 0): the slave obeys
    (P + g_s) x_s = −F_env and the operator holds F_h = −g_m x_s, so h12 = g_m / (P(jω) + g_s),
    a second-order resonance with k = K5 + g_s. ζ = Bt / (2 √(k Mt)) ≈ 0.06, so |h12|² rises to
    2 h12(0)² before it falls: |k − Mt u + j Bt ω|² = k²/2 with u = ω², whose smaller root is
    the bandwidth."""
    p = preset()
    c, Mt, Bt = _c(p), _mt(p), _bt(p)
    g = {"master.Kp": 1e4, "slave.Kp": 8e3}
    k = p.K5 + c * g["slave.Kp"]
    # |h12|²/h0² = k² / |k − Mt u + j Bt ω|² = 2  <=>  (k − Mt u)² + Bt² u = k²/2
    a, b, cc = Mt**2, Bt**2 - 2 * k * Mt, k**2 / 2
    u = (-b - math.sqrt(b * b - 4 * a * cc)) / (2 * a)
    bw = force_bandwidth(Teleoperator(p, p, 2, 2), g)
    assert bw.side == "above"
    assert bw.dc == pytest.approx(c * g["master.Kp"] / k, rel=REL)
    assert bw.omega == pytest.approx(math.sqrt(u), rel=1e-10)


def test_force_bandwidth_against_dense_sweep(ref):
    """Full model: the first 3-dB departure of |h12| on a dense grid of the reference model
    (python-control's interconnection, evaluated by batched numpy solves), bracketed to the grid
    spacing (1e-4 relative). With x_h = a F_e + b F_h held at 0 and F_env = −F_e,
    h12 = F_h / F_env = a / b."""
    p = preset()
    w = np.geomspace(0.1, 1e4, 115130)  # 1e-4 relative spacing
    for g in ({"master.Kp": 1e4, "slave.Kp": 1e4}, {"master.Kp": 6e3, "slave.Kp": 1.2e4,
                                                     "master.Kf": 0.02, "slave.Kf": 0.02}):
        sys = ref.teleop_loop(p, p, (5, 5), g)
        a = _response(ref.siso(sys, "F_e", "m_x5"), np.r_[0.0, w])
        b = _response(ref.siso(sys, "F_h", "m_x5"), np.r_[0.0, w])
        h = a / b
        h0 = h[0].real
        bw = force_bandwidth(Teleoperator(), g)
        assert bw.dc == pytest.approx(h0, rel=1e-8)
        r = np.abs(h[1:]) ** 2 / h0**2
        i = int(np.flatnonzero((r <= 0.5) | (r >= 2.0))[0])
        assert w[i - 1] <= bw.omega <= w[i]
        assert bw.side == ("above" if r[i] >= 2 else "below")


def _response(sys, w):
    """SISO ``C (jωI − A)⁻¹ B + D`` at each ω, batched."""
    n = sys.A.shape[0]
    M = 1j * w[:, None, None] * np.eye(n)[None] - sys.A[None]
    x = np.linalg.solve(M, np.broadcast_to(sys.B.astype(complex), (w.size, n, 1)))
    return (sys.C @ x)[:, 0, 0] + sys.D[0, 0]


# --------------------------------------------------------------------------- contact range


@pytest.mark.parametrize(
    "system, gains",
    [
        # Kp between the order-3 (31937 V/m) and order-5 (32805 V/m) limits: stable in free
        # space, unstable against a rigid wall, so a finite Ke destabilizes.
        (Effector(), {"Kp": 32500.0}),
        (Teleoperator(), {"master.Kp": 22790.0, "slave.Kp": 1e4}),
        # a lag: unstable in free space, stable on a band of Ke
        (Teleoperator(to_slave=Channel("lag", 1e-3), to_master=Channel("lag", 1e-3)),
         {"master.Kp": 1.5e4, "slave.Kp": 1.5e4}),
        (Teleoperator(slave=preset().replace(M6=0.5, B6=3.0)),
         {"master.Kp": 22790.0, "slave.Kp": 1e4}),
    ],
    ids=["effector", "teleop", "lag-band", "touch-mass"],
)
def test_contact_range_against_eigenvalues(ref, system, gains):
    """Eigenvalues of the reference model (numpy) on either side of every interval end
    (1e-6 relative) and at interval midpoints and beyond the last end."""
    cr = contact_range(system, gains)
    assert cr.crossings, "the case should have a crossing"

    def stable_at(ke):
        if isinstance(system, Effector):
            s = ref.effector_loop(system.params.replace(Ke=ke), 5, gains)
        else:
            ch = (system.to_slave.model, system.to_slave.T) if system.to_slave.T else ("none",)
            s = ref.teleop_loop(system.master, system.slave.replace(Ke=ke), (5, 5), gains,
                                to_slave=ch, to_master=ch)
        return ref.spectral_abscissa(s.A) < 0

    ends = sorted({e for iv in cr.stable_intervals for e in iv if np.isfinite(e) and e > 0}
                  | {c.gain for c in cr.crossings})
    for e in ends:
        inside_below = any(a < e * (1 - 1e-6) < b for a, b in cr.stable_intervals)
        inside_above = any(a < e * (1 + 1e-6) < b for a, b in cr.stable_intervals)
        assert stable_at(e * (1 - 1e-6)) == inside_below
        assert stable_at(e * (1 + 1e-6)) == inside_above
    probes = [0.0, 10 * ends[-1]] + [math.sqrt(a * b) if a > 0 else b / 2
                                       for a, b in cr.stable_intervals if np.isfinite(b)]
    for ke in probes:
        assert stable_at(ke) == any(a <= ke < b for a, b in cr.stable_intervals)
    first = cr.stable_intervals[0] if cr.stable_intervals else None
    if first and first[0] == 0:
        assert cr.critical_Ke == pytest.approx(first[1])
    else:
        assert cr.critical_Ke == 0.0


def test_contact_range_none_and_order3():
    assert contact_range(Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1e4}).critical_Ke is None
    # an order-3 slave's load is fixed: Ke does not enter
    cr = contact_range(Teleoperator(slave_order=3), {"master.Kp": 1e4, "slave.Kp": 1e4})
    assert cr.stable_intervals == ((0.0, math.inf),) and cr.crossings == ()


def _crossings_confirmed_by_pade(ref, cr, g: dict[str, float], T: float) -> None:
    """Each crossing of ``cr`` changes the stability of a Padé [8/8] model of the delay ``T``
    on both sides (python-control, eigenvalues) just where the range says: stable just inside
    a stable interval, unstable just outside (1e-5 relative either side)."""
    p = preset()
    for c in cr.crossings:
        for f in (1 - 1e-5, 1 + 1e-5):
            s = ref.teleop_loop(p, p.replace(Ke=c.gain * f), (5, 5), g,
                                to_slave=("pade", T, 8), to_master=("pade", T, 8))
            inside = any(a < c.gain * f < b for a, b in cr.stable_intervals)
            assert (ref.spectral_abscissa(s.A) < 0) == inside


def test_contact_range_with_exact_delay_brackets(ref):
    """With a pure delay the range comes from the delay system's crossings (delay_limits);
    checked against a Padé [8/8] model of the 10 µs delay (python-control, eigenvalues)."""
    T = 1e-5
    g = {"master.Kp": 22790.0, "slave.Kp": 1e4}
    t = Teleoperator(to_slave=Channel("delay", T), to_master=Channel("delay", T))
    cr = contact_range(t, g)
    assert cr.searched_to == 1e9
    _crossings_confirmed_by_pade(ref, cr, g, T)


@pytest.mark.parametrize(("T", "g"), [
    (1e-5, {"master.Kp": 22790.0, "slave.Kp": 1e4}),  # unstable in free space, crossings
    (2e-3, {"master.Kp": 2430.9, "slave.Kp": 2430.9,  # the default problem's knee: stable,
            "master.Kf": 0.00346, "slave.Kf": 0.00346}),  # no crossing up to 2e5 N/m
])
def test_contact_range_reads_the_free_loops_roots(ref, T, g):
    """Given the loop's own roots at Ke = 0 (what evaluate() has computed), the range takes
    the first interval's stability and the sweep's fine frequencies from them: the same
    crossings and intervals as computed without them, the gains to 1e-7 relative (each is
    refined to a backward error of 1e-9; 1e-7 is far above that and far below any physical
    meaning), and each crossing confirmed by a Padé [8/8] model of the delay on both sides
    (python-control, eigenvalues; at 10 µs the model is exact to far below 1e-5 of a gain)."""
    from teleop_design.analysis.delay import delay_spectrum

    t = Teleoperator(to_slave=Channel("delay", T), to_master=Channel("delay", T))
    loop = t.closed_loop(g)
    roots = delay_spectrum(loop, count=loop.n_dynamic)
    cr = contact_range(t, g, Ke_max=2e5, roots=roots)
    plain = contact_range(t, g, Ke_max=2e5)
    assert len(cr.crossings) == len(plain.crossings)
    for a, b in zip(cr.crossings, plain.crossings):
        assert a.direction == b.direction
        assert math.isclose(a.gain, b.gain, rel_tol=1e-7)
    assert len(cr.stable_intervals) == len(plain.stable_intervals)
    for a, b in zip(cr.stable_intervals, plain.stable_intervals):
        assert np.allclose(a, b, rtol=1e-7, atol=0.0)
    assert (cr.critical_Ke is None) == (plain.critical_Ke is None)
    assert (roots.spectral_abscissa < 0) == (cr.critical_Ke != 0.0)
    _crossings_confirmed_by_pade(ref, cr, g, T)


# --------------------------------------------------------------------------- invariance


def _transformed(loop: ClosedLoop, T: np.ndarray) -> ClosedLoop:
    Ti = np.linalg.inv(T)

    def sim(a: Affine, left: bool, right: bool) -> Affine:
        def f(M):
            return (Ti @ M if left else M) @ (T if right else np.eye(M.shape[1]))
        return Affine(f(a.const), {k: f(v) for k, v in a.terms.items()})

    return ClosedLoop(
        loop.E, sim(loop.A, True, True), sim(loop.B, True, False), sim(loop.C, False, True),
        loop.D, tuple((tau, sim(M, True, True)) for tau, M in loop.delayed), loop.gains,
        loop.states, loop.inputs, loop.outputs, loop.n_dynamic,
    )


@pytest.mark.parametrize("lag", [0.0, 5e-4])
def test_similarity_transform_leaves_criteria_unchanged(lag):
    """x = T x' with T = D Q S: D balances the model (its states span amperes to micrometres),
    Q is a random orthogonal matrix (dense mixing of every state) and S a random diagonal
    (a change of units, 1e-2 to 1e2). Every criterion is a property of the input-output map and
    of the poles, so it must not change (1e-7 relative)."""
    import scipy.linalg as sla

    rng = np.random.default_rng(7)
    ch = Channel("lag", lag) if lag else Channel()
    t = Teleoperator(to_slave=ch, to_master=ch)
    g = {"master.Kp": 4e3, "slave.Kp": 5e3, "master.Kf": 0.01, "slave.Kd": 5.0}
    loop = t.closed_loop(g)
    n = loop.E.shape[0]
    _, (d, _) = sla.matrix_balance(loop.realize().A, permute=False, separate=True)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    S = np.exp(rng.uniform(np.log(1e-2), np.log(1e2), n))
    T = np.diag(d) @ Q @ np.diag(S)
    other = _transformed(loop, T)
    for f in (intersystem_stiffness, force_reflection_ratio, spectral_abscissa, min_damping):
        assert f(other) == pytest.approx(f(loop), rel=1e-7), f.__name__
    a, b = free_space_impedance(loop), free_space_impedance(other)
    for x, y in zip(a.coefficients, b.coefficients):
        assert y == pytest.approx(x, rel=1e-7)
    assert force_bandwidth(other).omega == pytest.approx(force_bandwidth(loop).omega, rel=1e-7)
    la, lb = llewellyn(loop), llewellyn(other)
    assert la.holds == lb.holds
    assert lb.worst_value == pytest.approx(la.worst_value, rel=1e-6)
    assert lb.worst_omega == pytest.approx(la.worst_omega, rel=1e-4)


def test_criteria_summary_keys():
    c = criteria(Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1e4})
    d = c.as_dict()
    assert set(d) == {"intersystem_stiffness", "free_space", "force_reflection_ratio",
                      "force_bandwidth", "critical_Ke", "not_applicable"}
    assert d["not_applicable"] == {}
    assert set(d["free_space"]) == {"stiffness", "drag", "mass"}
    # no Ke destabilizes, and the delay-free search is exact over Ke >= 0 (searched_to null)
    assert d["critical_Ke"] == {"value": None, "searched_to": None}
    assert d["intersystem_stiffness"] == intersystem_stiffness(
        Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1e4})


# --------------------------------------------------------------------------- issue 7


def test_order_three_effector_criteria_not_applicable_and_the_rest_computed():
    """fig5b: an order-3 effector's load is fixed, so it has no static stiffness nor
    free-space impedance; these are reported not applicable with the reason, and the contact
    range (Ke does not enter: all or nothing) is still computed. The whole analysis used to
    stop on the first."""
    from teleop_design.analysis.criteria import NotApplicable

    e = Effector(order=3)
    g = {"Kp": 1e4}
    with pytest.raises(NotApplicable):
        static_contact(e, g)
    c = criteria(e, g)
    assert c.intersystem_stiffness is None and c.free_space is None
    assert set(c.not_applicable) == {"intersystem_stiffness", "free_space"}
    assert "fixed" in c.not_applicable["intersystem_stiffness"]
    assert c.critical_Ke is None  # stable, and Ke cannot destabilize a held load
    assert spectrum(e.closed_loop(g)).stable
    d = c.as_dict()
    assert d["free_space"] == {"stiffness": None, "drag": None, "mass": None}


def test_bad_gains_are_errors_not_inapplicable_criteria():
    with pytest.raises(RequestError) as e:
        criteria(Teleoperator(), {"slave.Kp": math.nan})
    assert e.value.key == "slave.Kp"


def test_very_stiff_contact_is_a_regular_port_problem():
    """Slave Ke = 1e9 N/m used to be refused ("the port problem is singular at s = 0",
    normwise condition 2e13 of the balanced K(0)). With the slave's load held (x_e = 0) the
    contact spring carries no force, so k_is and the force reflection ratio are exactly those
    of Ke = 0 (the reference, computed with a condition near 1e8). Skeel's condition of the
    stiff problem is 8e6, so ε·8e6 ≈ 2e-9 bounds the relative error: 1e-8 is used."""
    g = {"master.Kp": 8000.0, "slave.Kp": 1e4}
    ref = static_contact(Teleoperator(), g)
    for ke in (1e7, 1e9, 1e10):
        sc = static_contact(Teleoperator(slave=P.replace(Ke=ke)), g)
        assert sc.stiffness == pytest.approx(ref.stiffness, rel=1e-8)
        assert sc.force_reflection_ratio == pytest.approx(ref.force_reflection_ratio, rel=1e-8)


@pytest.mark.parametrize("kp_master", [0.0, 5000.0])
def test_order_three_slave_without_structure_spring(kp_master):
    """fig8a with the slave's K4 = 0 (used to be LinAlgError "Singular matrix" in the exact
    crossings): the order-3 slave's drive then meets its held load through the damper B4
    only. At DC the damper carries no force, so the slave follows the master with no static
    load, the master's controller sees no position error, and the handle's only static
    restoring force is the master's own spring: k_is = K5 = 113.2 N/m and the force
    reflected is 0 (closed form; the balanced static problem has condition near 1e8, so
    1e-9 relative and 1e-9 absolute)."""
    from teleop_design.analysis.crossings import stability_limits
    from teleop_design.analysis.path import path_along

    t = Teleoperator(slave=P.replace(K4=0.0), master_order=2, slave_order=3)
    g = {"master.Kp": kp_master, "slave.Kp": 1e4}
    sc = static_contact(t, g)
    assert sc.stiffness == pytest.approx(P.K5, rel=1e-9)
    assert abs(sc.force_reflection_ratio) <= 1e-9
    lim = stability_limits(path_along(t, g, "master.Kp"), 0.0, np.inf)
    for a, b in lim.stable_intervals:  # each interval checked by its own poles
        k = 0.5 * (a + b) if np.isfinite(b) else 2 * a + 1.0
        assert spectrum(t.closed_loop({**g, "master.Kp": k})).stable


def test_analyze_report_goes_on_past_an_inapplicable_criterion():
    """`analyze problems/fig5b.toml` used to exit 2; the report now marks the two criteria
    not applicable in the JSON and the text, and has everything else."""
    from pathlib import Path

    from teleop_design.cli.analyze import analyze_report
    from teleop_design.cli.output import format_analyze
    from teleop_design.problem_file import load_problem

    root = Path(__file__).resolve().parents[1]
    rep = analyze_report(load_problem(root / "problems" / "fig5b.toml"))
    assert rep["metrics"]["intersystem_stiffness"] is None
    assert set(rep["metrics"]["not_applicable"]) == {"intersystem_stiffness", "free_space"}
    assert rep["stability"] == "stable" and rep["margins"] is not None
    text = format_analyze(rep)
    assert "intersystem stiffness  not applicable: an order-3 effector's load is fixed" in text


def test_analyze_report_fig9a_decides_stability_without_contradiction():
    """fig9a printed `spectral abscissa: -2.65445 rad/s` beside `stable: no`: the tolerance
    was the largest eigenvalue condition number (5e10, from the double pole at −19.27 rad/s
    of the two identical lags) times the largest pole, applied to every pole. Pole by pole,
    the rightmost pole (condition ~1e2) is 1e10 times its error bound from the axis."""
    from pathlib import Path

    from teleop_design.cli.analyze import analyze_report
    from teleop_design.cli.output import format_analyze
    from teleop_design.problem_file import load_problem

    root = Path(__file__).resolve().parents[1]
    rep = analyze_report(load_problem(root / "problems" / "fig9a.toml"))
    assert rep["spectral_abscissa"] < 0
    assert rep["stable"] and rep["stability"] == "stable" and rep["stability_reason"] is None
    assert "stable:      yes" in format_analyze(rep)


def test_analyses_take_a_system_at_gains_or_a_closed_loop_alike():
    """The one input convention (``twoport.as_loop``): ``(system, gains)`` and the system's
    closed loop at those gains are the same loop, so every port criterion agrees exactly
    (the same matrices, the same solve); gains given with a loop are applied on top of its
    own. A loop carries no Ke, so its contact range is reported not applicable."""
    t = Teleoperator()
    g = {"master.Kp": 1e4, "slave.Kp": 1e4, "master.Kf": 2.0}
    loop = t.closed_loop(g)
    a, b = criteria(t, g), criteria(loop)
    assert b.intersystem_stiffness == a.intersystem_stiffness
    assert b.free_space == a.free_space
    assert b.force_reflection_ratio == a.force_reflection_ratio
    assert b.force_bandwidth == a.force_bandwidth
    assert set(b.not_applicable) == {"critical_Ke"}
    assert "closed loop" in b.not_applicable["critical_Ke"]
    on_top = t.closed_loop({"master.Kp": 1e4, "slave.Kp": 1e4})
    assert static_contact(on_top, {"master.Kf": 2.0}) == static_contact(t, g)
    assert port_problem(t, g, free=("F_h",), prescribed=("x_h",), cases=({"x_h": 1.0},)
                        ).series(3).tolist() == port_problem(
        loop, free=("F_h",), prescribed=("x_h",), cases=({"x_h": 1.0},)).series(3).tolist()
