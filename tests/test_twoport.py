"""Hannaford's hybrid matrix and Llewellyn's test against closed forms and brute force.

Closed form (two second-order effectors, model.md §1–2, Kf = 0): per side
``P(s) = Mt s² + Bt s + K5`` and ``Q_i(s) = c Sp (Kp_i + Kd_i s)`` (``c = Km G / R``, N/V). The
master obeys ``P x_m = Q_m (x_s − x_m) + F_h``, the slave ``P x_s = Q_s (x_m − x_s) + F_e``, and
the force the slave applies to the environment is ``F_env = −F_e``. Then, with
``[F_h, −v_e]ᵀ = H [v_h, F_env]ᵀ`` and ``v = s x``::

    F_env = 0:  x_s = Q_s x_m / (P + Q_s)      ->  h11 = (P + Q_m P / (P + Q_s)) / s,
                                                   h21 = −Q_s / (P + Q_s)
    x_m = 0:    x_s = −F_env / (P + Q_s)       ->  h12 = Q_m / (P + Q_s),
                F_h = −Q_m x_s                     h22 = s / (P + Q_s)

The independent numerical route is the reference model of ``conftest.py`` (python-control,
built without the library) and its admittance ``[x_h, x_e]ᵀ = G [F_h, F_e]ᵀ``, from which
``h11 = 1/(s G_hh)``, ``h12 = G_he/G_hh``, ``h21 = −G_eh/G_hh`` and
``h22 = s (G_ee − G_eh G_he / G_hh)``: a different algorithm (admittance inversion) on a
different implementation of the model.
"""

from __future__ import annotations

import numpy as np
import pytest

from teleop_design.analysis.poles import spectrum
from teleop_design.analysis.twoport import frequency_range, hybrid_response, llewellyn
from teleop_design.errors import RequestError
from teleop_design.models import Channel, Effector, Teleoperator
from teleop_design.params import preset


def _c(p):
    return p.Km * p.G / p.R


def _closed_form(p, g, s):
    Mt = p.Jm * p.G**2 + p.M3 + p.M5 + p.M6
    Bt = p.Bm * p.G**2 + p.B5 + p.B6 + (p.Km * p.G) ** 2 / p.R
    P = Mt * s**2 + Bt * s + p.K5
    Qm = _c(p) * p.Sp * (g.get("master.Kp", 0.0) + g.get("master.Kd", 0.0) * s)
    Qs = _c(p) * p.Sp * (g.get("slave.Kp", 0.0) + g.get("slave.Kd", 0.0) * s)
    return (P + Qm * P / (P + Qs)) / s, Qm / (P + Qs), -Qs / (P + Qs), s / (P + Qs)


@pytest.mark.parametrize(
    "gains",
    [{"master.Kp": 1e4, "slave.Kp": 1e4},
     {"master.Kp": 6e3, "slave.Kp": 1.3e4, "master.Kd": 25.0, "slave.Kd": 8.0}],
)
def test_hybrid_matrix_order2_closed_form(gains):
    p = preset().replace(Sp=1.2)
    w = np.geomspace(0.05, 5e4, 41)
    hr = hybrid_response(Teleoperator(p, p, 2, 2), gains, w)
    ref = _closed_form(p, gains, 1j * w)
    for got, want in zip((hr.h11, hr.h12, hr.h21, hr.h22), ref):
        np.testing.assert_allclose(got, want, rtol=1e-9)
    np.testing.assert_allclose(hr.Z, 1j * w * ref[0], rtol=1e-9)
    # Signs: forces reflect positively, the slave follows the master (ideal [[0, 1], [-1, 0]]).
    assert hr.h12[0].real > 0 and hr.h21[0].real < 0
    assert hr.H.shape == (w.size, 2, 2)
    np.testing.assert_array_equal(hr.H[:, 0, 1], hr.h12)


def _admittance_hybrid(sys, w):
    """H from the reference model's position admittance at s = jω, batched numpy solves."""
    ins, outs = list(sys.input_labels), list(sys.output_labels)
    i_h, i_e = ins.index("F_h"), ins.index("F_e")
    o_h, o_e = outs.index("m_x5"), outs.index("s_x5")
    n = sys.A.shape[0]
    s = 1j * w
    X = np.linalg.solve(
        s[:, None, None] * np.eye(n)[None] - sys.A[None],
        np.broadcast_to(sys.B[:, [i_h, i_e]].astype(complex), (w.size, n, 2)),
    )
    G = sys.C[[o_h, o_e]][None] @ X + sys.D[np.ix_([o_h, o_e], [i_h, i_e])][None]
    ghh, ghe, geh, gee = G[:, 0, 0], G[:, 0, 1], G[:, 1, 0], G[:, 1, 1]
    return 1 / (s * ghh), ghe / ghh, -geh / ghh, s * (gee - geh * ghe / ghh)


