"""Long exact delays: the work the crossing sweep and the stable intervals leave out.

- the crossing sweep refines only the brackets where a crossing in the range is possible
  (``|μ| ≥ 1/(4K)``): the crossings are those of the sweep that refines every bracket;
- ``delay_limits`` decides an interval from the direction of a transversal crossing at its
  end where that tells (no root computation), from the caller's ``known`` point, else from
  the rightmost root at its middle; the intervals agree with the rightmost roots computed at
  every interval's middle;
- ``characteristic_roots`` keeps its last results: a repeat is the same result, and the
  caller's copy is its own.
"""

from __future__ import annotations

import numpy as np
import pytest

import teleop_design.analysis.delay.limits as limits
from teleop_design.analysis.delay import characteristic_roots, delay_limits, gain_crossings
from teleop_design.analysis.delay import roots as roots_module
from teleop_design.analysis.margins import margins, scaled_loop
from teleop_design.models import Channel, Teleoperator
from teleop_design.params import preset

GAINS = {"master.Kp": 1e4, "slave.Kp": 1e4}  # V/m, the paper's Figure 7(A)/9(A) setting


def _system(orders: tuple[int, int], T: float) -> Teleoperator:
    p = preset("paper")
    return Teleoperator(p, p, *orders, Channel("delay", T), Channel("delay", T))


def test_long_delay_crossings_are_those_of_the_full_sweep(monkeypatch) -> None:
    # 0.3 s each way, Kp = 50 V/m (a teleoperator over a slow link): the common scale has
    # crossings in [0, 4]; the sweep that refines every bracket (no `wanted`) gives the same
    # ones, bit for bit (the same computation on the brackets kept)
    loop = Teleoperator(to_slave=Channel("delay", 0.3), to_master=Channel("delay", 0.3)
                        ).closed_loop({"master.Kp": 50.0, "slave.Kp": 50.0})
    fast = gain_crossings(scaled_loop(loop), "scale", 0.0, 4.0)
    zeros = limits._zeros
    monkeypatch.setattr(limits, "_zeros", lambda *a, wanted=None: zeros(*a))
    full = gain_crossings(scaled_loop(loop), "scale", 0.0, 4.0)
    assert fast and fast == full


@pytest.mark.parametrize("orders, vary, high", [((5, 5), "master.Kp", 1e5),
                                                ((5, 5), "slave.Kd", 30.0),
                                                ((2, 5), "master.Kp", 1e5)])
def test_intervals_from_crossing_directions_agree_with_midpoint_roots(orders, vary, high) -> None:
    # 1 ms: crossings of both directions ((2, 5) along master.Kp: one out, one back in). Each
    # interval's stability is recomputed here from the rightmost root at its middle (the
    # certified count of characteristic_roots), whatever delay_limits decided it from
    loop = _system(orders, 1e-3).closed_loop(GAINS)
    lim = delay_limits(loop, vary, 0.0, high)
    names, (A0, A1, t0, t1), _ = limits._crossings(loop, vary, 0.0, high, None)
    bounds = sorted({0.0, high, *(c.gain for c in lim.crossings)})
    for a, b in zip(bounds[:-1], bounds[1:]):
        k = 0.5 * (a + b)
        sa = characteristic_roots(A0 + k * A1, [(t, M0 + k * M1) for (t, M0), (_, M1)
                                                 in zip(t0, t1)], count=1).spectral_abscissa
        inside = any(lo <= k <= hi for lo, hi in lim.stable_intervals)
        assert inside == (sa < 0)


def test_directions_and_known_point_spare_the_root_computations(monkeypatch) -> None:
    # (5, 5) at 1 ms along master.Kp: two crossings, both destabilizing. The two intervals
    # above the first are decided by it (a root just crossed into the right half-plane),
    # [0, first] by one root computation, or by none given a known point inside it
    loop = _system((5, 5), 1e-3).closed_loop(GAINS)
    calls = []
    real = limits.characteristic_roots
    monkeypatch.setattr(limits, "characteristic_roots",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    lim = delay_limits(loop, "master.Kp", 0.0, 1e5)
    assert [c.direction for c in lim.crossings] == ["unstable", "unstable"]
    assert lim.stable_intervals == ((0.0, lim.crossings[0].gain),)
    # the crossings' sweep asks once for the loop's roots at the low end (its grid), then
    # one interval is computed
    assert len(calls) == 2
    calls.clear()
    known = delay_limits(loop, "master.Kp", 0.0, 1e5, known=(1e3, True))
    assert known == lim and len(calls) == 1
    # the known point is taken as given (here wrongly, to show it is what decides)
    assert delay_limits(loop, "master.Kp", 0.0, 1e5, known=(1e3, False)).stable_intervals == ()


def test_margins_take_the_certified_nominal_stability() -> None:
    # the margins pass the nominal gains' stability to the searches: the same margins as
    # the public functions that compute it again
    from teleop_design.analysis.margins import common_gain_margin, gain_margins

    system = _system((5, 5), 1e-3)
    g = {"master.Kp": 2000.0, "slave.Kp": 2000.0}
    m = margins(system, g)
    assert m.stable
    assert m.gain_margins == gain_margins(system, g)
    assert m.common == common_gain_margin(system, g)


def test_repeated_roots_are_the_same_and_the_caller_owns_them() -> None:
    loop = _system((5, 5), 2e-3).closed_loop(GAINS).realize()
    roots_module._CACHE.clear()
    first = characteristic_roots(loop.A, loop.delayed)
    again = characteristic_roots(loop.A, loop.delayed)
    assert np.array_equal(first.roots, again.roots) and first.check == again.check == "count"
    again.roots[:] = 0.0
    assert np.array_equal(characteristic_roots(loop.A, loop.delayed).roots, first.roots)
    # another count is another question
    assert characteristic_roots(loop.A, loop.delayed, count=1).roots.size < first.roots.size
