"""The paper, reproduced: its numbers and statements against the computed model.

Reference values are the paper's (Biggers, Jacobsen & Davis, *Linear Analysis of a Force
Reflective Teleoperator*, ``../shared/paper/``), cited by section, with tolerances of one unit
of the last printed digit. Independent routes: python-control's gain margin, eigenvalues of the
closed loop on both sides of a crossing, closed-form static stiffness (derived below), and
poles computed directly from ``ClosedLoop.realize`` rather than from the loci.
"""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest

from teleop_design import Channel, Effector, Teleoperator
from teleop_design.analysis.criteria import static_contact
from teleop_design.errors import ProblemFileError, RequestError
from teleop_design.paper.lag import fit_lag
from teleop_design.paper.report import (
    REPORT_NAME,
    default_problems_dir,
    load_figure_problems,
    reproduction_markdown,
    write_reproduction,
)
from teleop_design.paper.reproduce import reproduce
from teleop_design.paper.results import ACTUATOR_LOAD_BAND, FIGURES, JITTER_BAND, Verdict

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def problems():
    return load_figure_problems()


@pytest.fixture(scope="module")
def rep(problems):
    return reproduce(problems)


def number(rep, prefix):
    (n,) = [n for n in rep.numbers if n.name.startswith(prefix)]
    return n


def eig(system, gains):
    """Closed-loop poles straight from the realized matrices (rad/s)."""
    return np.linalg.eigvals(system.closed_loop(gains).realize().A)


def band(poles, lo_hi):
    mag = np.abs(poles)
    return poles[(poles.imag > 1e-9 * mag) & (mag >= lo_hi[0]) & (mag < lo_hi[1])]


def straddles(system, gains, name, k, rel=1e-6):
    """Stable just below ``k``, unstable just above; returns the unstable poles above."""
    below = eig(system, {**gains, name: k * (1 - rel)})
    above = eig(system, {**gains, name: k * (1 + rel)})
    assert np.max(below.real) < 0
    assert np.max(above.real) > 0
    return above[above.real > 0]


# --------------------------------------------------------------------------- paper numbers


def test_effector_limit(rep, problems):
    # Paper, section 4.1: the effector's actuator/structure poles cross at Kp = 32805 V/m.
    n = number(rep, "effector: Kp")
    assert abs(n.computed - 32805.0) <= 1.0
    # Independent route: python-control's gain margin of the loop Kp · x3(s)/u(s).
    P = Effector(problems["fig4a"].system.params, 5).plant()
    gm, _, wg, _ = control.margin(control.ss(P.A, P.B[:, :1], P.C[:1], P.D[:1, :1]))
    assert n.computed == pytest.approx(gm, rel=1e-8)
    w = number(rep, "effector: crossing frequency").computed
    assert w == pytest.approx(wg, rel=1e-8)
    # ... and the mode that crosses is the jitter: eigenvalues on both sides of the limit.
    up = straddles(problems["fig4a"].system, {}, "Kp", n.computed)
    assert np.all((np.abs(up) > JITTER_BAND[0]) & (np.abs(up) < JITTER_BAND[1]))


def test_teleoperator_limit_and_sum_rule(rep, problems):
    # Paper, section 4.1: Kp,master = 22806 V/m with Kp,slave = 10000 V/m; the sum equals the
    # effector's limit ("the position gains add").
    n = number(rep, "teleoperator: Kp,master")
    assert abs(n.computed - 22806.0) <= 1.0
    tel = problems["fig7a"].system
    up = straddles(tel, {"slave.Kp": 1e4}, "master.Kp", n.computed)
    assert np.all(np.abs(up) > JITTER_BAND[0])
    eff_limit = number(rep, "effector: Kp").computed
    assert rep.claim("sum_rule").verdict is Verdict.HOLDS
    # Independent: at another slave gain the limit is the effector's minus that gain.
    straddles(tel, {"slave.Kp": 2.5e4}, "master.Kp", eff_limit - 2.5e4)


