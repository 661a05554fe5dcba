"""The digital controller and the exact sampled-data loop (models/digital.py).

The reference for the discretization is independent of it: the continuous plant integrated by
scipy's ``solve_ivp`` between events, with the control law run as the model says in words
(samples at ``t_k``; each command part computed from them arrives at ``t_k + τc`` or
``t_k + τc + T`` and is held), an event queue rather than matrices.
"""

from __future__ import annotations

import heapq

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from teleop_design import DigitalController, Effector, Teleoperator
from teleop_design.errors import RequestError
from teleop_design.models.digital import to_s


def _reference_samples(plant, gains, controller, steps, x0):
    """Plant states at ``t_0 .. t_steps`` from an event-driven simulation of the law."""
    Ts, tc = controller.Ts, controller.compute_delay
    n, m = plant.Bu.shape
    groups = [(tc, plant.Cy, plant.Dyu)] + [
        (tc + d.tau, d.matrix, np.zeros_like(plant.Dyu)) for d in plant.Cy_delayed]
    K = sum(g * plant.structure[k] for k, g in gains.items())
    applied = [np.zeros(m) for _ in groups]  # each group's part now on the actuators
    prev = [None for _ in groups]  # each group's previous raw sample
    events: list[tuple[float, int, int, np.ndarray]] = []
    seq = 0
    x = np.array(x0, float)
    t = 0.0
    out = [x.copy()]
    for k in range(steps):
        tk = k * Ts
        u_minus = sum(applied)
        for i, (delay, C, Du) in enumerate(groups):
            y = C @ x + Du @ u_minus
            est = y.copy()
            for v, p in plant.velocity_rows.items():
                est[v] = (y[p] - (prev[i][p] if prev[i] is not None else 0.0)) / Ts
            prev[i] = y
            heapq.heappush(events, (tk + delay, seq, i, K @ est))
            seq += 1
        t_next = (k + 1) * Ts
        while True:  # apply every part arriving before t_next, integrating between
            t_ev = events[0][0] if events else np.inf
            stop = min(t_ev, t_next)
            if stop > t + 1e-15:
                u = sum(applied)
                sol = solve_ivp(lambda _t, z, u=u: plant.A @ z + plant.Bu @ u, (t, stop), x,
                                method="Radau", rtol=1e-11, atol=1e-14)
                x, t = sol.y[:, -1], stop
            if t_ev <= t_next - 1e-15 * Ts:
                _, _, i, part = heapq.heappop(events)
                applied[i] = part
            else:
                break
        out.append(x.copy())
    return np.array(out)


def _loop_samples(loop, x0, steps):
    N = loop.F.shape[0]
    xi = np.zeros(N)
    xi[: loop.n_plant] = x0
    F = loop.transition()
    out = [xi[: loop.n_plant].copy()]
    for _ in range(steps):
        xi = F @ xi
        out.append(xi[: loop.n_plant].copy())
    return np.array(out)


TELE_GAINS = {"master.Kp": 2e4, "slave.Kp": 2e4, "master.Kd": 30.0, "slave.Kd": 30.0,
              "slave.Kf": 0.5}


@pytest.mark.parametrize("tc_frac, T", [(0.0, 0.0), (0.37, 0.0), (1.0, 0.0), (0.25, 2.6e-3),
                                        (0.5, 3e-3)])
def test_teleoperator_samples_match_an_event_driven_simulation(tc_frac, T):
    Ts = 1e-3
    ctrl = DigitalController(Ts, compute_delay=tc_frac * Ts)
    system = Teleoperator().with_controller(ctrl)
    if T:
        system = system.with_delay(T)
    loop = system.sampled_loop(TELE_GAINS)
    plant = loop.plant
    rng = np.random.default_rng(3)
    x0 = 1e-3 * rng.standard_normal(loop.n_plant)
    steps = 12
    ref = _reference_samples(plant, TELE_GAINS, ctrl, steps, x0)
    got = _loop_samples(loop, x0, steps)
    # solve_ivp at rtol 1e-11 over 12 ms of a loop whose states differ by decades (currents,
    # positions): agreement to 1e-7 of each state's largest magnitude over the run is far
    # beyond any modelling slip (a sample late, a missing piece of a period: 1e-2 or more).
    scale = np.max(np.abs(ref), axis=0) + 1e-300
    assert np.max(np.abs(got - ref) / scale) < 1e-7


