"""The ``lmi`` design method: structured static gains by a monotone iteration over LMIs.

Checked here: the bound never increases; the returned certificate satisfies the bounded-real
lemma and the decay LMI in SI (float64, after a Jacobi congruence); the verified H∞ norm is
below the bound and agrees with python-control's norm of the independent reference model of
``conftest.py``; the state-feedback bound lies below the structured result and above the
exact state-feedback infimum; the decay rate holds by the eigenvalues; a scalar plant's
closed-form optimum is recovered; an impossible decay rate is an ``INFEASIBLE_START``.

Units: gains V/m (Kp), V·s/m (Kd), 1 for the scalar plant; γ in m/N (teleoperator); rates 1/s.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from teleop_design.analysis.lmi import loop_ports
from teleop_design.analysis.poles import spectrum
from teleop_design.errors import RequestError
from teleop_design.models import Channel, Teleoperator
from teleop_design.models.closed_loop import LoopPlant
from teleop_design.models.lti import Signal
from teleop_design.params import preset
from teleop_design.synthesis.lmi import LmiDesign, LmiSettings, LmiStatus, lmi_design
from teleop_design.synthesis.spec import Variable

KP = Variable("Kp", ("master.Kp", "slave.Kp"), 1e3, 2e4)
BASE = {"master.Kp": 1e4, "slave.Kp": 1e4}
ALPHA = 1.0  # 1/s
NO_SF = LmiSettings(state_feedback=False)


def _ref_norm(ref, paper, gains, channel=("none",)) -> float:
    """H∞ norm of F_h -> x_h − x_e (m/N) of the reference model, by python-control.

    Time is expressed in ms (A, B divided by 1000) so the Hamiltonian python-control bisects
    is balanced; that does not change the norm.
    """
    sys = ref.teleop_loop(paper, paper, gains=gains, to_slave=channel, to_master=channel)
    i = sys.input_labels.index("F_h")
    c = sys.C[sys.output_labels.index("m_x5")] - sys.C[sys.output_labels.index("s_x5")]
    d = sys.D[sys.output_labels.index("m_x5"), i] - sys.D[sys.output_labels.index("s_x5"), i]
    if np.max(np.linalg.eigvals(sys.A).real) >= 0:
        return math.inf
    s = control.ss(sys.A / 1000, sys.B[:, [i]] / 1000, c[None, :], [[d]])
    return float(control.norm(s, "inf", tol=1e-10))


def _ref_sweep(ref, paper, gains, channel) -> float:
    """H∞ norm of F_h -> x_h − x_e (m/N) of the reference model by a frequency sweep: the
    largest ``|G(jω)|`` on 4000 log-spaced frequencies around the poles and at 0, each of the
    four largest refined by bounded Brent in ``log ω`` (``xatol`` 1e-12). A lower bound on the
    norm; near a smooth peak of width ``Δ`` (in log ω) its error is of order
    ``(1e-12/Δ)²``, below 1e-12 relative here. Evaluated by a linear solve per frequency,
    so it does not share python-control's Hamiltonian bisection, whose value on the Padé
    loop moved by 7e-6 (relative) between OpenBLAS kernels (measured)."""
    sys = ref.teleop_loop(paper, paper, gains=gains, to_slave=channel, to_master=channel)
    i = sys.input_labels.index("F_h")
    c = sys.C[sys.output_labels.index("m_x5")] - sys.C[sys.output_labels.index("s_x5")]
    d = sys.D[sys.output_labels.index("m_x5"), i] - sys.D[sys.output_labels.index("s_x5"), i]
    A, b = sys.A, sys.B[:, i]
    n = A.shape[0]

    def g(w: float) -> float:
        return abs(c @ np.linalg.solve(1j * w * np.eye(n) - A, b) + d)

    mags = np.abs(np.linalg.eigvals(A))
    lw = np.linspace(np.log10(mags[mags > 0].min()) - 2, np.log10(mags.max()) + 2, 4000)
    vals = np.array([g(10.0**x) for x in lw])
    best = max(g(0.0), float(vals.max()))
    for k in np.argsort(vals)[-4:]:
        lo, hi = lw[max(k - 1, 0)], lw[min(k + 1, lw.size - 1)]
        res = minimize_scalar(lambda x: -g(10.0**x), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12})
        best = max(best, -float(res.fun))
    return best


def _jacobi_max_eig(X: np.ndarray) -> tuple[float, float]:
    """Largest eigenvalue of ``D X D`` with ``D = diag(|X_ii|^(−1/2))`` (same inertia as X),
    and the norm of ``D X D`` (for the round-off scale)."""
    X = 0.5 * (X + X.T)
    d = 1.0 / np.sqrt(np.abs(np.diag(X)))
    Xs = X * d[:, None] * d[None, :]
    return float(np.linalg.eigvalsh(Xs)[-1]), float(np.linalg.norm(Xs, 2))


def _lmi_tops(r: LmiDesign, gamma: float) -> list[float]:
    """For the bounded-real LMI at ``gamma``, the decay LMI and ``−P`` at the returned
    certificate, gains and loop (SI): each largest Jacobi-scaled eigenvalue over the
    round-off scale ``1e3 · eps · norm`` (negative beyond round-off when below −1)."""
    A, B, C, D = loop_ports(r.loop, r.inputs, r.outputs, r.gains)
    P = r.certificate
    assert P is not None
    m, p = B.shape[1], C.shape[0]
    M = np.block([[A.T @ P + P @ A, P @ B, C.T], [B.T @ P, -gamma * np.eye(m), D.T],
                  [C, D, -gamma * np.eye(p)]])
    L = A.T @ P + P @ A + 2 * r.alpha * P
    out = []
    for X in (M, L, -P):
        top, size = _jacobi_max_eig(X)
        out.append(top / (1e3 * np.finfo(float).eps * size))
    return out


def _check_certificate(r: LmiDesign) -> None:
    """The returned certificate satisfies the LMIs beyond round-off; and the check can
    fail: below the H∞ norm no P satisfies the bounded-real lemma, so this one must not."""
    assert all(t < -1.0 for t in _lmi_tops(r, r.gamma)), _lmi_tops(r, r.gamma)
    assert _lmi_tops(r, 0.99 * r.hinf_norm)[0] > 0


def _monotone(h: tuple[float, ...]) -> bool:
    return all(b <= a for a, b in zip(h[:-1], h[1:]))


@pytest.fixture(scope="module")
def paper():
    """Table 1 (the paper's section 4; Km = 51.9e-3 N·m/A per model.md section 1)."""
    return preset("paper")


@pytest.fixture(scope="module")
def tied() -> LmiDesign:
    """The paper teleoperator (Table 1, two fifth-order effectors, no channel), Kf = 0, one
    tied position gain in [1e3, 2e4] V/m, from Kp = 1e4 V/m, alpha = 1/s."""
    return lmi_design(Teleoperator(), BASE, [KP], alpha=ALPHA, settings=NO_SF)


def test_tied_bound_is_monotone_certified_and_verified(tied: LmiDesign, ref, paper) -> None:
    r = tied
    assert r.status in (LmiStatus.CONVERGED, LmiStatus.MAX_ITER), r.message
    assert len(r.gamma_history) >= 2 and _monotone(r.gamma_history)
    assert r.gamma_history[0] == pytest.approx(r.start_gamma)
    assert r.gamma == r.gamma_history[-1] < r.start_gamma
    _check_certificate(r)
    assert r.hinf_norm <= r.gamma * (1 + 1e-4)
    # The verified norm against python-control on the independent reference model.
    assert r.hinf_norm == pytest.approx(_ref_norm(ref, paper, r.gains), rel=1e-6)
    # Decay: by numpy's eigenvalues of the reference model (a different code path).
    sys = ref.teleop_loop(paper, paper, gains=r.gains)
    assert ref.spectral_abscissa(sys.A) < -ALPHA
    assert r.decay_rate > ALPHA
    assert r.unit == "m/N" and r.iterations >= 1 and r.solve_time > 0


def test_tied_gain_is_the_optimum_of_an_independent_search(tied: LmiDesign, ref, paper) -> None:
    """Brent's method on the reference model's H∞ norm over the tied Kp (the decay rate is
    not binding: the slowest pole, at −2.65 1/s, does not move with a tied Kp). The LMI bound
    uses one Lyapunov matrix for both conditions, so it may only be above the true optimum;
    here it is within 1e-4 of it (the optimum is flat: the gain is compared at 2 %)."""
    res = minimize_scalar(
        lambda k: _ref_norm(ref, paper, {"master.Kp": k, "slave.Kp": k}),
        bounds=(KP.low, KP.high), method="bounded", options={"xatol": 1.0},
    )
    assert tied.hinf_norm <= res.fun * (1 + 1e-4)
    assert tied.hinf_norm >= res.fun * (1 - 1e-6)
    assert tied.values["Kp"] == pytest.approx(res.x, rel=0.02)


# --------------------------------------------------------------------------- scalar plant


def _scalar_plant(a: float, b: float) -> LoopPlant:
    """``x' = −a x + b u + w``, ``y = x``, ``z = (x, u)``, ``u = −k y`` (gain ``k``)."""
    return LoopPlant(
        A=np.array([[-a]]), Bu=np.array([[b]]), Bw=np.array([[1.0]]),
        Cy=np.array([[1.0]]), Dyu=np.zeros((1, 1)), Dyw=np.zeros((1, 1)),
        Cz=np.array([[1.0], [0.0]]), Dzu=np.array([[0.0], [1.0]]), Dzw=np.zeros((2, 1)),
        Cy_delayed=(), structure={"k": np.array([[-1.0]])},
        states=(Signal("x", "1"),), controls=(Signal("u", "1"),), inputs=(Signal("w", "1"),),
        outputs=(Signal("x", "1"), Signal("u", "1")),
    )


@pytest.mark.parametrize("alpha", [1.0, 9.0])
def test_scalar_closed_form(alpha: float) -> None:
    """Closed form. With u = −k x the loop is x' = −(a + bk) x + w, z = (x, −k x): one pole,
    so the H∞ norm is the zero-frequency gain, γ(k) = √(1 + k²)/(a + bk) for a + bk > 0.
    dγ/dk ∝ k(a + bk) − b(1 + k²) = ak − b, so the minimum is at k* = b/a with
    γ* = √(1 + b²/a²)/(a + b²/a) = 1/√(a² + b²). The decay constraint a + bk > α binds when
    α > a + b²/a; γ grows for k > k*, so the optimum is then k = (α − a)/b. With a = 1,
    b = 2 (1/s): k* = 2, γ* = 1/√5 for α = 1; k = 4, γ = √17/9 for α = 9. For a scalar
    system the LMIs are exact, so the design must find these (gain to 1e-3, γ to 1e-5,
    relative: the optimum is flat, the gain error enters γ squared).
    """
    a, b = 1.0, 2.0
    k_opt = b / a if alpha <= a + b * b / a else (alpha - a) / b
    g_opt = math.sqrt(1 + k_opt**2) / (a + b * k_opt)
    r = lmi_design(_scalar_plant(a, b), {"k": 0.5}, [Variable("k", ("k",), 0.0, 10.0)],
                   alpha=alpha, inputs=["w"], outputs=["x", "u"])
    assert r.status in (LmiStatus.CONVERGED, LmiStatus.MAX_ITER), r.message
    assert _monotone(r.gamma_history)
    assert r.values["k"] == pytest.approx(k_opt, rel=1e-3)
    assert r.gamma == pytest.approx(g_opt, rel=1e-5)
    assert r.hinf_norm == pytest.approx(g_opt, rel=1e-5)
    assert r.hinf_norm <= r.gamma * (1 + 1e-9)
    assert r.decay_rate > alpha
    _check_certificate(r)
    # y = x is the whole state, so state feedback can do no better than the static gain.
    sf = r.state_feedback
    assert sf is not None and sf.status.value == "certified", sf.message
    assert sf.gamma <= r.gamma * (1 + 1e-6)
    assert sf.gamma == pytest.approx(g_opt, rel=1e-5)
    assert sf.F is not None and -sf.F[0, 0] == pytest.approx(k_opt, rel=1e-3)
    # Without the decay constraint the state-feedback infimum is 1/√(a² + b²) (the Riccati
    # bisection), never above the constrained LMI bound.
    assert sf.riccati_gamma == pytest.approx(1 / math.sqrt(a * a + b * b), rel=1e-6)
    assert sf.riccati_gamma <= sf.gamma * (1 + 1e-6)


# --------------------------------------------------------------------------- several gains


def test_several_gains_with_state_feedback_bound(ref, paper) -> None:
    """Kp per side and a tied Kd; a control weight 1e-4 m/V on both voltages makes the
    state-feedback problem regular (without one its infimum is 0)."""
    rho = 1e-4
    variables = [
        Variable("master.Kp", ("master.Kp",), 1e3, 2e4),
        Variable("slave.Kp", ("slave.Kp",), 1e3, 2e4),
        Variable("Kd", ("master.Kd", "slave.Kd"), 0.0, 50.0),
    ]
    r = lmi_design(Teleoperator(), BASE, variables, alpha=ALPHA, control_weight=rho)
    assert r.status in (LmiStatus.CONVERGED, LmiStatus.MAX_ITER), r.message
    assert _monotone(r.gamma_history) and r.gamma < r.start_gamma
    _check_certificate(r)
    assert r.hinf_norm <= r.gamma * (1 + 1e-4)
    assert spectrum(r.loop, r.gains).spectral_abscissa < -ALPHA
    assert r.gains["master.Kd"] == r.gains["slave.Kd"]
    sf = r.state_feedback
    assert sf is not None and sf.status.value == "certified", sf.message
    # Static structured output feedback is a special case of state feedback.
    assert sf.gamma <= r.gamma
    # The witness F reaches the bound; no state feedback beats the Riccati infimum.
    assert sf.decay_rate > ALPHA and sf.hinf_norm <= sf.gamma * (1 + 1e-6)
    assert sf.riccati_gamma is not None
    assert sf.riccati_gamma <= sf.hinf_norm * (1 + 1e-6)
    assert sf.riccati_gamma <= sf.gamma * (1 + 1e-6)


# --------------------------------------------------------------------------- starts


def test_unstable_base_gains_find_a_start(tied: LmiDesign, ref, paper) -> None:
    base = {"master.Kp": 2.5e4, "slave.Kp": 2.5e4}
    assert ref.rhp_count(ref.teleop_loop(paper, paper, gains=base).A) > 0
    r = lmi_design(Teleoperator(), base, [Variable("Kp", KP.targets, 1e3, 3e4)], alpha=ALPHA,
                   settings=NO_SF)
    assert r.status in (LmiStatus.CONVERGED, LmiStatus.MAX_ITER), r.message
    assert r.start_decay_rate < 0 < r.start_evaluations
    assert r.decay_rate > ALPHA and _monotone(r.gamma_history)
    assert r.gamma == pytest.approx(tied.gamma, rel=1e-4)


def test_impossible_decay_rate_is_infeasible_start(ref, paper) -> None:
    """The common mode (both loads moving together) stretches no coupling, so its slowest
    pole (−2.65 1/s, the loads' springs and dampers to ground) does not depend on a tied Kp:
    no gain in the bounds reaches alpha = 5/s. Checked independently on a grid (reference
    model, numpy eigenvalues)."""
    grid = np.linspace(KP.low, KP.high, 40)
    best = min(ref.spectral_abscissa(ref.teleop_loop(paper, paper,
                                                     gains={"master.Kp": k, "slave.Kp": k}).A)
               for k in grid)
    assert -best < 5.0
    r = lmi_design(Teleoperator(), BASE, [KP], alpha=5.0)
    assert r.status is LmiStatus.INFEASIBLE_START, r.message
    assert r.gamma == math.inf and r.certificate is None and r.gamma_history == ()
    assert r.decay_rate == pytest.approx(-best, rel=1e-3)
    assert "5" in r.message


def test_pure_delay_is_designed_through_its_pade_model(ref, paper) -> None:
    """A 5 ms delay each way, replaced by its [3/3] Padé approximant (noted); Kp = 3000 V/m
    is unstable with it, so the start is searched. The verified norm is compared with a
    frequency sweep of the reference model built on python-control's own Padé model
    (control.pade): both are lower bounds on the norm, the design's (a Hamiltonian
    bisection) within 2e-9 relative of it, the sweep's within 1e-12, so they agree within
    1e-8 (room for the conditioning of the 16-state loop, whose resolvent is evaluated in
    double precision; measured 1.4e-10 on three OpenBLAS kernels)."""
    system = Teleoperator(to_slave=Channel("delay", 0.005), to_master=Channel("delay", 0.005))
    base = {"master.Kp": 3e3, "slave.Kp": 3e3}
    r = lmi_design(system, base, [KP], alpha=ALPHA, settings=NO_SF)
    assert r.status in (LmiStatus.CONVERGED, LmiStatus.MAX_ITER), r.message
    assert len(r.notes) == 2 and all("[3/3] Padé" in n for n in r.notes)
    assert r.loop.n_dynamic == 10 + 2 * 3 and not r.loop.has_delay
    assert r.start_decay_rate < 0 and r.decay_rate > ALPHA
    assert _monotone(r.gamma_history)
    _check_certificate(r)
    sweep = _ref_sweep(ref, paper, r.gains, ("pade", 0.005, 3))
    assert sweep * (1 - 1e-8) <= r.hinf_norm <= sweep * (1 + 1e-8)


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"alpha": -1.0}, "alpha"),
        ({"alpha": math.inf}, "alpha"),
        ({"control_weight": -1.0}, "control_weight"),
        ({"outputs": [{"x_h": 1.0, "x_q": -1.0}]}, "x_q"),
    ],
)
def test_bad_requests_raise(kwargs, match) -> None:
    with pytest.raises(RequestError, match=match):
        lmi_design(Teleoperator(), BASE, [KP], **kwargs)


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"max_iter": 0}, "max_iter"),
        ({"start_points": 2.5}, "start_points"),
        ({"pade_order": 11}, "pade_order"),
        ({"pade_order": True}, "pade_order"),
        ({"rtol": 0.0}, "rtol"),
        ({"margin": 0.5}, "margin"),
        ({"state_feedback": 1}, "state_feedback"),
        ({"options": {"tol": 1e-9}}, "options"),
    ],
)
def test_bad_settings_raise_naming_the_field(kwargs, key) -> None:
    with pytest.raises(RequestError, match=key) as err:
        LmiSettings(**kwargs)
    assert err.value.key == key