CASES = [
    dict(id="paper", gains={"master.Kp": 1e4, "slave.Kp": 1e4}, lag=0.0, orders=(5, 5)),
    dict(id="lag", gains={"master.Kp": 2e3, "slave.Kp": 2e3}, lag=1e-3, orders=(5, 5)),
    dict(id="Kf-Kd", gains={"master.Kp": 8e3, "slave.Kp": 1e4, "master.Kf": 0.02,
                            "slave.Kf": 0.01, "slave.Kd": 10.0}, lag=0.0, orders=(5, 5)),
    dict(id="5+2", gains={"master.Kp": 5e3, "slave.Kp": 5e3, "slave.Kf": 0.01}, lag=0.0,
         orders=(5, 2)),
    # stable loops that are not absolutely stable (found by a random search over gains)
    dict(id="fails-Re-h11", gains={"master.Kp": 1e3, "slave.Kp": 2.7e3, "slave.Kf": 0.02,
                                   "master.Kd": 30.0}, lag=0.0, orders=(5, 5)),
    dict(id="fails-eta", gains={"master.Kp": 1.5e4, "slave.Kp": 1e3, "slave.Kf": 0.0375,
                                "slave.Kd": 30.0}, lag=1e-3, orders=(5, 5)),
]


def _systems(ref, case):
    p = preset()
    ch = ("lag", case["lag"]) if case["lag"] else ("none",)
    sys = ref.teleop_loop(p, p, case["orders"], case["gains"], to_slave=ch, to_master=ch)
    chan = Channel("lag", case["lag"]) if case["lag"] else Channel()
    return sys, Teleoperator(p, p, *case["orders"], to_slave=chan, to_master=chan)


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_hybrid_matrix_against_reference_admittance(ref, case):
    """Agreement to 1e-7 relative from 0.1 to 3e3 rad/s (the model's dynamics; above them the
    off-diagonal terms fall as ω^-6 and both routes lose relative digits)."""
    sys, t = _systems(ref, case)
    w = np.geomspace(0.1, 3e3, 60)
    hr = hybrid_response(t, case["gains"], w)
    for got, want in zip((hr.h11, hr.h12, hr.h21, hr.h22), _admittance_hybrid(sys, w)):
        np.testing.assert_allclose(got, want, rtol=1e-7)


def test_hybrid_matrix_exact_delay_against_pade():
    """e^(−jωT) evaluated exactly against a Padé [10/10] channel, where ωT <= 1 (the Padé error
    is then below 1e-15): 1e-9 relative."""
    T = 1e-3
    g = {"master.Kp": 2e3, "slave.Kp": 2e3}
    w = np.geomspace(0.1, 1.0 / T, 30)
    a = hybrid_response(Teleoperator(to_slave=Channel("delay", T), to_master=Channel("delay", T)), g, w)
    b = hybrid_response(Teleoperator(to_slave=Channel("pade", T, 10), to_master=Channel("pade", T, 10)), g, w)
    for x, y in zip((a.h11, a.h12, a.h21, a.h22), (b.h11, b.h12, b.h21, b.h22)):
        np.testing.assert_allclose(x, y, rtol=1e-9)


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_llewellyn_against_brute_force_sweep(ref, case):
    """The conditions on 200 000 log-spaced frequencies of the reference model over the same
    range: the same verdict; the library's refined minima are not above the sweep's (up to
    1e-9 of the magnitudes involved) and within 1e-3 relative of them (the sweep's resolution)."""
    sys, t = _systems(ref, case)
    res = llewellyn(t, case["gains"])
    lo, hi = res.omega_range
    w = np.geomspace(lo, hi, 200_000)
    h11, h12, h21, h22 = _admittance_hybrid(sys, w)
    p = h12 * h21
    prod = 2 * h11.real * h22.real - p.real - np.abs(p)
    scale = 2 * np.abs(h11.real * h22.real) + np.abs(p)
    brute = {
        "re_h11": (h11.real, np.abs(h11)), "re_h22": (h22.real, np.abs(h22)),
        "product": (prod, scale),
    }
    ok = True
    for name, (vals, mag) in brute.items():
        i = int(np.argmin(vals))
        got = getattr(res, name)
        tol = 1e-9 * mag[i]
        assert got.value <= vals[i] + tol + 1e-6 * abs(vals[i]), name
        assert got.value == pytest.approx(vals[i], rel=1e-3, abs=10 * tol), name
        ok &= bool(vals[i] >= -tol)
    assert res.holds == (ok and res.clamped_stable is not False)
    # eta is the product condition normalised: eta − 1 = product / |h12 h21|
    if res.eta is not None:
        nz = np.abs(p) > 0
        eta = 1 + prod[nz] / np.abs(p[nz])
        assert res.eta.value == pytest.approx(np.min(eta), rel=1e-3)


