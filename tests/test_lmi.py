"""LMI certificates (teleop_design.analysis.lmi) against closed forms and independent routes.

Independent routes used here: eigenvalues from LAPACK (decay rate), dense frequency sweeps
refined by bounded Brent minimization and python-control's Hamiltonian bisection (H∞ norm,
min Re G), and a frequency sweep of the exact characteristic equation of the delay system
(delay margin). Tolerances are stated at each check.
"""

from __future__ import annotations

import math

import cvxpy
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from teleop_design.analysis import lmi
from teleop_design.analysis.lmi import CertStatus
from teleop_design.errors import RequestError
from teleop_design.models.channel import Channel
from teleop_design.models.system import Teleoperator

KP = {"master.Kp": 1e4, "slave.Kp": 1e4}
"""The brief's gains, V/m: stable, about a third of the paper's effector limit (§4.1)."""
LAG_T = 1e-4
"""Lag time constant, s, for the 12th-order loop (paper §5 leaves T unstated; 1e-4 s keeps
the loop stable at Kp = 1e4 V/m, which 1e-3 s does not)."""
POSITION_ERROR = [{"master.x3": 1.0, "slave.x3": -1.0}]


# --------------------------------------------------------------------------- independent routes


def response(A, B, C, D, w):
    return C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D


def sweep_extreme(f, A, n=4000):
    """Max of ``f(ω)`` over a log grid spanning the poles, refined by bounded Brent."""
    mags = np.abs(np.linalg.eigvals(A))
    ws = np.logspace(np.log10(mags.min()) - 2, np.log10(mags.max()) + 2, n)
    vals = np.array([f(w) for w in ws])
    best = max(f(0.0), vals.max())
    for k in np.argsort(vals)[-4:]:
        lo, hi = ws[max(k - 1, 0)], ws[min(k + 1, n - 1)]
        res = minimize_scalar(lambda lw: -f(10.0**lw), bounds=(np.log10(lo), np.log10(hi)),
                              method="bounded", options={"xatol": 1e-13})
        best = max(best, -res.fun)
    return best


def hinf_sweep(A, B, C, D):
    return sweep_extreme(lambda w: np.linalg.svd(response(A, B, C, D, w), compute_uv=False)[0], A)


def min_re_sweep(A, B, C, D):
    return -sweep_extreme(lambda w: -response(A, B, C, D, w)[0, 0].real, A)


def exact_delay_margin(A, A_d, n_theta=3000):
    """Smallest destabilizing delay of ``x' = A x + A_d x(t − τ)`` (frequency sweeping).

    A characteristic root ``jω`` at delay ``τ`` makes ``jω`` an eigenvalue of
    ``A + A_d e^(−jθ)``, ``θ = ωτ``; sweep ``θ`` over ``(0, 2π]``, find where the number of
    eigenvalues in the right half plane changes, and take ``τ = θ/ω`` for ``ω > 0`` (Gu,
    Kharitonov & Chen, Stability of Time-Delay Systems, 2003, ch. 2). Assumes ``A + A_d`` is
    Hurwitz (stable at zero delay).
    """
    def count(th):
        return int(np.sum(np.linalg.eigvals(A + A_d * np.exp(-1j * th)).real > 0))

    thetas = np.linspace(1e-9, 2 * np.pi, n_theta)
    taus = []
    c0 = count(thetas[0])
    for a, b in zip(thetas[:-1], thetas[1:]):
        cb = count(b)
        if cb != c0:
            lo, hi = a, b
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if count(mid) == c0:
                    lo = mid
                else:
                    hi = mid
            ev = np.linalg.eigvals(A + A_d * np.exp(-1j * lo))
            lam = ev[np.argmin(np.abs(ev.real))]
            if lam.imag > 0:
                taus.append(lo / lam.imag)
        c0 = cb
    return min(taus)


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def loops():
    lag = Channel("lag", LAG_T)
    return {
        "10-state": Teleoperator().closed_loop(KP),
        "12-state lag": Teleoperator(to_slave=lag, to_master=lag).closed_loop(KP),
    }


# --------------------------------------------------------------------------- decay rate

# Upper triangular, so its eigenvalues −1 and −2 are its diagonal; far from normal.
A_TRI = np.array([[-1.0, 10.0], [0.0, -2.0]])


