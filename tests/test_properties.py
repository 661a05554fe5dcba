"""Property tests (hypothesis) on random valid parameter sets near Table 1.

Each nonzero Table 1 value is scaled by a factor in [0.5, 2] (zeros stay zero: M3, M6, B6,
Ke, tau_amp), orders and gains are drawn at random. Invariants:

- every exact crossing sits between a stable and an unstable eigenvalue computation: the
  number of right-half-plane eigenvalues (numpy) changes across it in the reported
  direction, and the first loss of stability from a stable start is a stable→unstable pair;
- the stable intervals agree with numpy eigenvalues at random points;
- the poles are invariant under the impedance scaling and the reducer scaling of
  ``test_models`` (a change of the units of current and of motor angle).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teleop_design.analysis.crossings import crossings, stability_limits
from teleop_design.analysis.path import path_along
from teleop_design.analysis.poles import spectrum
from teleop_design.models import Channel, Effector, Teleoperator
from teleop_design.params import Params, preset

P = preset()
SCALED = [n for n, v in P.as_dict().items() if v != 0]
# derandomize: the same examples every run, so a failure is reproducible in CI (hypothesis
# still shrinks it to a minimal case); database=None writes no cache into the tree.
SETTINGS = settings(max_examples=30, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


@st.composite
def params(draw) -> Params:
    """Table 1 with every nonzero value scaled by a factor in [0.5, 2]."""
    f = {n: draw(st.floats(0.5, 2.0)) for n in SCALED}
    return P.replace({n: getattr(P, n) * f[n] for n in SCALED})


orders = st.sampled_from([5, 3, 2])
kp = st.floats(0.0, 2e4)
kf = st.floats(0.0, 0.05)
lag = st.one_of(st.just(0.0), st.floats(1e-4, 2e-3))


@st.composite
def effector_paths(draw):
    p, order = draw(params()), draw(orders)
    vary = draw(st.sampled_from(["Kp", "Kf"]))
    gains = {"Kf": draw(kf)} if vary == "Kp" else {"Kp": draw(kp)}
    return Effector(p, order), gains, vary


@st.composite
def teleoperator_paths(draw):
    m, s = draw(params()), draw(params())
    mo, so = draw(orders), draw(orders)
    T = draw(lag)
    ch = Channel("lag", T) if T > 0 else Channel()
    t = Teleoperator(m, s, mo, so, ch, ch)
    vary = draw(st.sampled_from(["master.Kp", "slave.Kp", "master.Kf"]))
    gains = {"master.Kp": draw(kp), "slave.Kp": draw(kp), "slave.Kf": draw(kf)}
    gains.pop(vary, None)
    return t, gains, vary


def _check_crossings(system, gains, vary, ref) -> None:
    path = path_along(system, gains, vary)
    matrix = lambda k: ref.closed_matrix(system, gains, vary, k)  # noqa: E731
    cs = crossings(path)
    for c in cs:
        h = 1e-6 * abs(c.gain)
        before, after = ref.rhp_count(matrix(c.gain - h)), ref.rhp_count(matrix(c.gain + h))
        pair = 2 if 0 < c.omega < np.inf else 1
        assert after - before == (pair if c.direction == "unstable" else -pair), (c, cs)
    if cs and ref.rhp_count(matrix(0.0)) == 0:
        first = cs[0]
        assert first.direction == "unstable"
        assert ref.spectral_abscissa(matrix(first.gain * (1 - 1e-6))) < 0
        assert ref.spectral_abscissa(matrix(first.gain * (1 + 1e-6))) > 0


def _check_intervals(system, gains, vary, ref, u: list[float]) -> None:
    path = path_along(system, gains, vary)
    lim = stability_limits(path)
    matrix = lambda k: ref.closed_matrix(system, gains, vary, k)  # noqa: E731
    scale = max([c.gain for c in lim.crossings] + [1e4 if vary.endswith("Kp") else 0.1])
    for x in u:
        k = scale * 10.0 ** (6 * x - 4)  # log-uniform over [1e-4, 1e2] × scale
        if any(abs(k - c.gain) <= 1e-6 * k for c in lim.crossings):
            continue
        inside = any(a < k < b for a, b in lim.stable_intervals)
        assert inside == (ref.spectral_abscissa(matrix(k)) < 0), (k, lim)


@SETTINGS
@given(effector_paths())
def test_effector_crossings_sit_between_stable_and_unstable(ref, case) -> None:
    _check_crossings(*case, ref)


@SETTINGS
@given(teleoperator_paths())
def test_teleoperator_crossings_sit_between_stable_and_unstable(ref, case) -> None:
    _check_crossings(*case, ref)


@SETTINGS
@given(effector_paths(), st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5))
def test_effector_stable_intervals_agree_with_eigenvalues(ref, case, u) -> None:
    _check_intervals(*case, ref, u)


@SETTINGS
@given(teleoperator_paths(), st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5))
def test_teleoperator_stable_intervals_agree_with_eigenvalues(ref, case, u) -> None:
    _check_intervals(*case, ref, u)


def _impedance_scaled(p: Params, alpha: float) -> Params:
    # test_models.impedance_scaled: i = α i' keeps the poles with R, L × α, mechanics / α.
    mech = ("Jm", "Bm", "M3", "B3", "B4", "K4", "M5", "B5", "K5", "M6", "B6", "Ke")
    return p.replace({**{n: getattr(p, n) / alpha for n in mech},
                      "R": p.R * alpha, "L": p.L * alpha})


def _reducer_scaled(p: Params, gamma: float) -> Params:
    # G × γ with Km / γ, Jm / γ², Bm / γ² keeps Km G, Jm G², Bm G².
    return p.replace(G=p.G * gamma, Km=p.Km / gamma, Jm=p.Jm / gamma**2, Bm=p.Bm / gamma**2)


@SETTINGS
@given(params(), params(), orders, orders, st.floats(1e-2, 1e2), st.floats(1e-2, 1e2), kp, kp,
       kf, kf)
def test_poles_invariant_under_unit_scaling(ref, m, s, mo, so, alpha, gamma, kpm, kps, kfm,
                                            kfs) -> None:
    g = {"master.Kp": kpm, "slave.Kp": kps, "master.Kf": kfm, "slave.Kf": kfs}
    base = spectrum(Teleoperator(m, s, mo, so).closed_loop(g)).poles
    # the force sensor reads F/α after impedance scaling, so Kf becomes α Kf
    g_alpha = {**g, "master.Kf": alpha * kfm, "slave.Kf": alpha * kfs}
    scaled = spectrum(Teleoperator(_impedance_scaled(m, alpha), _impedance_scaled(s, alpha),
                                   mo, so).closed_loop(g_alpha)).poles
    assert ref.pole_error(scaled, base) < 1e-8
    geared = spectrum(Teleoperator(_reducer_scaled(m, gamma), _reducer_scaled(s, gamma),
                                   mo, so).closed_loop(g)).poles
    assert ref.pole_error(geared, base) < 1e-8


@pytest.mark.parametrize("order", [5, 3])
def test_random_sets_do_reach_crossings(order) -> None:
    # The properties above are not vacuous: at the extremes of the scaling box (all values ×
    # 0.5 or × 2) the Kp path of orders 5 and 3 still has its actuator/structure crossing.
    for f in (0.5, 2.0):
        p = P.replace({n: getattr(P, n) * f for n in SCALED})
        assert len(crossings(path_along(Effector(p, order), {}, "Kp"))) >= 1