def test_half_as_stiff(rep, problems):
    # Paper, section 4.1: at force reflection ratio one the teleoperator is "half as stiff".
    s = rep.stiffness
    assert s.ratios[0] == pytest.approx(0.5, abs=0.01)
    # Closed form (Kf = Kd = 0, zero frequency, x_d = 0): the current is u/R, so the drive
    # pushes c·u with c = Km·G/R and Kp acts as a spring c·Kp on x3. Effector: that spring in
    # series with K4, in parallel with the load spring K5:  k = K5 + 1/(1/K4 + 1/(c Kp)).
    # Teleoperator, Kp each: the servo forces on the two drives are ±c·Kp (x3s − x3m), one
    # spring between the drives, so from the handle to the fixed slave load: K4, c·Kp, K4 in
    # series, plus the master's K5:  k_is = K5 + 1/(2/K4 + 1/(c Kp)). The force through the
    # chain reaches the environment, so the force reflection is 1 − K5/k_is.
    p = problems["fig4a"].system.params
    c = p.Km * p.G / p.R
    for f, ke, kt, fr in zip(s.fractions, s.effector_stiffness, s.intersystem_stiffness,
                             s.force_reflection):
        kp_e, kp_t = f * s.effector_limit, f * s.symmetric_limit
        assert ke == pytest.approx(p.K5 + 1 / (1 / p.K4 + 1 / (c * kp_e)), rel=1e-9)
        assert kt == pytest.approx(p.K5 + 1 / (2 / p.K4 + 1 / (c * kp_t)), rel=1e-9)
        assert fr == pytest.approx(1 - p.K5 / kt, rel=1e-9)
    # The symmetric limit is half the effector's (sum rule), checked on eigenvalues.
    straddles(problems["fig7a"].system, {"slave.Kp": s.symmetric_limit}, "master.Kp",
              s.symmetric_limit)
    assert s.symmetric_limit == pytest.approx(s.effector_limit / 2, rel=1e-9)


def test_intersystem_stiffness_third_order_slave(problems):
    # Reduced model (section 4.2), equal gains K, zero frequency: the second-order master is one
    # mass on K5 (the handle), its servo spring c·K to the slave's drive (the servo forces are
    # equal and opposite, as for the full model), the slave's structure K4 to its fixed load:
    # k_is = K5 + 1/(1/(c K) + 1/K4); the structure force reaches the environment, so the
    # force reflection is 1 − K5/k_is. No multiplier is needed: the slave's load cannot move.
    tel = problems["fig8a"].system
    p = tel.master
    c = p.Km * p.G / p.R
    sc = static_contact(tel, {"master.Kp": 5000.0, "slave.Kp": 5000.0})
    k, fr = sc.stiffness, sc.force_reflection_ratio
    assert k == pytest.approx(p.K5 + 1 / (1 / (c * 5000.0) + 1 / p.K4), rel=1e-9)
    assert fr == pytest.approx(1 - p.K5 / k, rel=1e-9)


def test_figure9_lag(rep, problems):
    # Paper, section 5: the actuator/load poles cross at 8084 V/m and 125 rad/s; T not given.
    g = rep.lag
    assert g.reproduced is not None
    assert g.reproduced.gain == pytest.approx(8084.0, rel=1e-9)
    assert abs(g.reproduced.omega - 125.0) <= 0.5  # the paper prints three figures
    assert g.reproduced.first
    # Every solution of the frequency equation has a gain visibly off 8084 V/m.
    assert g.by_omega and all(abs(p.gain - 8084.0) > 50.0 for p in g.by_omega)
    # The problem files use the solved T (to 0.01 %) and reproduce the paper there.
    tel = problems["fig9a"].system
    assert tel.to_slave.model == tel.to_master.model == "lag"
    assert tel.to_slave.T == tel.to_master.T == pytest.approx(g.reproduced.T, rel=1e-4)
    n_gain = number(rep, "lag model: actuator/load crossing gain")
    n_omega = number(rep, "lag model: actuator/load crossing frequency")
    assert abs(n_gain.computed - 8084.0) <= 1.0
    assert abs(n_omega.computed - 125.0) <= 0.5
    # Independent: eigenvalues on both sides; the pair that goes unstable is the
    # actuator/load mode near 125 rad/s, not the jitter.
    up = straddles(tel, {"slave.Kp": 1e4}, "master.Kp", n_gain.computed)
    assert np.all(np.abs(up) < ACTUATOR_LOAD_BAND[1])
    assert np.max(np.abs(up.imag)) == pytest.approx(n_omega.computed, rel=1e-4)


def test_fit_lag_needs_teleoperator(problems):
    with pytest.raises(RequestError, match="teleoperator"):
        fit_lag(problems["fig4a"])


# --------------------------------------------------------------------------- statements


