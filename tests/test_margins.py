"""Stability margins against the paper, eigenvalue bisection and Padé models.

Independent routes: the reference model of ``conftest.py`` (python-control, written from
model.md without the library), whose closed-loop matrix is rebuilt at every gain value and
judged by numpy eigenvalues; crossings are bracketed on a grid and bisected to 1e-12 relative
(``ref.scan_crossings``). Exact delays are checked against Padé [8/8] channels of the
reference model (python-control's ``pade``), whose error at the crossing frequencies here
(ωT below 0.6) is far below the tolerances.
"""

from __future__ import annotations

import numpy as np
import pytest

from teleop_design.analysis.delay import delay_margin
from teleop_design.analysis.margins import (
    Margins,
    common_gain_margin,
    gain_margin,
    gain_margins,
    margins,
    min_damping,
    scaled_loop,
    spectral_abscissa,
)
from teleop_design.analysis.poles import spectrum
from teleop_design.errors import RequestError
from teleop_design.models import Channel, Effector, Teleoperator
from teleop_design.params import preset

REL = 1e-9  # exact crossings against bisection of eigenvalue counts (bisected to 1e-12)


def test_paper_section_4_1_gain_limits():
    """Paper §4.1: the effector's Kp limit is 32805 V/m; the teleoperator's Kp,master limit at
    Kp,slave = 10000 V/m is 22806 V/m (both printed to the volt: |error| < 1 V/m); the position
    gains add, so scaling tied gains of 10000 V/m each reaches 32805 V/m in sum."""
    e = gain_margin(Effector(), {"Kp": 1e4}, "Kp")
    assert abs(e.upper_ratio * 1e4 - 32805) < 1.0
    t = gain_margins(Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1e4})
    assert abs(t["master.Kp"].upper_ratio * 1e4 - 22806) < 1.0
    assert t["slave.Kp"].upper_ratio == pytest.approx(t["master.Kp"].upper_ratio, rel=1e-12)
    c = common_gain_margin(Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1e4})
    assert abs(c.upper_ratio * 2e4 - 32805) < 2.0


CASES = [
    dict(id="paper", orders=(5, 5), gains={"master.Kp": 1e4, "slave.Kp": 1e4}),
    dict(id="mixed", orders=(5, 5),
         gains={"master.Kp": 8e3, "slave.Kp": 1.2e4, "master.Kf": 0.02, "slave.Kd": 2.0}),
    dict(id="2+5-Kf", orders=(2, 5),
         gains={"master.Kp": 6e3, "slave.Kp": 6e3, "master.Kf": 0.03, "slave.Kf": 0.01}),
]


def _ref_matrix(ref, case, gains):
    p = preset()
    return ref.teleop_loop(p, p, case["orders"], gains).A


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_gain_margins_against_bisection(ref, case):
    """Each gain's upper stability limit against the first RHP-count change above its nominal
    value (grid up to 20× nominal, bisected), and the lower limit likewise down to 0."""
    t = Teleoperator(master_order=case["orders"][0], slave_order=case["orders"][1])
    gms = gain_margins(t, case["gains"])
    assert set(gms) == {k for k, v in case["gains"].items() if v}
    for name, gm in gms.items():
        nominal = case["gains"][name]

        def A(k, name=name):
            return _ref_matrix(ref, case, {**case["gains"], name: k})

        assert ref.rhp_count(A(nominal)) == 0
        up = ref.scan_crossings(A, np.geomspace(nominal, 20 * nominal, 120))
        if up:
            assert gm.upper_ratio * nominal == pytest.approx(up[0].gain, rel=REL)
        else:
            assert gm.upper_ratio > 20 or np.isinf(gm.upper_ratio)
        down = ref.scan_crossings(A, np.linspace(0.0, nominal, 40))
        if down:
            assert gm.lower_ratio * nominal == pytest.approx(down[-1].gain, rel=REL)
        else:
            assert gm.lower_ratio <= 0


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_common_gain_margin_against_bisection(ref, case):
    """All gains scaled by α: first loss of stability above α = 1 (grid to α = 10, bisected)."""
    t = Teleoperator(master_order=case["orders"][0], slave_order=case["orders"][1])
    cm = common_gain_margin(t, case["gains"])

    def A(a):
        return _ref_matrix(ref, case, {k: a * v for k, v in case["gains"].items()})

    up = ref.scan_crossings(A, np.geomspace(1.0, 10.0, 150))
    assert up, "the case should have a finite common margin"
    assert cm.upper_ratio == pytest.approx(up[0].gain, rel=REL)
    assert cm.name == "scale" and cm.unit == "1"


