"""The sampled-data criteria and the exact time simulation (issue 10, item 2).

References are independent of the code under test: the continuous moment code (the limit
Ts -> 0 and the DC values), a hand-written digital controller integrated by scipy's
``solve_ivp`` and by python-control's ``c2d`` (the simulator), and the simulator's own long
runs projected on the input frequency (the frequency response, the slew drag and mass).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from teleop_design.analysis.criteria import free_space_impedance, static_contact
from teleop_design.analysis.sampled import response as R
from teleop_design.analysis.sampled.simulate import simulate_sampled
from teleop_design.analysis.twoport import hybrid_response
from teleop_design.models import Effector, Teleoperator
from teleop_design.models.digital import DigitalController

# the default design problem's knee (README): tied Kp = 2431 V/m, Kf = 0.0035 V/N, 2 ms delay
DESIGN = {"master.Kp": 2431.0, "slave.Kp": 2431.0, "master.Kf": 0.0035, "slave.Kf": 0.0035}
TELEOP = Teleoperator().with_delay(2e-3)
EFF_GAINS = {"Kp": 1e4, "Kd": 20.0}


def _project(t: np.ndarray, x: np.ndarray, omega: float, t0: float, t1: float) -> complex:
    """Amplitude of ``e^{jωt}`` in ``x`` over ``[t0, t1]`` (a whole number of periods of the
    input and of the sample period: the ripple at ``ω + k ωs`` and the other inputs'
    frequencies project to zero), trapezoidal on the simulator's grid."""
    s = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    return complex(np.trapezoid(x[s] * np.exp(-1j * omega * t[s]), t[s]) / (t1 - t0))


def test_slew_drag_and_mass_converge_to_continuous_at_first_order():
    """b_fs, m_fs of the design problem's knee at Ts, Ts/2, Ts/4 approach the continuous
    values with errors halving each time (first order in Ts: the hold's half-sample lag)."""
    cont = free_space_impedance(TELEOP, DESIGN)
    errs = []
    for Ts in (1e-3, 5e-4, 2.5e-4):
        fs = free_space_impedance(TELEOP.with_controller(DigitalController(Ts)), DESIGN)
        errs.append((fs.drag - cont.drag, fs.mass - cont.mass))
    errs = np.array(errs)
    assert np.all(errs != 0)
    ratios = errs[:-1] / errs[1:]
    # first order: ratio 2 + O(Ts) (the second-order term is 10-20 % of the first here)
    assert np.all((ratios > 1.7) & (ratios < 2.3)), ratios
    # and the 4 kHz values are within 1e-4 relative of the continuous ones
    assert abs(errs[-1, 0]) < 1e-4 * cont.drag and abs(errs[-1, 1]) < 1e-2 * cont.mass


@pytest.mark.parametrize("rate", [1e3, 5e3, 2e4])
def test_static_criteria_equal_the_continuous_dc_values(rate):
    """At s = 0 a constant input gives a constant steady state: k_is, the force reflection
    ratio and k_fs are the continuous loop's (1e-9: the balanced DC solves' accuracy, Skeel
    condition ~1e5 times eps, and the Cauchy rule's 1e-9 acceptance for k_fs)."""
    dig = TELEOP.with_controller(DigitalController(1 / rate, compute_delay=0.3 / rate))
    sc, ref = static_contact(dig, DESIGN), static_contact(TELEOP, DESIGN)
    assert sc.stiffness == pytest.approx(ref.stiffness, rel=1e-9)
    assert sc.force_reflection_ratio == pytest.approx(ref.force_reflection_ratio, rel=1e-9)
    fs = free_space_impedance(dig, DESIGN)
    assert fs.stiffness == pytest.approx(free_space_impedance(TELEOP, DESIGN).stiffness,
                                         rel=1e-9)