def test_decay_certificate_holds_and_fails_where_lyapunov_says():
    good = lmi.decay_rate_certificate(A_TRI, 0.9)
    assert good.status is CertStatus.CERTIFIED
    assert good.solver == lmi.LYAPUNOV and good.check.passed
    P = good.P
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.linalg.eigvalsh(A_TRI.T @ P + P @ A_TRI + 1.8 * P).max() < 0
    # For the eigenvector v of −1: vᵀ(AᵀP + PA + 2αP)v = 2(α − 1) vᵀPv > 0 when α > 1,
    # so no P exists at α = 1.1.
    bad = lmi.decay_rate_certificate(A_TRI, 1.1)
    assert bad.status is CertStatus.INFEASIBLE
    assert bad.P is None


def test_max_decay_rate_small_case():
    r = lmi.max_decay_rate(A_TRI, rtol=1e-5)
    assert r.status is CertStatus.CERTIFIED
    assert r.alpha <= 1.0 + 1e-12  # a certified rate beyond −max Re λ = 1 would be false
    assert 1.0 - r.alpha <= 1e-5  # rtol: at most rtol (relative) below the exact rate
    assert r.exact == pytest.approx(1.0, rel=1e-12)
    P = r.certificate.P  # the certificate itself, checked here in float64
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.linalg.eigvalsh(A_TRI.T @ P + P @ A_TRI + 2 * r.alpha * P).max() < 0


def test_max_decay_rate_sdp_fallback(monkeypatch):
    """Where the Lyapunov equation gives no certificate, the SDP bisection still certifies a
    rate at most the exact one, within its bracket (rtol relative, or 10 × the solver's tol)."""
    monkeypatch.setattr(lmi.decay, "_lyapunov_decay", lambda Ah, a: None)
    r = lmi.max_decay_rate(A_TRI, rtol=1e-4)
    assert r.status is CertStatus.CERTIFIED and r.n_solves > 1
    assert r.certificate.solver == "CLARABEL" and "bisection" in r.message
    assert r.alpha <= 1.0 + 1e-12
    assert r.alpha <= r.alpha_rejected
    # The bracket's width is 1e-4/2 relative; a rejection near the optimum (an inaccurate
    # solve) may only lower alpha, so the check is one-sided beyond it: within 1e-2.
    assert r.alpha > 0.99


@pytest.mark.parametrize("name", ["10-state", "12-state lag"])
def test_decay_rate_teleoperator_matches_spectral_abscissa(loops, name):
    A = loops[name].realize().A
    assert A.shape[0] == (10 if name == "10-state" else 12)
    Ab, _ = sla.matrix_balance(A, permute=False)
    exact = -np.linalg.eigvals(Ab).real.max()  # LAPACK QR, independent of the LMI
    assert exact > 0
    r = lmi.loop_decay_rate(loops[name])
    assert r.status is CertStatus.CERTIFIED
    assert r.alpha <= exact * (1 + 1e-9)
    assert abs(r.alpha - exact) / exact < 1e-3
    assert r.certificate.scaling.condition > 1e3  # the scaling was needed: mixed units


def test_decay_certificate_back_transform(loops):
    """The returned P (original coordinates) satisfies the LMI after the reported scaling."""
    A = loops["10-state"].realize().A
    alpha = 2.0  # 1/s, below the exact 2.654 of this loop
    c = lmi.decay_rate_certificate(A, alpha)
    assert c.status is CertStatus.CERTIFIED
    T, w0 = c.scaling.state, c.scaling.omega0
    Ah = (A * T[None, :]) / T[:, None] / w0
    Ph = c.P * T[:, None] * T[None, :]
    assert np.linalg.eigvalsh(Ph).min() > 0
    assert np.linalg.eigvalsh(Ah.T @ Ph + Ph @ Ah + 2 * alpha / w0 * Ph).max() < 0


# --------------------------------------------------------------------------- H∞ norm