def test_scaled_loop_is_the_loop_at_scaled_gains():
    t = Teleoperator(master_order=2)
    g = {"master.Kp": 6e3, "slave.Kp": 5e3, "master.Kf": 0.02, "slave.Kd": 3.0}
    sl = scaled_loop(t.closed_loop(g))
    for a in (0.0, 0.7, 2.5):
        want = t.closed_loop({k: a * v for k, v in g.items()}).realize()
        got = sl.realize({"scale": a})
        for x, y in ((got.A, want.A), (got.B, want.B), (got.C, want.C), (got.D, want.D)):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * np.max(np.abs(y)))


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_spectral_abscissa_and_damping_against_eigenvalues(ref, case):
    t = Teleoperator(master_order=case["orders"][0], slave_order=case["orders"][1])
    w = np.linalg.eigvals(_ref_matrix(ref, case, case["gains"]))
    assert spectral_abscissa(t, case["gains"]) == pytest.approx(np.max(w.real), rel=1e-9)
    c = w[np.abs(w.imag) > 1e-9 * np.abs(w)]
    assert min_damping(t, case["gains"]) == pytest.approx(np.min(-c.real / np.abs(c)), rel=1e-8)


def test_margins_summary_and_unstable_loop():
    m = margins(Teleoperator(), {"master.Kp": 1e4, "slave.Kp": 1e4})
    assert isinstance(m, Margins) and m.stable and m.delay_applicable
    d = m.as_dict()
    assert set(d) == {"spectral_abscissa", "min_damping", "gain_margins", "common_gain_margin",
                      "delay_margin"}
    assert set(d["gain_margins"]) == {"master.Kp", "slave.Kp"}
    assert d["common_gain_margin"] == m.common.upper_ratio
    # above the limit: unstable, no stable interval contains the gains
    bad = margins(Teleoperator(), {"master.Kp": 3e4, "slave.Kp": 1e4})
    assert not bad.stable and bad.spectral_abscissa > 0
    assert all(g.upper_ratio is None and g.interval is None for g in bad.gain_margins.values())
    assert bad.common_gain_margin is None and bad.delay_margin == 0.0
    # an effector has no channel
    e = margins(Effector(), {"Kp": 1e4})
    assert e.delay_margin is None and not e.delay_applicable
    with pytest.raises(RequestError, match="every gain is zero"):
        common_gain_margin(Effector(), {})


def test_delay_margin_against_pade(ref):
    """The margin from margins() is delay.py's; at 0.98× and 1.02× of it a Padé [8/8] model of
    the extra delay in both channels is stable and unstable (numpy eigenvalues)."""
    t = Teleoperator()
    g = {"master.Kp": 1e4, "slave.Kp": 1e4}
    m = margins(t, g)
    assert m.delay_margin == pytest.approx(delay_margin(t, g).margin, rel=1e-12)
    p = preset()
    for f, stable in ((0.98, True), (1.02, False)):
        T = f * m.delay_margin
        s = ref.teleop_loop(p, p, (5, 5), g, to_slave=("pade", T, 8), to_master=("pade", T, 8))
        assert (ref.rhp_count(s.A) == 0) is stable


def test_margins_with_exact_delay_against_pade(ref):
    """With a pure-delay channel (0.5 ms each way): the spectral abscissa is the delay system's
    rightmost root, and the common and per-gain margins are the delay system's crossings; all
    three against a Padé [8/8] reference model (eigenvalues, bisection), 1e-7 relative."""
    T = 0.5e-3
    t = Teleoperator(to_slave=Channel("delay", T), to_master=Channel("delay", T))
    g = {"master.Kp": 5e3, "slave.Kp": 5e3}
    p = preset()

    def A(gains):
        return ref.teleop_loop(p, p, (5, 5), gains, to_slave=("pade", T, 8),
                               to_master=("pade", T, 8)).A

    assert spectral_abscissa(t, g) == pytest.approx(ref.spectral_abscissa(A(g)), rel=1e-7)
    cm = common_gain_margin(t, g, delay_search=3.0)
    assert cm.searched_ratio == 3.0
    up = ref.scan_crossings(lambda a: A({k: a * v for k, v in g.items()}),
                            np.linspace(1.0, 3.0, 200))
    assert cm.upper_ratio == pytest.approx(up[0].gain, rel=1e-7)
    gm = gain_margin(t, g, "master.Kp", delay_search=2.5)
    up = ref.scan_crossings(lambda k: A({**g, "master.Kp": k}), np.linspace(5e3, 1.25e4, 200))
    assert gm.upper_ratio * 5e3 == pytest.approx(up[0].gain, rel=1e-7)


def test_bad_delay_search():
    t = Teleoperator(to_slave=Channel("delay", 1e-3), to_master=Channel("delay", 1e-3))
    with pytest.raises(RequestError, match="delay_search"):
        common_gain_margin(t, {"master.Kp": 1e3, "slave.Kp": 1e3}, delay_search=0.5)


# --------------------------------------------------------------------------- the decision (issue 7)


def _loop_of(A: np.ndarray):
    """A bare closed loop dx/dt = A x (no inputs, no outputs, no gains)."""
    from teleop_design.models import Affine, ClosedLoop, Signal

    n = A.shape[0]
    z = np.zeros((n, 0))
    return ClosedLoop(np.eye(n), Affine(A), Affine(z), Affine(z.T), Affine(np.zeros((0, 0))),
                      (), {}, tuple(Signal(f"x{i}", "1") for i in range(n)), (), (), n)


