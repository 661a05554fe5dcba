"""Root loci: sorted, continuous branches; start poles; zeros where the branches end;
crossings on the gain grid; explicit gains. Poles are checked against numpy eigenvalues of
the closed-loop matrix rebuilt from the model, zeros against python-control's zeros of the
independent reference loop (``conftest.py``)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from teleop_design.analysis.locus import root_locus
from teleop_design.analysis.path import path_along
from teleop_design.errors import RequestError
from teleop_design.models import Channel, Effector, Teleoperator
from teleop_design.params import preset

P = preset()
T_LAG = 0.5e-3  # s
TK = {"master.Kp": 1e4, "slave.Kp": 1e4}
KF_BOTH = {**TK, "master.Kf": 0.05, "slave.Kf": 0.05}
LAG = dict(to_slave=Channel("lag", T_LAG), to_master=Channel("lag", T_LAG))

# id, system, gains, vary, low, high, reference SISO loop (1 + k L = 0) or None
CASES = [
    ("eff5-Kp", lambda: Effector(P, 5), {}, "Kp", 0.0, np.inf,
     lambda ref: ref.siso(ref.effector_loop(P, 5, {}, "Kp"), "e_inj", "meas", -1.0)),
    ("eff5-Kf", lambda: Effector(P, 5), {"Kp": 1e4}, "Kf", 0.0, np.inf,
     lambda ref: ref.siso(ref.effector_loop(P, 5, {"Kp": 1e4}, "Kf"), "e_inj", "meas", -1.0)),
    ("eff3-Kp", lambda: Effector(P, 3), {}, "Kp", 0.0, np.inf,
     lambda ref: ref.siso(ref.effector_loop(P, 3, {}, "Kp"), "e_inj", "meas", -1.0)),
    ("eff2-Kf-descriptor", lambda: Effector(P, 2), {"Kp": 1e4}, "Kf", 0.0, np.inf,
     lambda ref: ref.siso(ref.effector_loop(P, 2, {"Kp": 1e4}, "Kf"), "e_inj", "meas", -1.0)),
    ("tele-master.Kp", Teleoperator, {"slave.Kp": 1e4}, "master.Kp", 0.0, np.inf,
     lambda ref: ref.siso(ref.teleop_loop(P, P, (5, 5), {"slave.Kp": 1e4}, brk="master.Kp"),
                          "m_inj", "meas", -1.0)),
    ("tele-lag-master.Kp", lambda: Teleoperator(**LAG), {"slave.Kp": 1e4}, "master.Kp", 0.0,
     np.inf,
     lambda ref: ref.siso(ref.teleop_loop(P, P, (5, 5), {"slave.Kp": 1e4}, ("lag", T_LAG),
                                          ("lag", T_LAG), "master.Kp"), "m_inj", "meas", -1.0)),
    ("tele-slave.Ke", Teleoperator, KF_BOTH, "slave.Ke", 0.0, np.inf,
     lambda ref: ref.siso(ref.teleop_loop(P, P, (5, 5), KF_BOTH), "F_e", "s_x5")),
    ("tele-Kp-tied-lag", lambda: Teleoperator(**LAG), {}, "Kp", 0.0, np.inf, None),
    ("eff5-M5", lambda: Effector(P, 5), {"Kp": 3.2e4}, "M5", 0.0, 1e3, None),
    ("tele-K4-tied", Teleoperator, {"master.Kp": 1e4, "slave.Kp": 2.4e4}, "K4", 1.0, np.inf,
     None),
]
IDS = [c[0] for c in CASES]

_LOCI: dict[str, object] = {}


def _locus(case):
    if case[0] not in _LOCI:
        _, make, gains, vary, low, high, _ = case
        _LOCI[case[0]] = root_locus(path_along(make(), gains, vary), low, high)
    return _LOCI[case[0]]


def _moves(poles: np.ndarray) -> np.ndarray:
    """The library's step measure (root_locus docstring): |Δp| / (|p| + 1e-3·spectral radius)."""
    floor = 1e-3 * np.max(np.abs(poles))
    return np.max(np.abs(np.diff(poles, axis=0)) / (np.abs(poles[:-1]) + floor), axis=1)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_gains_sorted_and_crossings_on_the_grid(case) -> None:
    r = _locus(case)
    assert np.all(np.diff(r.gains) > 0)
    assert r.gains[0] == pytest.approx(max(case[4], 0.0), abs=1e-5 * P.M5)  # M5: lower 1e-6·M5
    assert r.poles.shape == (r.gains.size, r.poles.shape[1])
    for c in r.limits.crossings:
        assert np.min(np.abs(r.gains - c.gain)) <= 1e-12 * abs(c.gain), c


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_branches_are_continuous(case) -> None:
    # The adaptive refinement promises a largest relative move of max_step = 0.03 per step
    # (unless it ran out of max_points = 3000); a pole passing through infinity (ω = ∞) is
    # the one jump the criterion cannot meet.
    r = _locus(case)
    assert r.gains.size < 3000
    moves = _moves(r.poles)
    assert np.max(moves) <= 0.03
    # each row is closed under conjugation (a real matrix), branch by branch sorted
    for row in r.poles[:: max(1, r.gains.size // 20)]:
        np.testing.assert_allclose(np.sort_complex(row.conj()), np.sort_complex(row),
                                   rtol=1e-9, atol=1e-9 * np.max(np.abs(row)))


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_rows_are_the_eigenvalues_and_start_is_the_first_row(case, ref) -> None:
    _, make, gains, vary, *_ = case
    r = _locus(case)
    system = make()
    np.testing.assert_array_equal(r.start, r.poles[0])
    for i in sorted({0, r.gains.size // 3, r.gains.size // 2, r.gains.size - 1}):
        k = r.gains[i]
        # to 1e-10 relative, or to what the matrix determines where its eigenvalues are
        # ill-conditioned (K4 = 4e10 N/m at the end of the tied-K4 locus: κ·eps·‖A‖ ~ 2e-7)
        assert ref.poles_agree(r.poles[i], ref.closed_matrix(system, gains, vary, k)), (i, k)


@pytest.mark.parametrize("case", [c for c in CASES if c[6]], ids=[c[0] for c in CASES if c[6]])
def test_zeros_match_python_control_and_end_the_branches(case, ref) -> None:
    r = _locus(case)
    L = case[6](ref)
    want = control.zeros(L)
    want = want[np.abs(want) < 1e7]  # python-control's numerically infinite zeros
    assert r.zeros is not None
    assert ref.pole_error(r.zeros, want) < 1e-7
    span = np.max(np.abs(r.start))
    # At a gain 1e6 times larger every finite zero has a branch within 1e-5 of it (1e-3 for
    # those beyond the span: −8.2e4 rad/s is then 3.4e-4 away), the distance falling like
    # 1/k, while the n − m other branches have left for infinity.
    far = root_locus(path_along(case[1](), case[2], case[3]), gains=np.array([1e6 * r.gains[-1]]))
    row = far.poles[0]
    m = r.zeros.size
    for z in r.zeros:
        assert np.min(np.abs(row - z)) <= (1e-5 if abs(z) <= span else 1e-3) * abs(z), z
    if m:
        dist_to_zeros = np.array([np.min(np.abs(r.zeros - p)) for p in row])
        assert np.sum(dist_to_zeros > 1e-2 * np.abs(row)) == row.size - m
    else:
        assert np.min(np.abs(row)) > 1e2 * np.max(np.abs(r.start))


@pytest.mark.parametrize("case", [c for c in CASES if c[6]], ids=[c[0] for c in CASES if c[6]])
def test_default_locus_ends_close_to_the_zeros(case) -> None:
    r = _locus(case)
    assert r.zeros is not None
    # The branches end at the zeros. root_locus promises that with high = inf it "follows the
    # branches until they are close to their end": every zero within the span of the
    # starting poles has a branch within 1 % of it at the last value (zeros far beyond the
    # starting poles, like −8.2e4 rad/s of order 5 along Kf, are reached only at far larger
    # gains; the distance of a branch falls like 1/k). Zeros that coincide with poles (the
    # teleoperator's pole-zero-pole triads, paper section 4.1) stay put.
    span = np.max(np.abs(r.start))
    for z in r.zeros[np.abs(r.zeros) <= span]:
        assert np.min(np.abs(r.poles[-1] - z)) <= 1e-2 * abs(z), (z, r.gains[-1])


def test_explicit_gains_are_sorted_and_exact(ref) -> None:
    system = Teleoperator(**LAG)
    path = path_along(system, {"slave.Kp": 1e4}, "master.Kp")
    ks = np.random.default_rng(3).uniform(0.0, 6e4, 50)
    r = root_locus(path, gains=ks)
    np.testing.assert_array_equal(r.gains, np.sort(ks))
    for i in (0, 17, 49):
        want = np.linalg.eigvals(ref.closed_matrix(system, {"slave.Kp": 1e4}, "master.Kp",
                                                   r.gains[i]))
        assert ref.pole_error(r.poles[i], want) < 1e-9


@pytest.mark.parametrize("bad", [np.array([]), np.array([1.0, np.nan]), np.ones((2, 2)),
                                 np.array([1.0, np.inf])])
def test_bad_explicit_gains_are_request_errors(bad) -> None:
    path = path_along(Effector(P, 5), {}, "Kp")
    with pytest.raises(RequestError, match="gains"):
        root_locus(path, gains=bad)


def test_finite_range_stays_inside() -> None:
    path = path_along(Effector(P, 5), {}, "Kp")
    r = root_locus(path, 1e3, 5e4)
    assert r.gains[0] == 1e3 and r.gains[-1] == 5e4
    assert [c.gain for c in r.limits.crossings] == pytest.approx([32805.690343], rel=1e-9)
    assert r.limits.stable_intervals[0][0] == 1e3


def test_locus_through_negative_gains_passes_a_pole_through_infinity(ref) -> None:
    # Order 2 along Kf over the whole line: the effective mass Mt + a Kf ML vanishes at
    # Kf = −Mt/(a ML) (test_crossings.test_order2_closed_form); one branch leaves through
    # +∞ and comes back from −∞ there. Away from that gain the branches stay continuous.
    path = path_along(Effector(P, 2), {"Kp": 1e4}, "Kf")
    r = root_locus(path, -np.inf, np.inf)
    (k_inf,) = [c.gain for c in r.limits.crossings if c.omega == np.inf]
    moves = _moves(r.poles)
    jump = np.abs(r.gains[:-1] - k_inf) <= 1e-12 * abs(k_inf)
    jump |= np.abs(r.gains[1:] - k_inf) <= 1e-12 * abs(k_inf)
    assert np.max(moves[~jump]) <= 0.03
    assert np.max(np.abs(r.poles[np.argmin(np.abs(r.gains - k_inf)) - 1])) > 1e4