def test_softening_with_force_gain(rep, problems):
    # Paper, section 3.1 (Figure 4(B)): raising Kf at Kp = 10000 V/m lowers the magnitude of the
    # actuator/load poles; the actuator/structure poles move toward instability.
    eff = problems["fig4b"].system
    limit = rep.figure("fig4b").locus.limits.stable_intervals[0][1]
    kfs = np.linspace(0.0, 0.95 * limit, 12)
    mags, jit = [], []
    for kf in kfs:
        s = eig(eff, {"Kp": 1e4, "Kf": kf})
        (al,) = band(s, ACTUATOR_LOAD_BAND)
        mags.append(abs(al))
        jit.append(np.max(band(s, JITTER_BAND).real))
    assert np.all(np.diff(mags) < 0)
    assert np.all(np.diff(jit) > 0)
    c = rep.claim("softening_effector")
    # The paper also says "less damped": true of the decay rate, not of the damping ratio.
    assert c.verdict is Verdict.PARTLY
    zeta = {m.name: m.value for m in c.measures}
    assert zeta["actuator/load damping ratio at the stability limit"] > zeta[
        "actuator/load damping ratio at the start"]


def test_softening_teleoperator_and_reduced(rep, problems):
    # Paper, sections 4.1 (Figure 7(B)) and 4.2 (Figure 8(B)): the same softening with the
    # master's force gain.
    for key in ("fig7b", "fig8b"):
        tel = problems[key].system
        mags = []
        for kf in np.linspace(0.0, 0.06, 7):
            (al,) = band(eig(tel, {**problems[key].gains, "master.Kf": kf}), ACTUATOR_LOAD_BAND)
            mags.append(abs(al))
        assert np.all(np.diff(mags) < 0), key
    assert rep.claim("softening_teleoperator").verdict is Verdict.HOLDS
    assert rep.claim("softening_reduced").verdict is Verdict.HOLDS
    # "As if the actuator were disconnected at the master": with a huge master.Kf a pole pair
    # sits on the bare load's poles, the roots of M5 s² + B5 s + K5 (Table 1).
    p = problems["fig8b"].system.master
    bare = np.roots([p.M5, p.B5, p.K5])
    s = eig(problems["fig8b"].system, {**problems["fig8b"].gains, "master.Kf": 1e6})
    assert np.min(np.abs(s - bare[0])) / abs(bare[0]) < 1e-3


def test_triads(rep, problems):
    # Paper, section 4.1: for each effector pole there is a pole-zero-pole triad in the
    # tenth-order model (a pole that never moves); section 5 and 4.2: none with the lag or in
    # the reduced model. Independent route: poles common to two very different gains.
    def fixed(key, k1, k2):
        sysm, g = problems[key].system, problems[key].gains
        a, b = eig(sysm, {**g, "master.Kp": k1}), eig(sysm, {**g, "master.Kp": k2})
        return np.array([s for s in a if np.min(np.abs(b - s)) <= 1e-8 * abs(s)])

    eff = np.linalg.eigvals(Effector(problems["fig7a"].system.master, 5).closed_loop({}).realize().A)
    common = fixed("fig7a", 0.0, 2e4)
    assert common.size == eff.size == 5
    assert all(np.min(np.abs(common - s)) <= 1e-8 * abs(s) for s in eff)
    assert fixed("fig9a", 0.0, 2e4).size == 0
    assert fixed("fig8a", 0.0, 2e4).size == 0
    assert rep.claim("triads_tenth_order").verdict is Verdict.HOLDS
    assert rep.claim("triads_absent_fig9a").verdict is Verdict.HOLDS
    assert rep.claim("triads_absent_fig8a").verdict is Verdict.HOLDS


def test_reduced_model_zeros_are_slave_structure(rep, problems):
    # Paper, section 4.2: the master's actuator/load poles approach zeros due to the slave's
    # actuator/structure interaction. At a very large master gain a pole pair sits on the
    # slave's open-loop (Kp = 0) actuator/structure poles.
    tel = problems["fig8a"].system
    slave_ol = band(np.linalg.eigvals(Effector(tel.slave, 3).closed_loop({}).realize().A),
                    JITTER_BAND)
    s = eig(tel, {"slave.Kp": 1e4, "master.Kp": 1e9})
    assert slave_ol.size == 1
    assert np.min(np.abs(s - slave_ol[0])) / abs(slave_ol[0]) < 1e-3
    assert rep.claim("reduced_load_poles_to_slave_zeros").verdict is Verdict.HOLDS