def test_hinf_second_order_resonance_peak():
    # G = ωn²/(s² + 2ζωn s + ωn²): peak 1/(2ζ√(1 − ζ²)) for ζ < 1/√2 (Ogata, Modern Control
    # Engineering, resonant peak M_r). ωn = 1000 rad/s exercises the time scaling.
    zeta, wn = 0.1, 1000.0
    A = np.array([[0.0, 1.0], [-wn**2, -2 * zeta * wn]])
    B = np.array([[0.0], [wn**2]])
    C = np.array([[1.0, 0.0]])
    D = np.zeros((1, 1))
    exact = 1 / (2 * zeta * math.sqrt(1 - zeta**2))
    h = lmi.hinf_norm(A, B, C, D)
    assert h.status is CertStatus.CERTIFIED
    assert h.gamma >= exact * (1 - 1e-9)  # certified upper bound
    assert h.gamma == pytest.approx(exact, rel=1e-4)
    assert h.gamma_lower <= exact * (1 + 1e-12)


def test_hinf_random_mimo_against_python_control():
    import control

    rng = np.random.default_rng(7)
    n, m, p = 6, 2, 2  # python-control 0.10's scipy route needs as many inputs as outputs
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
    B, C, D = rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))
    ref = control.system_norm(control.ss(A, B, C, D), p="inf", tol=1e-9, method="scipy")
    h = lmi.hinf_norm(A, B, C, D)
    assert h.status is CertStatus.CERTIFIED
    assert h.gamma == pytest.approx(ref, rel=1e-4)


@pytest.mark.parametrize("name", ["10-state", "12-state lag"])
def test_hinf_teleoperator_position_error(loops, name):
    """F_h (N) to master.x3 − slave.x3 (m): the LMI against a frequency sweep, 1e-4 relative."""
    loop = loops[name]
    A, B, C, D = lmi.loop_ports(loop, ["F_h"], POSITION_ERROR)
    out = [s.name for s in loop.outputs]
    r = loop.realize()
    assert np.allclose(C, r.C[out.index("master.x3")] - r.C[out.index("slave.x3")])
    ref = hinf_sweep(A, B, C, D)
    h = lmi.loop_hinf_norm(loop, ["F_h"], POSITION_ERROR)
    assert h.status is CertStatus.CERTIFIED
    assert h.gamma == pytest.approx(ref, rel=1e-4)
    assert h.gamma >= ref * (1 - 1e-9)
    assert h.gamma_lower <= ref * (1 + 1e-9)


def test_hinf_invariant_under_units(loops):
    """Position error in mm instead of m: the norm scales by exactly 1000."""
    loop = loops["10-state"]
    m = lmi.loop_hinf_norm(loop, ["F_h"], POSITION_ERROR)
    mm = lmi.loop_hinf_norm(loop, ["F_h"], [{"master.x3": 1e3, "slave.x3": -1e3}])
    assert mm.gamma == pytest.approx(1e3 * m.gamma, rel=1e-5)


def test_decay_rate_invariant_under_state_units(loops):
    """A random diagonal change of state units leaves the certified decay rate unchanged.

    Reference: minus the spectral abscissa by LAPACK on the balanced matrix (balancing undoes
    the change of units). Its error is at most ``eps ‖A_bal‖ κ`` (first-order perturbation,
    ``κ = 1/|yᴴx|`` the condition of the slowest eigenvalue, from its left and right
    eigenvectors), times 10 for the QR iteration's constant. The certificate is at most
    ``rtol`` below the exact rate, never above it; so both rates lie in
    ``[exact (1 − rtol) − err, exact + err]``.
    """
    A = loops["10-state"].realize().A
    rng = np.random.default_rng(3)
    S = 10.0 ** rng.uniform(-3, 3, A.shape[0])
    A2 = (A * S[None, :]) / S[:, None]
    Ab, _ = sla.matrix_balance(A, permute=False)
    w, vl, vr = sla.eig(Ab, left=True, right=True)
    k = int(np.argmax(w.real))
    kappa = 1.0 / abs(vl[:, k].conj() @ vr[:, k])  # LAPACK normalizes both to unit length
    exact = -w[k].real
    err = 10 * np.finfo(float).eps * np.linalg.norm(Ab, 2) * kappa
    assert err < 1e-6 * exact  # well conditioned: the check below is a sharp one
    rtol = 1e-4
    for M in (A, A2):
        r = lmi.max_decay_rate(M, rtol=rtol)
        assert r.status is CertStatus.CERTIFIED
        assert exact * (1 - rtol) - err <= r.alpha <= exact + err
        assert r.exact == pytest.approx(exact, abs=err)


# --------------------------------------------------------------------------- passivity