def test_effector_filtered_velocity_matches_its_recursion():
    """The filtered estimate is the first-order low-pass of the difference, unit DC gain."""
    Ts, wc = 1e-3, 300.0
    ctrl = DigitalController(Ts, velocity="filtered", velocity_cutoff=wc)
    loop = Effector(controller=ctrl).sampled_loop({"Kd": 20.0})
    a = np.exp(-wc * Ts)
    # DC gain of the estimate on a unit ramp: (1-a)/(1-a z^-1) * (1 - z^-1)/Ts on x_k = k Ts
    # settles to exactly 1 m/s; the loop's memory rows realize that recursion.
    prev = loop.states.index(next(s for s in loop.states if s.name == "controller.local.x3[k-1]"))
    filt = loop.states.index(next(s for s in loop.states if s.name.endswith("(filtered)")))
    F = loop.F.const
    assert F[filt, filt] == pytest.approx(a, rel=1e-15)
    assert F[filt, prev] == pytest.approx(-(1 - a) / Ts, rel=1e-14)


def test_poles_converge_to_the_continuous_loop_at_first_order():
    """A zero-order hold acts as a delay of Ts/2 at low frequency: the rightmost pole's error
    falls ten times for a ten times shorter period."""
    from teleop_design import spectrum

    g = {"Kp": 1e4, "Kd": 50.0}
    cont = spectrum(Effector(), g).spectral_abscissa
    errs = []
    for Ts in (1e-4, 1e-5, 1e-6):
        loop = Effector(controller=DigitalController(Ts)).sampled_loop(g)
        errs.append(abs(float(np.max(loop.poles().real)) - cont))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    # first order: ratio 10 up to the second-order term (Ts · |s| <= 4e-3 here: within 10 %)
    assert np.all(np.abs(ratios - 10) < 1.0), ratios


def test_whole_samples_and_fraction():
    c = DigitalController(1e-3, compute_delay=2.5e-4)
    assert c.samples(2.6e-3 + 2.5e-4) == (2, pytest.approx(8.5e-4, rel=1e-12))
    assert c.samples(3e-3) == (3, 0.0)
    assert c.samples(3e-3 * (1 - 1e-13)) == (3, 0.0)  # rounding snaps to the whole sample


@pytest.mark.parametrize("kw, key", [
    ({"Ts": 0.0}, "controller.Ts"),
    ({"Ts": 2.0}, "controller.Ts"),
    ({"Ts": 1e-3, "compute_delay": 2e-3}, "controller.compute_delay"),
    ({"Ts": 1e-3, "compute_delay": -1e-4}, "controller.compute_delay"),
    ({"Ts": 1e-3, "velocity": "tacho"}, "controller.velocity"),
    ({"Ts": 1e-3, "velocity": "filtered"}, "controller.velocity_cutoff"),
    ({"Ts": 1e-3, "velocity_cutoff": 10.0}, "controller.velocity_cutoff"),
    ({"Ts": float("nan")}, "controller.Ts"),
])
def test_bad_controller_names_the_field(kw, key):
    with pytest.raises(RequestError) as info:
        DigitalController(**kw)
    assert info.value.key == key


def test_continuous_analysis_refuses_a_digital_system():
    from teleop_design.models import as_loop

    with pytest.raises(RequestError) as info:
        as_loop(Effector(controller=DigitalController(1e-3)), {"Kp": 1.0})
    assert info.value.key == "controller"


def test_to_s_maps_the_unit_circle_to_the_axis():
    Ts = 1e-3
    z = np.array([np.exp(1j * 0.3), 0.5, 0.0])
    s = to_s(z, Ts)
    assert s[0] == -np.inf
    assert s[1].real == pytest.approx(np.log(0.5) / Ts, rel=1e-15)
    assert s[2].real == pytest.approx(0.0, abs=1e-12)
    assert s[2].imag == pytest.approx(300.0, rel=1e-14)