def _hand_controller_run(Ts: float, tc: float, t_end: float, force: float):
    """The effector under Kp, Kd (backward difference) at Ts with computation delay tc, written
    by hand from the continuous plant's matrices and integrated by solve_ivp; returns the
    grid-independent state at the times ``k Ts + tc`` and ``k Ts``."""
    p = Effector().loop_plant()
    A, Bu, Bw, Cy = p.A, p.Bu, p.Bw, p.Cy
    Kp, Kd = EFF_GAINS["Kp"], EFF_GAINS["Kd"]
    w = np.array([0.0, 0.0, force])  # x_d = v_d = 0, F_ext constant

    def u_of(x, x_prev):  # u = Kp (x_d − x5) + Kd (v_d − (x5 − x5_prev)/Ts); y[2] = x5
        y, yp = Cy @ x, Cy @ x_prev
        return -Kp * y[2] - Kd * (y[2] - yp[2]) / Ts

    x = np.zeros(A.shape[0])
    x_prev_sample = x.copy()
    u_old = 0.0
    times, states = [], []
    K = int(round(t_end / Ts))
    for k in range(K):
        u_new = u_of(x, x_prev_sample)
        x_prev_sample = x.copy()
        for a, b, u in ((0.0, tc, u_old), (tc, Ts, u_new)):
            if b <= a:
                continue
            sol = solve_ivp(lambda t, xx, u=u: A @ xx + Bu[:, 0] * u + Bw @ w,
                            (k * Ts + a, k * Ts + b), x, method="DOP853", rtol=1e-12,
                            atol=1e-16)
            x = sol.y[:, -1]
            times.append(k * Ts + b)
            states.append(x.copy())
        u_old = u_new
    return np.array(times), np.array(states)


def test_simulator_matches_solve_ivp_with_a_hand_written_controller():
    """The simulator against scipy's adaptive integrator with the held command written out
    (1 kHz, compute delay 0.4 ms, backward-difference Kd, a step force): the states at the
    command changes agree to 1e-8 of their range (solve_ivp at rtol 1e-12 over 100 periods
    of a loop whose fastest mode is ~1e3 rad/s; the simulator is exact for the step)."""
    Ts, tc, F = 1e-3, 4e-4, 1.0
    eff = Effector().with_controller(DigitalController(Ts, compute_delay=tc))
    sim = simulate_sampled(eff, np.array([0.0, 0.0, F]), 0.1, gains=EFF_GAINS, points=10)
    t_ref, x_ref = _hand_controller_run(Ts, tc, 0.1, F)
    idx = [int(np.argmin(np.abs(sim.t - t))) for t in t_ref]
    assert np.max(np.abs(sim.t[idx] - t_ref)) < 1e-12
    scale = np.max(np.abs(x_ref), axis=0) + 1e-300
    assert np.max(np.abs(sim.x[idx] - x_ref) / scale) < 1e-8


def test_simulator_samples_match_python_control_c2d():
    """Without a computation delay the samples follow python-control's ZOH discretization
    of (A, [Bu, Bw]) with the law added by hand (1e-10 relative: c2d's expm)."""
    control = pytest.importorskip("control")
    Ts, F = 5e-4, 1.0
    p = Effector().loop_plant()
    sysd = control.c2d(control.ss(p.A, np.hstack([p.Bu, p.Bw]), np.eye(p.A.shape[0]),
                                  0.0), Ts, "zoh")
    Ad, Bd = np.asarray(sysd.A), np.asarray(sysd.B)
    x, xp = np.zeros(p.A.shape[0]), np.zeros(p.A.shape[0])
    ref = [x]
    for _ in range(200):
        y, yp = p.Cy @ x, p.Cy @ xp
        u = -EFF_GAINS["Kp"] * y[2] - EFF_GAINS["Kd"] * (y[2] - yp[2]) / Ts
        xp, x = x, Ad @ x + Bd @ np.array([u, 0.0, 0.0, F])
        ref.append(x)
    ref = np.array(ref)
    eff = Effector().with_controller(DigitalController(Ts))
    sim = simulate_sampled(eff, np.array([0.0, 0.0, F]), 200 * Ts, gains=EFF_GAINS, points=4)
    got = sim.samples[:, :p.A.shape[0]]
    scale = np.max(np.abs(ref), axis=0) + 1e-300
    assert np.max(np.abs(got - ref) / scale) < 1e-10