def test_positive_real_closed_forms():
    # 1/(s + 1): Re G = 1/(1 + ω²) > 0, passive (index → 0 as ω → ∞).
    p = lmi.positive_real([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    assert p.status is CertStatus.CERTIFIED and p.passive
    assert p.index <= 1e-12 and p.index >= -p.tol
    # (s + 2)/(s + 1) = 1 + 1/(s + 1): Re G = 1 + 1/(1 + ω²), infimum 1 as ω → ∞.
    q = lmi.positive_real([[-1.0]], [[1.0]], [[1.0]], [[1.0]])
    assert q.status is CertStatus.CERTIFIED
    assert q.index <= 1.0 + 1e-9
    assert q.index == pytest.approx(1.0, rel=1e-4)


def test_not_positive_real_second_order():
    # G = 1/(s² + 0.2 s + 1): with u = ω² − 1, Re G = −u/(u² + 0.04 u + 0.04), smallest at
    # u = 0.2 (ω = √1.2): min Re G = −0.2/0.088 = −2.2727.
    A = np.array([[0.0, 1.0], [-1.0, -0.2]])
    B, C, D = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))
    exact = -0.2 / 0.088
    p = lmi.positive_real(A, B, C, D)
    assert p.status is CertStatus.INFEASIBLE and not p.passive
    assert p.index <= exact * (1 - 1e-9)  # a certified lower bound
    assert p.index == pytest.approx(exact, rel=1e-3)
    assert p.witness_frequency == pytest.approx(math.sqrt(1.2), rel=1e-4)
    assert response(A, B, C, D, p.witness_frequency)[0, 0].real == pytest.approx(
        p.witness_value, rel=1e-9
    )
    assert p.witness_value == pytest.approx(exact, rel=1e-6)


def test_operator_port_passive_with_position_position(loops):
    """v_h/F_h, slave in free space, Kp = 1e4 V/m both sides: passive (LMI and sweep agree)."""
    loop = loops["10-state"]
    ports = lmi.loop_ports(loop, ["F_h"], ["v_h"])
    assert min_re_sweep(*ports) > -1e-12  # m/(N·s); Re G(0) = 0 (spring to ground), so ≈ 0
    p = lmi.loop_passivity(loop)
    assert p.status is CertStatus.CERTIFIED
    assert -p.tol <= p.index <= 1e-12


def test_operator_port_active_with_negative_velocity_gain():
    """master.Kd = −2.5 V·s/m injects energy: stable, yet the handle is not passive."""
    loop = Teleoperator().closed_loop({**KP, "master.Kd": -2.5})
    ports = lmi.loop_ports(loop, ["F_h"], ["v_h"])
    assert np.linalg.eigvals(ports[0]).real.max() < 0  # stable
    ref = min_re_sweep(*ports)
    assert ref < 0
    p = lmi.loop_passivity(loop)
    assert p.status is CertStatus.INFEASIBLE
    assert p.index <= ref * (1 - 1e-9)  # certified lower bound on min Re G
    assert p.index == pytest.approx(ref, rel=1e-3)
    assert p.witness_value == pytest.approx(ref, rel=1e-4)
    assert response(*ports, p.witness_frequency)[0, 0].real < 0


# --------------------------------------------------------------------------- delays


@pytest.mark.parametrize("a", [1.0, 1e3])
def test_delay_bound_scalar(a):
    # x' = −a x(t − τ) is stable iff aτ < π/2 (exact). The Jensen LMI with R = 1 reads
    # [[Q − 1, 1 − pa], [1 − pa, x − Q − 1]] ≺ 0, x = (aτ)²; at the best p = 1/a it needs
    # max(0, x − 1) < Q < 1, so its supremum is aτ = √2.
    b = lmi.delay_lk_bound(np.zeros((1, 1)), np.array([[-a]]), rtol=1e-4)
    assert b.status is CertStatus.CERTIFIED and not b.delay_independent
    assert b.tau * a <= math.sqrt(2) * (1 + 1e-9)
    assert b.tau * a == pytest.approx(math.sqrt(2), rel=2e-4)
    assert b.tau < math.pi / (2 * a)
    assert lmi.delay_lk_certificate(np.zeros((1, 1)), [[-a]], 1.2 / a).status is CertStatus.CERTIFIED
    assert lmi.delay_lk_certificate(np.zeros((1, 1)), [[-a]], 1.5 / a).status is not (
        CertStatus.CERTIFIED
    )