def test_stability_is_decided_from_the_backward_error_or_said_undecided():
    """A = Q diag(λ, −1, −2) Qᵀ with a dense orthogonal Q: a normal matrix, so its distance
    to a matrix with a pole on the axis is β = |λ| exactly, and the eigenvalues' backward
    error is δ = 10·3·ε·‖A‖₂ = 1.3e-14 rad/s. λ = −1e-10 is decided stable (β ≫ 2δ),
    λ = +1e-10 unstable, and λ = −1e-16 (β < 2δ) is truly stable but not decidable from
    float64 eigenvalues: "undecided" with the reason, rather than a verdict that contradicts
    the spectral abscissa."""
    Q, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((3, 3)))
    out = {}
    for lam in (-1e-10, 1e-10, -1e-16):
        sp = spectrum(_loop_of(Q @ np.diag([lam, -1.0, -2.0]) @ Q.T))
        out[lam] = sp
        assert sp.tol == pytest.approx(10 * 3 * np.finfo(float).eps * 2.0, rel=1e-6)
        # β = |λ| up to the rounding of forming A (ε‖A‖ ≈ 4e-16)
        assert sp.distance == pytest.approx(abs(lam), abs=2e-15)
    assert out[-1e-10].stability == "stable" and out[-1e-10].stable
    assert out[1e-10].stability == "unstable" and not out[1e-10].stable
    assert out[-1e-16].stability == "undecided" and not out[-1e-16].stable
    assert "imaginary axis" in out[-1e-16].reason
    assert out[-1e-10].reason is None


def test_a_double_pole_does_not_blur_the_decision():
    """fig9a's two identical lags make a (nearly defective) double pole at −19.27 rad/s whose
    eigenvalue condition number is 5e10 with one BLAS kernel and larger with another, so a
    first-order bound κ·δ per pole (8 rad/s, or beyond 19 rad/s) flips with the kernel. The
    old rule applied 5e10 × |largest pole| × 1e-12 = 270 rad/s to every pole and said "not
    stable". The distance to the axis does not depend on eigenvectors: σ_min(A_b − jωI) at
    ω = 0 alone is about |−2.65|/κ(−2.65) ≫ 2δ ≈ 1e-10 rad/s."""
    ch = Channel("lag", 0.0519)
    t = Teleoperator(to_slave=ch, to_master=ch)
    sp = spectrum(t.closed_loop({"slave.Kp": 1e4}))
    assert sp.condition > 1e9
    assert sp.stability == "stable"
    assert sp.distance > 1e3 * 2 * sp.tol


# --------------------------------------------------------------------------- one input form


def test_analyses_take_a_system_with_gains_or_a_loop():
    # A system closed with gains and the loop itself go through the same numbers: every
    # result is the same to the last bit.
    from teleop_design.analysis.delay import delay_limits, delay_spectrum
    from teleop_design.analysis.margins import margins, min_damping
    from teleop_design.analysis.path import path_along
    from teleop_design.analysis.simulate import simulate

    g = {"master.Kp": 2e3, "slave.Kp": 2e3, "master.Kd": 5.0, "slave.Kd": 5.0}
    t = Teleoperator()
    loop = t.closed_loop(g)
    a, b = margins(t, g), margins(loop)
    assert a.gain_margins == b.gain_margins and a.common == b.common
    assert a.spectral_abscissa == b.spectral_abscissa
    assert a.delay_applicable and not b.delay_applicable and b.delay_margin is None
    np.testing.assert_array_equal(spectrum(t, g).poles, spectrum(loop).poles)
    assert min_damping(t, g) == min_damping(loop)
    p, q = path_along(t, g, "Kp"), path_along(loop, None, "Kp")
    np.testing.assert_array_equal(p.A0, q.A0)
    np.testing.assert_array_equal(p.A1, q.A1)
    with pytest.raises(RequestError) as e:
        path_along(loop, None, "slave.Ke")  # a parameter needs the system
    assert e.value.key == "vary"
    # a loop's gains change its nominal ones; a system's missing gains are 0
    half = {"master.Kp": 1e3}
    np.testing.assert_array_equal(spectrum(loop, half).poles,
                                  spectrum(t, {**g, **half}).poles)
    delayed = Teleoperator().with_delay(2e-3)
    dl = delayed.closed_loop(g)
    assert delay_spectrum(delayed, g).roots.tolist() == delay_spectrum(dl).roots.tolist()
    assert delay_limits(delayed, "master.Kp", 1.0, 4e3, gains=g) == delay_limits(
        dl, "master.Kp", 1.0, 4e3)

    def push(t: float, z: np.ndarray) -> np.ndarray:
        return np.array([1.0, 0.0])

    s1 = simulate(t, push, 0.01, step=1e-4, gains=g)
    s2 = simulate(loop, push, 0.01, step=1e-4)
    np.testing.assert_array_equal(s1.z, s2.z)
    for bad in (None, "Teleoperator"):
        with pytest.raises(RequestError) as e:
            margins(bad)
        assert e.value.key == "system"