def test_slew_drag_and_mass_match_the_time_simulation():
    """The effector at 1 kHz (Kp = 1e4 V/m, Kd = 20 V·s/m): b_fs and m_fs from the Cauchy
    coefficients of the fundamental impedance against a simulation pushed by F = cos ω0 t +
    cos 2ω0 t (ω0 = 2π·2 rad/s), each fundamental projected out after the transients
    (slowest pole −16.5 rad/s: e^{−16.5·1.5} = 2e-11), ``Z = 1/Y``. Richardson in ω removes
    the c3 (c4) term: the remainder 4|c5| ω0⁴ / b is ~1e-7. The simulator holds the cosine
    linearly between its 32 grid points per period: (ω h)² / 12 = 1e-8 of Y at 2ω0 (measured:
    it falls 4x per halving of h), seen through Im Z / |Z| = 0.03 for b and the Re Z deficit
    m ω0² / k = 0.009 for m: 1e-6 at most, so 1e-5. The
    sampled values differ from the continuous ones by 18 % (b) and 2 % (m)."""
    Ts = 1e-3
    eff = Effector().with_controller(DigitalController(Ts))
    w0 = 2 * np.pi * 2.0
    sim = simulate_sampled(
        eff, lambda t: np.stack([0 * t, 0 * t, np.cos(w0 * t) + np.cos(2 * w0 * t)], -1),
        2.5, gains=EFF_GAINS, points=32)
    x5 = sim.output("x5")
    Z = [1.0 / (2 * _project(sim.t, x5, w, 1.5, 2.5)) for w in (w0, 2 * w0)]
    k = static_contact(eff, EFF_GAINS).stiffness
    b1, b2 = (z.imag / w for z, w in zip(Z, (w0, 2 * w0)))
    m1, m2 = ((k - z.real) / w**2 for z, w in zip(Z, (w0, 2 * w0)))
    b_sim, m_sim = (4 * b1 - b2) / 3, (4 * m1 - m2) / 3
    fs = free_space_impedance(eff, EFF_GAINS)
    assert b_sim == pytest.approx(fs.drag, rel=1e-5)
    assert m_sim == pytest.approx(fs.mass, rel=1e-5)
    cont = free_space_impedance(Effector(), EFF_GAINS)
    assert abs(fs.drag - cont.drag) > 0.1 * cont.drag  # the test tells them apart


def test_frequency_response_matches_a_long_sinusoid_simulation():
    """The design problem's teleoperator at 1 kHz (2 ms delay = 2 samples): the fundamental
    x_h and x_e per unit F_h at ω = 2π·2 rad/s (Z = 1/Y and h21 = −x_e/x_h) against a 14 s
    simulation projected over its last 4 s (slowest pole −2.7 rad/s: e^{−27} = 2e-12 left of
    the start): 1e-6 relative (the projection's trapezoid on the kinks of the held command)."""
    dig = TELEOP.with_controller(DigitalController(1e-3))
    w = 2 * np.pi * 2.0
    sim = simulate_sampled(dig, lambda t: np.stack([np.cos(w * t), 0 * t], -1), 14.0,
                           gains=DESIGN, points=10)
    yh = 2 * _project(sim.t, sim.output("x_h"), w, 10.0, 14.0)
    ye = 2 * _project(sim.t, sim.output("x_e"), w, 10.0, 14.0)
    h = hybrid_response(dig, DESIGN, omega=[w])
    assert abs(h.Z[0] - 1 / yh) < 1e-6 * abs(h.Z[0])
    assert abs(h.h21[0] - (-ye / yh)) < 1e-6 * abs(h.h21[0])
    G = R.fundamental_response(dig, 1j * w, DESIGN)[0]
    assert abs(G[0, 0] - yh) < 1e-6 * abs(yh)


def test_hybrid_default_grid_ends_at_nyquist():
    """The default frequency grid stops at the Nyquist frequency π/Ts."""
    h = hybrid_response(TELEOP.with_controller(DigitalController(1e-3)), DESIGN)
    assert h.omega[-1] == pytest.approx(np.pi / 1e-3, rel=1e-12)