def test_settings_must_be_lmi_settings() -> None:
    with pytest.raises(RequestError, match="settings") as err:
        lmi_design(Teleoperator(), BASE, [KP], settings={"max_iter": 3})  # type: ignore[arg-type]
    assert err.value.key == "settings"


def test_unsupported_loops_raise() -> None:
    with pytest.raises(RequestError, match="feedthrough"):
        lmi_design(Teleoperator(master_order=2, slave_order=3), BASE, [KP])
    lagged = Teleoperator(to_slave=Channel("lag", 0.01, extra_delay=0.002))
    with pytest.raises(RequestError, match="lag in series"):
        lmi_design(lagged, BASE, [KP])
    with pytest.raises(RequestError, match="master.Kq"):
        lmi_design(Teleoperator(), BASE, [Variable("x", ("master.Kq",), 0.0, 1.0)])
    with pytest.raises(RequestError, match="low < high"):
        lmi_design(Teleoperator(), BASE, [Variable("x", ("master.Kp",), 2.0, 1.0)])


# --------------------------------------------------------------------------- the lmi front


def test_lmi_front_says_what_it_is_for() -> None:
    """The default problem without its delay, two points: the front's message names its
    purpose and counts how many designs the decay rate shaped and how many are distinct,
    and those counts agree with the per-design metadata. At α = 0 the decay constraint
    cannot bind (every stable design has a positive decay rate)."""
    from dataclasses import replace
    from pathlib import Path

    from teleop_design.problem_file import load_problem, parse_design
    from teleop_design.synthesis.front import pareto_front
    from teleop_design.synthesis.result import FrontStatus

    problem = load_problem(Path(__file__).parents[1] / "problems" / "design_default.toml")
    system = replace(problem.system, to_slave=Channel(), to_master=Channel())
    table = dict(problem.design)
    table["constraints"] = {"common_gain_margin": 1.5, "min_damping": 0.02, "Ke_max": 1e5}
    spec = parse_design(table, system, problem.gains)
    f = pareto_front(spec, method="lmi", points=2)
    assert f.status is FrontStatus.OK, f.message
    ex = f.extra
    assert len(ex["alpha"]) == len(ex["hinf_bound"]) == len(ex["alpha_binds"]) == 2
    assert ex["alpha"][0] == 0.0 and not ex["alpha_binds"][0]
    assert 1 <= ex["distinct"] <= 2
    assert "H∞-optimal" in f.message and "not a stiffness-drag trade-off" in f.message
    assert f"shaped {sum(ex['alpha_binds'])} of the 2 designs" in f.message
    assert f"{ex['distinct']} gain sets distinct by more than 1 %" in f.message