def test_llewellyn_verdicts():
    """The paper's gains hold Llewellyn's conditions (η → 1 from above at low frequency). Two
    stable loops do not: one feels active to the operator (Re h11 < 0 near the actuator/load
    mode), one passes both real-part conditions and fails only η >= 1."""
    ok = llewellyn(Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1e4})
    assert ok.holds and ok.clamped_stable and ok.eta.value >= 1.0
    c1, c2 = CASES[-2], CASES[-1]
    a = llewellyn(Teleoperator(), c1["gains"])
    assert spectrum(Teleoperator().closed_loop(c1["gains"])).stable
    assert not a.holds and a.re_h11.value < 0 and a.worst_value < 1.0
    lag = Teleoperator(to_slave=Channel("lag", c2["lag"]), to_master=Channel("lag", c2["lag"]))
    assert spectrum(lag.closed_loop(c2["gains"])).stable
    b = llewellyn(lag, c2["gains"])
    assert not b.holds and b.re_h11.value > 0 and b.re_h22.value > 0 and b.eta.value < 1.0
    assert b.product.value < 0


def test_clamped_poles_are_the_slave_effector_poles(ref):
    """With an order-2 master, clamping the handle clamps the whole master (x3 = x5 = 0), so
    the slave sees x_d = 0: the two-port's own poles are the slave effector's closed-loop poles
    (reference model, numpy eigenvalues). A slave gain above the effector's limit (32805 V/m,
    paper §4.1) makes them unstable, and the precondition fails."""
    p = preset()
    for kps, stable in ((1e4, True), (3.4e4, False)):
        g = {"master.Kp": 1e4, "slave.Kp": kps}
        res = llewellyn(Teleoperator(p, p, 2, 5), g)
        eff = ref.effector_loop(p, 5, {"Kp": kps})
        want = np.max(np.linalg.eigvals(eff.A).real)
        assert res.clamped_abscissa == pytest.approx(want, rel=1e-8)
        assert res.clamped_stable is stable
        if not stable:
            assert not res.holds


def test_frequency_range_ignores_a_drift_pole():
    """K5 = 0 on both sides: the whole teleoperator drifts (a pole at s = 0); the range still
    starts a hundredth below the slowest moving pole (1e-2 of 2.65 rad/s here, not ~1e-14)."""
    p = preset().replace(K5=0.0)
    lo, hi = frequency_range(Teleoperator(p, p).closed_loop({"master.Kp": 1e4, "slave.Kp": 1e4}))
    assert 1e-3 < lo < 1.0 and hi > 1e5


def test_errors():
    with pytest.raises(RequestError, match="teleoperator"):
        hybrid_response(Effector(), {"Kp": 1e4})
    with pytest.raises(RequestError, match="positive"):
        hybrid_response(Teleoperator(), {}, [-1.0, 2.0])
    with pytest.raises(RequestError, match="omega_range"):
        llewellyn(Teleoperator(), {}, omega_range=(10.0, 1.0))


def test_impedance_figure(tmp_path):
    from teleop_design.plots.bode import plot_impedance

    fig = plot_impedance(hybrid_response(Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1e4}))
    assert len(fig.axes) == 10
    # h12 and h21 carry their ideal magnitude 1 as a dashed line
    for ax in (fig.axes[2], fig.axes[3]):
        assert any(np.allclose(line.get_ydata(), 1.0) for line in ax.get_lines()[1:])
    out = tmp_path / "bode.png"
    fig.savefig(out, dpi=40)
    assert out.stat().st_size > 0


# --------------------------------------------------------------------------- issue 7


def test_pencil_eigenvalues_at_infinity_are_dropped_by_their_beta():
    """M − λN with N = diag(1, 1, 0): one infinite eigenvalue. Perturbing N's zero by 1e-17
    (rounding size, as QZ leaves it on some BLAS kernels) gives a "finite" eigenvalue near
    1e17 that isfinite keeps; finite_eigvals drops it (|β| below 100·n·ε·‖N‖) and keeps the
    true ones, the roots of det = 0 worked by hand: M = [[2, 1, 0], [0, 3, 1], [0, 1, 1]]
    has det(M − λN) = (2 − λ)((3 − λ)·1 − 1) = (2 − λ)(2 − λ): λ = 2 twice."""
    from teleop_design.analysis.poles import finite_eigvals

    M = np.array([[2.0, 1.0, 0.0], [0.0, 3.0, 1.0], [0.0, 1.0, 1.0]])
    for eps in (0.0, 1e-17):
        N = np.diag([1.0, 1.0, eps])
        z = finite_eigvals(M, N)
        assert z.size == 2
        assert np.allclose(z, 2.0, atol=1e-7)  # a double root: error ~ sqrt(ε)