def test_delay_bound_classic_example():
    # A = diag(−2, −0.9), A_d = [[−1, 0], [−1, −1]]; det(sI − A − A_d e^(−sτ)) factors into
    # (s + 2 + e^(−sτ))(s + 0.9 + e^(−sτ)). The first is stable for every τ (|2| > |1|); the
    # second has a root jω when |jω + 0.9| = 1: ω = √0.19, ωτ = π − atan(ω/0.9), τ = 6.1725 s.
    A = np.array([[-2.0, 0.0], [0.0, -0.9]])
    Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    w = math.sqrt(0.19)
    exact = (math.pi - math.atan(w / 0.9)) / w
    assert exact == pytest.approx(6.1725, abs=1e-4)
    assert exact_delay_margin(A, Ad) == pytest.approx(exact, rel=1e-6)  # validates the sweep
    b = lmi.delay_lk_bound(A, Ad)
    assert b.status is CertStatus.CERTIFIED
    assert b.tau < exact
    # Jensen-type LKF bound 4.47 s reported for this example (E. Fridman, U. Shaked, IEEE TAC
    # 47(2), 2002, 253–270; A. Seuret, F. Gouaisbaut, Automatica 49, 2013, Table 1).
    assert b.tau == pytest.approx(4.47, rel=2e-3)


def test_delay_independent_certificate():
    # x' = −2x − x(t − τ): |jω + 2| ≥ 2 > 1 = |e^(−jωτ)|, no root on the axis for any τ.
    b = lmi.delay_lk_bound([[-2.0]], [[-1.0]])
    assert b.status is CertStatus.CERTIFIED and b.delay_independent
    assert b.tau == math.inf


def test_delay_bound_teleoperator():
    """Exact delay both ways, Kp = 1e4 V/m: the LMI bound sits below the exact margin."""
    ch = Channel("delay", 1e-3)
    loop = Teleoperator(to_slave=ch, to_master=ch).closed_loop(KP)
    r = loop.realize()
    assert len(r.delayed) == 1
    exact = exact_delay_margin(r.A, r.delayed[0][1])
    b = lmi.loop_delay_bound(loop)
    assert b.status is CertStatus.CERTIFIED
    assert b.tau < exact
    assert b.tau > 0.5 * exact  # measured 0.997 of the exact margin (2.65e-4 s)
    cert = b.certificate
    assert cert.check.passed and len(cert.C) == 1


# --------------------------------------------------------------------------- outcomes and errors


def test_unstable_hinf_is_an_outcome():
    h = lmi.hinf_norm([[1.0]], [[1.0]], [[1.0]], [[0.0]])
    assert h.status is CertStatus.INFEASIBLE and h.gamma == math.inf


def test_iteration_limit_is_an_outcome():
    # alpha = 1.1 is beyond the exact rate 1, so no Lyapunov equation applies: the SDP decides.
    c = lmi.decay_rate_certificate(A_TRI, 1.1, options=lmi.SolverOptions(max_iter=1))
    assert c.status is CertStatus.INACCURATE
    assert "user_limit" in c.message


def test_solver_exception_is_an_outcome(monkeypatch):
    def boom(self, *args, **kwargs):
        raise cvxpy.error.SolverError("synthetic failure")

    monkeypatch.setattr(cvxpy.Problem, "solve", boom)
    c = lmi.decay_rate_certificate(A_TRI, 1.1)  # beyond the exact rate: only the SDP decides
    assert c.status is CertStatus.FAILED and "synthetic failure" in c.message
    assert "SCS" in c.message  # the second solver was tried too
    h = lmi.hinf_norm(A_TRI, [[1.0], [0.0]], [[1.0, 0.0]], [[0.0]])
    assert h.status is CertStatus.FAILED


def test_pole_on_axis_is_an_outcome():
    p = lmi.positive_real([[0.0]], [[1.0]], [[1.0]], [[0.0]])  # 1/s
    assert p.status is CertStatus.FAILED and "imaginary axis" in p.message