def test_jitter_mode_limits_everywhere(rep):
    # Paper, sections 4.1 and 4.2: the same (actuator/structure) mode goes unstable first.
    assert rep.claim("jitter_limits").verdict is Verdict.HOLDS
    for key in ("fig4a", "fig7a", "fig8a"):
        first = min((c for c in rep.figure(key).locus.limits.crossings
                     if c.direction == "unstable"), key=lambda c: c.gain)
        assert JITTER_BAND[0] <= first.omega < JITTER_BAND[1]


def test_lag_damps_load_poles_and_leaves_jitter(rep, problems):
    # Paper, section 5: at equal gains the lag damps (some) actuator/load poles and leaves the
    # jitter almost unchanged. Direct poles at master.Kp = 5000 V/m, slave.Kp = 10000 V/m.
    tel = problems["fig9a"].system
    bare = Teleoperator(tel.master, tel.slave, 5, 5, Channel(), Channel())
    g = {"master.Kp": 5000.0, "slave.Kp": 1e4}
    a, b = eig(bare, g), eig(tel, g)
    ja, jb = band(a, JITTER_BAND), band(b, JITTER_BAND)
    assert max(np.min(np.abs(jb - s)) / abs(s) for s in ja) < 0.10
    za = -band(a, ACTUATOR_LOAD_BAND).real / np.abs(band(a, ACTUATOR_LOAD_BAND))
    zb = -band(b, ACTUATOR_LOAD_BAND).real / np.abs(band(b, ACTUATOR_LOAD_BAND))
    assert np.max(zb) > 2 * np.max(za)
    assert rep.claim("lag_leaves_jitter").verdict is Verdict.HOLDS
    # "a higher natural frequency" does not hold: the damped pair is slower.
    assert rep.claim("lag_damps_load_poles").verdict is Verdict.PARTLY


def test_force_gain_offsets_lag(rep, problems):
    # Paper, section 6: the delay's degradation "can be minimized by increasing the force
    # gain". Figure 9(B) gains: unstable at Kf = 0, stable inside the reported interval.
    tel, g = problems["fig9b"].system, problems["fig9b"].gains
    assert np.max(eig(tel, {**g, "master.Kf": 0.0}).real) > 0
    (lo, hi), = rep.figure("fig9b").locus.limits.stable_intervals
    assert np.max(eig(tel, {**g, "master.Kf": 0.5 * (lo + hi)}).real) < 0
    assert rep.claim("force_gain_offsets_lag").verdict is Verdict.HOLDS


def test_fig5a_body_reading_is_vertical(rep, problems):
    # Figure 5(A) read as the body text says (Kf = 0, varying Kp): a mass-spring-damper whose
    # complex poles have Re s = −B/(2M) with M = Jm G² + M5, B = Bm G² + B5 + (Km G)²/R.
    p = problems["fig5a"].system.params
    M = p.Jm * p.G**2 + p.M5
    B = p.Bm * p.G**2 + p.B5 + (p.Km * p.G) ** 2 / p.R
    for m in rep.fig5a_body_reading:
        assert m.value == pytest.approx(-B / (2 * M), rel=1e-9)


# --------------------------------------------------------------------------- files


def test_write_reproduction(tmp_path):
    other = tmp_path / "notes.txt"
    other.write_text("mine\n", encoding="utf-8")
    written = write_reproduction(tmp_path)
    assert [p.name for p in written] == [f"{k}.png" for k in FIGURES] + [REPORT_NAME]
    for p in written[:-1]:
        data = p.read_bytes()
        assert len(data) > 1000 and data.startswith(PNG_MAGIC)
    text = written[-1].read_text(encoding="utf-8")
    for needle in ("32805", "22806", "8084", "125", "half", "fig9a.png", "Lagrange"):
        assert needle in text
    assert other.read_text(encoding="utf-8") == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [p.name for p in written] + ["notes.txt"])