def test_hybrid_poles_have_no_spurious_infinite_pole():
    """The force bandwidth's frequency range comes from these poles: a spurious 6e17 rad/s
    pole (OpenBLAS Sandybridge) made it start at 6e15 rad/s and the bandwidth come out as
    6e15 rad/s in test_criteria's similarity test. The clamped system's finite poles here are
    those of the original coordinates (a similarity changes none), all below 1e4 rad/s; the
    transformed loop must give the same count and the same largest magnitude (1e-6 relative:
    eigenvalues of a balanced pencil of condition near 1e2)."""
    import scipy.linalg as sla

    from teleop_design.analysis.twoport import _hybrid_problem

    rng = np.random.default_rng(7)
    t = Teleoperator()
    loop = t.closed_loop({"master.Kp": 4e3, "slave.Kp": 5e3, "master.Kf": 0.01, "slave.Kd": 5.0})
    n = loop.E.shape[0]
    _, (d, _) = sla.matrix_balance(loop.realize().A, permute=False, separate=True)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    S = np.exp(rng.uniform(np.log(1e-2), np.log(1e2), n))  # a change of units per state
    T = np.diag(d) @ Q @ np.diag(S)
    Ti = np.linalg.inv(T)
    from teleop_design.models import Affine, ClosedLoop

    def sim(a, left, right):
        def f(M):
            return (Ti @ M if left else M) @ (T if right else np.eye(M.shape[1]))
        return Affine(f(a.const), {k: f(v) for k, v in a.terms.items()})

    other = ClosedLoop(loop.E, sim(loop.A, True, True), sim(loop.B, True, False),
                       sim(loop.C, False, True), loop.D, (), loop.gains, loop.states,
                       loop.inputs, loop.outputs, loop.n_dynamic)
    p0, p1 = _hybrid_problem(loop).poles(), _hybrid_problem(other).poles()
    assert p0.size == p1.size and np.max(np.abs(p0)) < 1e4
    assert np.max(np.abs(p1)) == pytest.approx(np.max(np.abs(p0)), rel=1e-6)


# --------------------------------------------------------------------------- the one builder


def test_lowfreq_builder_at_the_gains_is_the_port_problems_matrix():
    """``lowfreq.bordered`` (affine in the gains, the loop's own form) at the loop's gains is
    the matrix ``port_problem`` solves (built from the realized loop) where the loop is in
    standard form: the same blocks of the same sums, so equal to the last bit."""
    from teleop_design.analysis.lowfreq import bordered
    from teleop_design.analysis.twoport import port_problem

    t = Teleoperator(to_slave=Channel("delay", 0.002), to_master=Channel("delay", 0.003))
    g = {"master.Kp": 1.2e4, "slave.Kp": 0.9e4, "master.Kf": 0.02, "slave.Kd": 4.0}
    loop = t.closed_loop(g)
    prob = port_problem(loop, free=("F_h", "F_e"), prescribed=("x_h", "x_e"),
                        cases=({"x_h": 1.0},))
    want = [K.const for K in prob.bordered().series(4)]
    got = [K.at(g) for K in bordered(loop, ("F_h", "F_e"), ("x_h", "x_e")).series(4)]
    assert len(loop.delayed) == 2
    for a, b in zip(got, want):
        assert np.array_equal(a, b)


def test_lowfreq_builder_on_a_descriptor_loop_gives_the_realized_series():
    """An order-2 effector with force feedback keeps its control algebraic (``E``
    singular): the bordered series in that form (what the batch evaluator and the nlp solve)
    gives the free-space impedance series of the realized loop (the criteria's route, the
    algebraic part eliminated first). Both are exact; Skeel's condition of the unbalanced
    K(0) is 3e4 here, so ε·3e4 ≈ 7e-12 bounds each route's relative error: 1e-11 is used."""
    import scipy.linalg as sla

    from teleop_design.analysis.criteria import free_space_impedance
    from teleop_design.analysis.lowfreq import bordered

    g = {"Kp": 1e4, "Kf": 0.5, "Kd": 5.0}
    loop = Effector(order=2).closed_loop(g)
    assert loop.descriptor
    K0, K1, K2 = (K.at(g) for K in bordered(loop, ("F_ext",), ("x5",)).series(3))
    n = loop.E.shape[0]
    r = np.zeros(n + 1)
    r[n] = 1.0
    y0 = sla.solve(K0, r)
    y1 = -sla.solve(K0, K1 @ y0)
    y2 = -sla.solve(K0, K1 @ y1 + K2 @ y0)
    want = free_space_impedance(loop).coefficients[:3]
    assert [y0[n], y1[n], y2[n]] == pytest.approx(list(want), rel=1e-11, abs=1e-11 * abs(want[0]))