def test_request_errors(loops):
    with pytest.raises(RequestError, match="unknown output 'v_hh'.*did you mean 'v_h'"):
        lmi.loop_ports(loops["10-state"], ["F_h"], ["v_hh"])
    with pytest.raises(RequestError, match="no exact delay"):
        lmi.loop_delay_bound(loops["10-state"])
    ch = Channel("delay", 1e-3)
    delayed = Teleoperator(to_slave=ch, to_master=ch).closed_loop(KP)
    with pytest.raises(RequestError, match="exact delay"):
        lmi.loop_hinf_norm(delayed, ["F_h"], ["v_h"])
    with pytest.raises(RequestError, match="as many outputs as inputs"):
        lmi.positive_real(A_TRI, np.eye(2), np.eye(1, 2), np.zeros((1, 2)))
    with pytest.raises(RequestError, match="tol"):
        lmi.SolverOptions(tol=0.0)
    with pytest.raises(RequestError, match="square"):
        lmi.max_decay_rate(np.ones((2, 3)))


def test_hinf_and_passivity_certificates_back_transform():
    """P in original coordinates, scaled back with the reported Scaling, satisfies the LMIs."""
    zeta, wn = 0.3, 800.0  # rad/s
    A = np.array([[0.0, 1.0], [-wn**2, -2 * zeta * wn]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[0.0, 1.0]])  # velocity over force of a mass-spring-damper: passive
    D = np.zeros((1, 1))

    def scaled(res):
        sc = res.scaling
        T, w0, c, io = sc.state, sc.omega0, sc.gain, sc.io
        Ah = (A * T[None, :]) / T[:, None] / w0
        Bh, Ch, Dh = B / T[:, None] / (w0 * io), C * T[None, :] * io / c, D / c
        Ph = res.P * T[:, None] * T[None, :] * (w0 * io**2 / c)
        return Ah, Bh, Ch, Dh, Ph

    h = lmi.hinf_norm(A, B, C, D)
    assert h.status is CertStatus.CERTIFIED
    Ah, Bh, Ch, Dh, Ph = scaled(h)
    g = h.gamma / h.scaling.gain
    M = np.block([[Ah.T @ Ph + Ph @ Ah, Ph @ Bh, Ch.T], [Bh.T @ Ph, -g * np.eye(1), Dh.T],
                  [Ch, Dh, -g * np.eye(1)]])
    assert np.linalg.eigvalsh(Ph).min() > 0 and np.linalg.eigvalsh(M).max() < 0
    # |G(jω)| = ω/|wn² − ω² + 2jζwnω| peaks at ω = wn: 1/(2 ζ wn).
    assert h.gamma == pytest.approx(1 / (2 * zeta * wn), rel=1e-4)

    p = lmi.positive_real(A, B, C, D)
    assert p.status is CertStatus.CERTIFIED
    Ah, Bh, Ch, Dh, Ph = scaled(p)
    nu = p.index / p.scaling.gain
    M = np.block([[Ah.T @ Ph + Ph @ Ah, Ph @ Bh - Ch.T], [Bh.T @ Ph - Ch, 2 * nu * np.eye(1)]])
    assert np.linalg.eigvalsh(Ph).min() > 0 and np.linalg.eigvalsh(M).max() < 0


def test_delay_certificate_in_original_coordinates():
    """The Jensen functional's matrices, as returned, make Ψ ≺ 0 for the classic example."""
    A = np.array([[-2.0, 0.0], [0.0, -0.9]])
    Ad = np.array([[-1.0, 0.0], [-1.0, -1.0]])
    tau = 4.0  # s, inside the certified 4.47
    c = lmi.delay_lk_certificate(A, Ad, tau)
    assert c.status is CertStatus.CERTIFIED
    (Ck,), (Q,), (R,), P = c.C, c.Q, c.R, c.P
    Bk = Ad @ np.linalg.pinv(Ck)
    assert np.allclose(Bk @ Ck, Ad, atol=1e-12)
    n, r = 2, Ck.shape[0]
    F = np.hstack([A, Bk])
    E0 = np.eye(n + r)[:n]
    G = np.eye(n + r)[n:]
    CE, CF = Ck @ E0, Ck @ F
    PF = E0.T @ P @ F
    Psi = (PF + PF.T + CE.T @ Q @ CE - G.T @ Q @ G + tau**2 * CF.T @ R @ CF
           - (CE - G).T @ R @ (CE - G))
    for X in (P, Q, R):
        assert np.linalg.eigvalsh(X).min() > 0
    assert np.linalg.eigvalsh(Psi).max() < 0