def test_write_reproduction_bad_output(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x", encoding="utf-8")
    with pytest.raises(RequestError, match="not a directory"):
        write_reproduction(f)


def test_problem_directory_errors(tmp_path):
    with pytest.raises(RequestError, match="does not exist"):
        load_figure_problems(tmp_path / "nowhere")
    with pytest.raises(ProblemFileError, match="fig4a.toml"):
        load_figure_problems(tmp_path)
    assert (default_problems_dir() / "fig4a.toml").is_file()


def test_markdown_without_images(rep):
    text = reproduction_markdown(rep)
    assert "![" not in text
    assert text.count("Verdict:") == len(rep.claims)


def test_plot_locus_limits(rep):
    import matplotlib.axes

    from teleop_design.plots.locus import plot_locus, save_locus_plot, view_limits

    L = rep.figure("fig4a").locus
    (x0, x1), (y0, y1) = view_limits(L)
    # The far-left electrical pole (about −5006 rad/s) is cropped; the crossing is inside.
    assert min(L.start.real) < x0 < 0 < x1
    crossing = L.limits.crossings[0].omega
    assert y0 < -crossing and crossing < y1
    ax = plot_locus(L, xlim=(-50.0, 10.0), ylim=(-1200.0, 1200.0), title="t")
    assert isinstance(ax, matplotlib.axes.Axes)
    assert ax.get_xlim() == (-50.0, 10.0)
    with pytest.raises(RequestError, match="must end in"):
        save_locus_plot(L, "x.jpg")


def test_reproduce_needs_every_figure(problems):
    partial = {k: v for k, v in problems.items() if k != "fig9b"}
    with pytest.raises(RequestError, match="fig9b"):
        reproduce(partial)
    assert math.isfinite(problems["fig9a"].system.to_slave.T)


def test_true_delay_section(rep, problems):
    """Section 5 redone with a pure delay (issue 3): checked against independent routes."""
    from teleop_design.analysis.delay import characteristic_roots
    from teleop_design.models import Channel

    td = rep.true_delay
    assert td is not None and len(td.rows) >= 4
    base = problems["fig9a"].system
    for r in td.rows:
        # e^{-sT} and 1/(1 + sT) agree to first order in s, and b_fs is a first-order
        # coefficient: the drags must agree to rounding (paper section 5: drag rises with T).
        assert r.delay_drag == pytest.approx(r.lag_drag, rel=1e-9)
        # The delay's first crossing along master.Kp is at or below the lag's: the crossing
        # gain, checked by the delay system's roots straddling it (an independent route).
        assert r.delay_gain is not None and r.lag_gain is not None
        assert r.delay_gain <= r.lag_gain * (1 + 1e-9)
        d = dataclasses.replace(base, to_slave=Channel("delay", r.T), to_master=Channel("delay", r.T))
        for k, sign in ((r.delay_gain * (1 - 1e-6), -1), (r.delay_gain * (1 + 1e-6), 1)):
            rr = d.closed_loop({**problems["fig9a"].gains, "master.Kp": k}).realize()
            sa = characteristic_roots(rr.A, rr.delayed, count=4).spectral_abscissa
            assert np.sign(sa) == sign, (r.T, k, sa)
    drags = [r.lag_drag for r in td.rows]
    assert drags == sorted(drags)  # slew drag rises with T
    small = td.rows[0]  # at 0.1 ms lag and delay nearly coincide
    assert small.delay_gain == pytest.approx(small.lag_gain, rel=0.02)
    # The LMI bound is a certified lower bound on the exact delay margin.
    assert td.delay_margin is not None and td.lk_bound is not None
    assert 0.5 * td.delay_margin <= td.lk_bound <= td.delay_margin


def test_digital_limits_beside_the_continuous_ones(rep):
    """Section 5's digital control system: the limits at 1, 5 and 20 kHz. References: the
    continuous limits (Figure 4(A), 7(A)) they must approach from below as the rate grows, and
    paper 4.1's sum rule (Kp,master + Kp,slave at the teleoperator's limit equals the
    effector's limit), which the sampled-data loop keeps exactly: the symmetric pair's
    characteristic polynomial depends on the sum of the position gains, sampled or not."""
    d = rep.digital
    assert d is not None and [r.rate for r in d.rows] == [1e3, 5e3, 20e3]
    slave_kp = rep.figure("fig7a").problem.gains["slave.Kp"]
    assert d.continuous.effector_limit == pytest.approx(32805.690343, rel=1e-9)
    prev = 0.0
    for r in d.rows:
        assert prev < r.effector_limit < d.continuous.effector_limit
        prev = r.effector_limit
        # the limits are exact crossings (1e-12 relative); the sum to 1e-9
        assert r.teleop_limit + slave_kp == pytest.approx(r.effector_limit, rel=1e-9)
        assert 0 < r.effector_omega <= math.pi * r.rate
