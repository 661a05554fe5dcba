"""Exact imaginary-axis crossings against independent routes and the paper's numbers.

Every crossing that ``teleop_design.analysis.crossings`` reports is checked three ways, none of
which uses the library's crossing code:

(a) python-control's gain margins (``control.stability_margins(..., returnall=True)``) of the
    SISO loop along the varied quantity, built from the independent reference model in
    ``conftest.py`` with that gain's feedback broken (or, for ``Ke`` and ``K4``, the physical
    spring cut out and replaced by a force port);
(b) numpy eigenvalues of the library's closed-loop matrix on both sides of the crossing,
    ``k ∓ 1e-6·|k|``: the number of right-half-plane poles changes by 2 (a complex pair), or 1
    (a real pole at ω = 0, or a pole through infinity), in the reported direction;
(c) an eigenvalue scan of the RHP count over a grid with every change bisected to 1e-12
    relative (for the first loss of stability this is bisection on the sign of the spectral
    abscissa); the exact crossings must agree with it to 1e-9 relative, the issue's promise.

The closed-loop matrix for (b) and (c) is rebuilt from the model at each value (parameters
through ``Params.replace``), never taken from ``analysis.path``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import control
import numpy as np
import pytest

from teleop_design.analysis.crossings import crossings, stability_limits
from teleop_design.analysis.path import path_along
from teleop_design.errors import RequestError
from teleop_design.models import Channel, Effector, Teleoperator
from teleop_design.params import preset

T_LAG = 0.5e-3  # s, each direction: the benchmarks' twelfth-order model (paper section 5)
REL_EXACT = 1e-9  # the issue's promise on the crossing gain
REL_PYCONTROL = 1e-9  # beyond python-control's own error, estimated per crossing (see (a))
OMEGA_MAX_PHYSICAL = 1e6  # rad/s; the fastest pole of the paper's model is ~5e3 rad/s


def _pos(lo: float, hi: float, n: int = 500) -> np.ndarray:
    return np.geomspace(lo, hi, n)


def _both(lo: float, hi: float, n: int = 300) -> np.ndarray:
    g = np.geomspace(lo, hi, n)
    return np.concatenate([-g[::-1], g])


@dataclass(frozen=True)
class Case:
    """One path: the system, fixed gains, the varied name, the range and how to check it."""

    id: str
    make: Callable[[], object]
    gains: dict
    vary: str
    grid: np.ndarray
    method: str
    low: float = 0.0
    high: float = np.inf
    loop: Callable[[object], object] | None = None
    """``ref -> L`` with the characteristic equation ``1 + k·L(s) = 0`` along the path."""


def _lag():
    return Teleoperator(to_slave=Channel("lag", T_LAG), to_master=Channel("lag", T_LAG))


def _pade():
    return Teleoperator(to_slave=Channel("pade", T_LAG, 2), to_master=Channel("pade", T_LAG, 2))


P = preset()
TK = {"master.Kp": 1e4, "slave.Kp": 1e4}
KF_BOTH = {**TK, "master.Kf": 0.05, "slave.Kf": 0.05}


def _eff_loop(order, gains, brk):
    return lambda ref: ref.siso(ref.effector_loop(P, order, gains, brk), "e_inj", "meas", -1.0)


def _tele_loop(gains, brk, ch=("none",)):
    return lambda ref: ref.siso(
        ref.teleop_loop(P, P, (5, 5), gains, ch, ch, brk), "m_inj", "meas", -1.0
    )


CASES = [
    Case("eff5-Kp", lambda: Effector(P, 5), {}, "Kp", _pos(1.0, 1e7), "exact",
         loop=_eff_loop(5, {}, "Kp")),
    Case("eff5-Kf", lambda: Effector(P, 5), {"Kp": 1e4}, "Kf", _pos(1e-5, 1e3), "exact",
         loop=_eff_loop(5, {"Kp": 1e4}, "Kf")),
    Case("eff3-Kp", lambda: Effector(P, 3), {}, "Kp", _pos(1.0, 1e7), "exact",
         loop=_eff_loop(3, {}, "Kp")),
    Case("eff3-Kf", lambda: Effector(P, 3), {"Kp": 1e4}, "Kf", _pos(1e-5, 1e3), "exact",
         loop=_eff_loop(3, {"Kp": 1e4}, "Kf")),
    # Order 2 with a force sensor is a descriptor loop; only negative gains destabilize it
    # (see test_order2_closed_form), so the range is the whole real line.
    Case("eff2-Kf", lambda: Effector(P, 2), {"Kp": 1e4}, "Kf", _both(1e-4, 1e4), "exact",
         low=-np.inf, loop=_eff_loop(2, {"Kp": 1e4}, "Kf")),
    Case("eff2-Kp", lambda: Effector(P, 2), {"Kf": 0.1}, "Kp", _both(1e-2, 1e7), "exact",
         low=-np.inf, loop=_eff_loop(2, {"Kf": 0.1}, "Kp")),
    Case("eff5-K4", lambda: Effector(P, 5), {"Kp": 2e4, "Kf": 0.05}, "K4", _pos(1e2, 1e9),
         "exact", low=1.0,
         loop=lambda ref: ref.siso(
             ref.effector_loop(P, 5, {"Kp": 2e4, "Kf": 0.05}, None, k4_port=True),
             "e_w4", "e_d4")),
    Case("eff5-M5", lambda: Effector(P, 5), {"Kp": 3.2e4}, "M5", _pos(0.1, 1e3, 300),
         "continuation", high=1e3),
    Case("tele-master.Kp", Teleoperator, {"slave.Kp": 1e4}, "master.Kp", _pos(1.0, 1e7),
         "exact", loop=_tele_loop({"slave.Kp": 1e4}, "master.Kp")),
    Case("tele-master.Kf", Teleoperator, TK, "master.Kf", _pos(1e-5, 1e3), "exact",
         loop=_tele_loop(TK, "master.Kf")),
    # Tied Kp without a channel is rank one: both sides' terms share cᵀ = x3s − x3m.
    Case("tele-Kp-tied", Teleoperator, {}, "Kp", _pos(1.0, 1e7), "exact"),
    # With channels (or for Kf, local to each side) the tied gain has rank two.
    Case("tele-lag-Kp-tied", _lag, {}, "Kp", _pos(1.0, 1e7), "kronecker"),
    Case("tele-Kf-tied", Teleoperator, TK, "Kf", _pos(1e-5, 1e3), "kronecker"),
    Case("tele-lag-master.Kp", _lag, {"slave.Kp": 1e4}, "master.Kp", _pos(1.0, 1e7), "exact",
         loop=_tele_loop({"slave.Kp": 1e4}, "master.Kp", ("lag", T_LAG))),
    Case("tele-pade-master.Kp", _pade, {"slave.Kp": 1e4}, "master.Kp", _pos(1.0, 1e7), "exact",
         loop=_tele_loop({"slave.Kp": 1e4}, "master.Kp", ("pade", T_LAG, 2))),
    Case("tele-slave.Ke", Teleoperator, KF_BOTH, "slave.Ke", _pos(1e2, 1e10), "exact",
         loop=lambda ref: ref.siso(ref.teleop_loop(P, P, (5, 5), KF_BOTH), "F_e", "s_x5")),
    Case("tele-master.K4", Teleoperator, {"master.Kp": 1e4, "slave.Kp": 2.4e4}, "master.K4",
         _pos(1e2, 1e9), "exact", low=1.0),
    Case("tele-M5-tied", Teleoperator, {"master.Kp": 1.62e4, "slave.Kp": 1.62e4}, "M5",
         _pos(0.1, 1e3, 300), "continuation", high=1e3),
]
IDS = [c.id for c in CASES]


def _path(case: Case):
    return path_along(case.make(), case.gains, case.vary)


def _matrix(case: Case, ref) -> Callable[[float], np.ndarray]:
    system = case.make()
    return lambda k: ref.closed_matrix(system, case.gains, case.vary, k)


_SCANS: dict[str, list] = {}


def _scan(case: Case, ref) -> list:
    if case.id not in _SCANS:
        _SCANS[case.id] = ref.scan_crossings(_matrix(case, ref), case.grid)
    return _SCANS[case.id]


# --------------------------------------------------------------------------- (c) scan + bisection


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_crossings_agree_with_eigenvalue_bisection(case: Case, ref) -> None:
    found = crossings(_path(case), case.low, case.high)
    scan = [s for s in _scan(case, ref) if case.low <= s.gain <= case.high]
    assert scan, "the case must have at least one crossing to be a test"
    assert len(found) == len(scan), (found, scan)
    for c, s in zip(found, scan):
        assert c.gain == pytest.approx(s.gain, rel=REL_EXACT)
        assert c.direction == s.direction
        assert c.method == case.method


# --------------------------------------------------------------------------- (b) both sides


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_rhp_count_changes_across_each_crossing(case: Case, ref) -> None:
    matrix = _matrix(case, ref)
    found = crossings(_path(case), case.low, case.high)
    assert found
    for c in found:
        h = 1e-6 * abs(c.gain)
        before, after = ref.rhp_count(matrix(c.gain - h)), ref.rhp_count(matrix(c.gain + h))
        pair = 2 if 0 < c.omega < np.inf else 1
        assert after - before == (pair if c.direction == "unstable" else -pair), c


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_crossing_frequency_is_the_pole_on_the_axis(case: Case, ref) -> None:
    matrix = _matrix(case, ref)
    for c in crossings(_path(case), case.low, case.high):
        if not np.isfinite(c.omega):
            # A pole through infinity: it grows without bound as k approaches the crossing.
            near = np.max(np.abs(np.linalg.eigvals(matrix(c.gain + 1e-7 * abs(c.gain)))))
            far = np.max(np.abs(np.linalg.eigvals(matrix(c.gain + 1e-2 * abs(c.gain)))))
            assert near > 1e4 * far
            continue
        lam = np.linalg.eigvals(matrix(c.gain))
        j = int(np.argmin(np.abs(lam.real)))
        scale = np.max(np.abs(lam))
        # the crossing pole sits on the axis to the resolution of the eigenvalues
        assert abs(lam[j].real) <= 1e-6 * scale
        assert abs(lam[j].imag) == pytest.approx(c.omega, rel=1e-6, abs=1e-6 * scale)


# --------------------------------------------------------------------------- (a) python-control


@pytest.mark.parametrize("case", [c for c in CASES if c.loop], ids=[c.id for c in CASES if c.loop])
def test_crossings_agree_with_python_control_gain_margins(case: Case, ref) -> None:
    L = case.loop(ref)
    # 1 + k L = 0 for k > 0 are python-control's gain margins of L; for k < 0 those of −L.
    pc = [(g, w) for g, w in ref.gain_margins(L)] + [(-g, w) for g, w in ref.gain_margins(-L)]
    # python-control finds phase crossovers at ω > 0 only; it also reports spurious roots of
    # its high-degree polynomial far above every pole of the model (|ω| > 1e6 rad/s).
    pc = [(g, w) for g, w in pc if 0 < w < OMEGA_MAX_PHYSICAL]
    # A real pole through s = 0 where 1 + k L(0) = 0: python-control's DC gain.
    dc = float(np.real(control.dcgain(L)))
    if np.isfinite(dc) and dc != 0:
        pc.append((-1.0 / dc, 0.0))
    pc = sorted((g, w) for g, w in pc if case.low <= g <= case.high)
    ours = [c for c in crossings(_path(case), case.low, case.high) if np.isfinite(c.omega)]
    assert pc, "the case must have a crossing python-control can see"
    assert len(ours) == len(pc), (ours, pc)
    for c, (g, w) in zip(ours, pc):
        # python-control's gain is only as good as its phase-crossover frequency, a root of a
        # polynomial of degree 2n (24 here) whose accuracy varies with the BLAS kernel (1e-10
        # to 2e-9 relative seen on the tele-slave.Ke loop). Its error is estimated for each
        # crossing, independently of the library, by one Newton step of Im L(jω) = 0 on the
        # state-space frequency response; the tolerance is the promise plus that error.
        err = abs(_newton_refined_gain(L, w) - g) / abs(g) if w > 0 else 0.0
        assert c.gain == pytest.approx(g, rel=REL_PYCONTROL + 2.0 * err)
        assert c.omega == pytest.approx(w, rel=1e-6, abs=1e-9)


def _newton_refined_gain(L, w: float) -> float:
    """``k = −1/L(jω*)`` at the phase crossover ``ω*`` refined from ``w`` by one Newton step.

    ``L`` is evaluated from its state space (a linear solve at ``s = jω``, accurate to the
    conditioning of ``jωI − A``); the derivative of ``Im L`` is a central difference with
    step ``1e-6·w``, whose O(h²) error leaves the Newton step's quadratic convergence intact
    to far below the error being estimated.
    """
    def f(om: float) -> complex:
        return complex(L(1j * om))

    h = 1e-6 * w
    slope = (f(w + h).imag - f(w - h).imag) / (2.0 * h)
    w_star = w - f(w).imag / slope
    return -1.0 / f(w_star).real


# --------------------------------------------------------------------------- stable intervals


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_stable_intervals_agree_with_eigenvalues(case: Case, ref) -> None:
    lim = stability_limits(_path(case), case.low, case.high)
    matrix = _matrix(case, ref)
    finite = case.grid[(case.grid >= case.low) & (case.grid <= case.high)]
    for k in finite[::7]:
        inside = any(a < k < b for a, b in lim.stable_intervals)
        on_edge = any(abs(k - c.gain) <= 1e-6 * abs(k) for c in lim.crossings)
        if on_edge:
            continue
        stable = ref.spectral_abscissa(matrix(k)) < 0
        assert inside == stable, (k, lim.stable_intervals)


# --------------------------------------------------------------------------- the paper


def test_paper_effector_limit() -> None:
    # Paper, section 4.1: "the poles due to the actuator/structure interactions cross the
    # imaginary axis at a gain of 32805 volts/meter for the effector system" (Figure 4(A):
    # fifth order, Kf = Kd = 0, varying Kp). The paper gives integers, and its two values
    # (32805 and 22806 at Kp,slave = 10000) differ by 9999 although its own sum rule, exact
    # for this model (test_sum_rule_by_independent_bisection), makes them differ by 10000:
    # one of them was truncated, not rounded. No limit meets both to 0.5 V/m (that would need
    # 32805.5 exactly), so each is compared to within one unit of its last digit, 1 V/m.
    cs = crossings(path_along(Effector(P, 5), {}, "Kp"))
    assert len(cs) == 1 and cs[0].direction == "unstable"
    assert abs(cs[0].gain - 32805) < 1.0


def test_paper_teleoperator_limit() -> None:
    # Paper, section 4.1 / Figure 7(A): tenth order, Kf = 0, Kp,slave = 10000 V/m, varying
    # Kp,master: "reduced to 22806 volts/meter for the force reflective system".
    cs = crossings(path_along(Teleoperator(), {"slave.Kp": 1e4}, "master.Kp"))
    assert len(cs) == 1 and cs[0].direction == "unstable"
    assert abs(cs[0].gain - 22806) < 1.0  # see test_paper_effector_limit


def _limit_by_bisection(ref, A_of_k, hi: float) -> float:
    """First loss of stability in (0, hi): bisection on the sign of the spectral abscissa."""
    return ref.bisect(lambda k: ref.spectral_abscissa(A_of_k(k)) > 0, 1.0, hi, rtol=1e-12)


@pytest.mark.parametrize("kp_slave", [2e3, 1e4, 2e4])
def test_sum_rule_by_independent_bisection(ref, kp_slave: float) -> None:
    # Paper, section 4.1: "The sum of the position gains of the master and slave however is
    # identical to the value for the effector." Why it is exact (identical sides, no channel,
    # Kf local, Kd = 0): with P(s) the effector's u -> x3, x3m = P um, x3s = P us and
    # um = Kpm (x3s − x3m), us = Kps (x3m − x3s). The difference d = x3m − x3s obeys
    # (1 + (Kpm + Kps) P) d = 0: the effector's loop at Kp = Kpm + Kps. The other mode,
    # Kps x3m + Kpm x3s, sees no feedback (the open-loop poles: the paper's triads).
    # Checked here on the reference model by bisection, independently of the library.
    eff = _limit_by_bisection(ref, lambda k: ref.effector_loop(P, 5, {"Kp": k}).A, 1e6)
    tele = _limit_by_bisection(
        ref, lambda k: ref.teleop_loop(P, P, (5, 5), {"master.Kp": k, "slave.Kp": kp_slave}).A,
        1e6,
    )
    assert tele + kp_slave == pytest.approx(eff, rel=1e-9)
    # and the library's exact values obey it too, at the same frequency (the same mode)
    ce = crossings(path_along(Effector(P, 5), {}, "Kp"))[0]
    ct = crossings(path_along(Teleoperator(), {"slave.Kp": kp_slave}, "master.Kp"))[0]
    assert ct.gain + kp_slave == pytest.approx(ce.gain, rel=1e-9)
    assert ct.omega == pytest.approx(ce.omega, rel=1e-9)
    assert ce.gain == pytest.approx(eff, rel=1e-9)


def test_tied_gain_limit_is_half_the_effector_limit() -> None:
    # Same argument as the sum rule with Kpm = Kps = k: the limit is 2k = the effector's.
    ce = crossings(path_along(Effector(P, 5), {}, "Kp"))[0]
    ct = crossings(path_along(Teleoperator(), {}, "Kp"))[0]
    assert 2 * ct.gain == pytest.approx(ce.gain, rel=1e-9)


# --------------------------------------------------------------------------- closed forms


def _order2_coefficients(p, Kp: float, Kf: float) -> tuple[float, float, float]:
    """``m s² + b s + k`` of the order-2 effector under u = −Kp x − Kf F (model.md 1, 3.2).

    With a = Km G / R: Mt v' = a u − Bt v − KL x and F = ML v' + BL v + KL x (F_ext = 0), so
    (Mt + a Kf ML) v' = −(Bt + a Kf BL) v − (KL + a Kp + a Kf KL) x.
    """
    a = p.Km * p.G / p.R
    Mt = p.Jm * p.G**2 + p.M3 + p.M5 + p.M6
    Bt = p.Bm * p.G**2 + p.B5 + p.B6 + (p.Km * p.G) ** 2 / p.R
    ML, BL, KL = p.M5 + p.M6, p.B5 + p.B6, p.K5 + p.Ke
    return Mt + a * Kf * ML, Bt + a * Kf * BL, KL + a * Kp + a * Kf * KL


def test_order2_closed_form() -> None:
    # A quadratic m s² + b s + k is stable iff m, b, k share a sign. Along Kf (Kp = 1e4):
    # m = 0 at Kf = −Mt/(a ML) (a pole through infinity, stable above), k = 0 at
    # Kf = −(KL + a Kp)/(a KL) (a real pole through 0; stable below, where m, b, k < 0), and
    # b = 0 at Kf = −Bt/(a BL) lies where m < 0 < k: real roots ±√(−k/m), no crossing there.
    p = P
    a = p.Km * p.G / p.R
    Mt, Bt, _ = _order2_coefficients(p, 1e4, 0.0)
    ML, BL, KL = p.M5, p.B5, p.K5
    k_mass, k_damp, k_stiff = -Mt / (a * ML), -Bt / (a * BL), -(KL + a * 1e4) / (a * KL)
    assert k_stiff < k_damp < k_mass < 0
    lim = stability_limits(path_along(Effector(p, 2), {"Kp": 1e4}, "Kf"), -np.inf, np.inf)
    assert [c.omega for c in lim.crossings] == [0.0, np.inf]
    assert lim.crossings[0].gain == pytest.approx(k_stiff, rel=1e-9)
    assert lim.crossings[0].direction == "unstable"
    assert lim.crossings[1].gain == pytest.approx(k_mass, rel=1e-9)
    assert lim.crossings[1].direction == "stable"
    (i1, i2) = lim.stable_intervals
    assert i1[0] == -np.inf and i1[1] == pytest.approx(k_stiff, rel=1e-9)
    assert i2[0] == pytest.approx(k_mass, rel=1e-9) and i2[1] == np.inf
    # Along Kp (Kf = 0.1): only k changes sign, at Kp = −KL (1 + a Kf)/a.
    cs = crossings(path_along(Effector(p, 2), {"Kf": 0.1}, "Kp"), -np.inf, np.inf)
    assert len(cs) == 1 and cs[0].omega == 0.0 and cs[0].direction == "stable"
    assert cs[0].gain == pytest.approx(-KL * (1 + a * 0.1) / a, rel=1e-9)


def test_order2_poles_match_closed_form() -> None:
    # Poles of the descriptor loop equal the roots of m s² + b s + k (derived above).
    for kp, kf in [(1e4, 0.0), (1e4, 0.3), (3e3, -0.1), (5e4, 2.0)]:
        m, b, k = _order2_coefficients(P, kp, kf)
        want = np.sort_complex(np.roots([m, b, k]))
        got = np.sort_complex(np.linalg.eigvals(
            Effector(P, 2).closed_loop({"Kp": kp, "Kf": kf}).realize().A))
        np.testing.assert_allclose(got, want, rtol=1e-10)


# --------------------------------------------------------------------------- ranges and errors


def test_range_keeps_only_crossings_inside() -> None:
    path = path_along(_lag(), {"slave.Kp": 1e4}, "master.Kp")
    every = crossings(path)
    assert len(every) == 3
    mid = crossings(path, 0.5 * (every[0].gain + every[1].gain), 0.5 * (every[1].gain + every[2].gain))
    assert mid == (every[1],)


@pytest.mark.parametrize("low, high", [(2.0, 1.0), (1.0, 1.0), (np.nan, 1.0), (0.0, np.nan)])
def test_bad_range_is_a_request_error(low: float, high: float) -> None:
    with pytest.raises(RequestError, match="range"):
        crossings(path_along(Effector(P, 5), {}, "Kp"), low, high)


# --------------------------------------------------------------------------- known defect


def test_tied_K4_has_no_spurious_crossings(ref) -> None:
    # K4 on both sides of a teleoperator: A1 has rank 2, so the library uses its Kronecker
    # method. As K4 -> inf the structure becomes rigid: the poles tend to those of the
    # rigid-structure model plus a structural pair of real part ~ −B4/2 (1/Md + 1/M5) < 0,
    # so no crossing exists beyond the range where eigenvalues still resolve the real parts
    # (checked: spectral abscissa −2.655 rad/s from K4 = 1e9 to 1e12 N/m). The eigenvalue
    # scan over [1e2, 1e12] N/m is the reference.
    system = Teleoperator()
    gains = {"master.Kp": 1e4, "slave.Kp": 2.4e4}
    matrix = lambda k: ref.closed_matrix(system, gains, "K4", k)  # noqa: E731
    for k in (1e9, 1e12):
        assert ref.spectral_abscissa(matrix(k)) < -1.0
    scan = ref.scan_crossings(matrix, _pos(1e2, 1e12, 400))
    found = crossings(path_along(system, gains, "K4"), 1.0)
    assert [c.gain for c in found] == pytest.approx([s.gain for s in scan], rel=REL_EXACT)


def test_no_spurious_rank_one_crossing_far_beyond_the_poles() -> None:
    # Found by test_properties: master Sp = 0.75, master.Kp = 0, varying slave.Kp reported a
    # second crossing at 1.7e25 V/m and 2.7e8 rad/s. Reference by structure: with the
    # master's gains all zero nothing feeds back through the master, which only supplies the
    # slave's reference, so the loop along slave.Kp is the effector's loop along Kp (the
    # slave has Table 1 values). For k -> inf three branches (relative degree 3 of u -> x3)
    # leave along asymptotes at ±60° and 180°: once unstable, the loop never recovers.
    tele = crossings(path_along(Teleoperator(master=P.replace(Sp=0.75)), {}, "slave.Kp"))
    eff = crossings(path_along(Effector(P, 5), {}, "Kp"))
    assert [c.gain for c in tele] == pytest.approx([c.gain for c in eff], rel=REL_EXACT)
    assert [c.direction for c in tele] == ["unstable"]

