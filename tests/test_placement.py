"""Pole placement: a reachable target is hit, an unreachable one is reported as such."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_design import RequestError, Teleoperator
from teleop_design.analysis.poles import spectrum
from teleop_design.synthesis.placement import PlacementStatus, place_poles
from teleop_design.synthesis.spec import Variable

VARIABLES = (
    Variable("Kp", ("master.Kp", "slave.Kp"), 1e3, 3e4, "log"),
    Variable("Kf", ("master.Kf", "slave.Kf"), 0.0, 0.05),
)


def test_reachable_target_is_hit() -> None:
    # The target is a pole the loop really has at known gains (computed by plain eigenvalues,
    # not by the placement code): the two free gains can put a pole back there exactly.
    tele = Teleoperator()
    known = {"master.Kp": 6000.0, "slave.Kp": 6000.0, "master.Kf": 0.02, "slave.Kf": 0.02}
    poles = spectrum(tele.closed_loop(known)).poles
    target = poles[(poles.imag > 50) & (poles.imag < 400)][0]  # the actuator/load pair
    wn, zeta = abs(target), -target.real / abs(target)
    p = place_poles(tele, {}, VARIABLES, wn, zeta, rng=np.random.default_rng(1))
    assert p.status is PlacementStatus.EXACT
    assert p.residual <= 1e-6
    assert abs(p.achieved - target) <= 1e-6 * abs(target)
    # the returned gains really have that pole (an independent eigenvalue computation)
    got = spectrum(tele.closed_loop(p.gains)).poles
    assert np.min(np.abs(got - target)) <= 1e-6 * abs(target)


def test_unreachable_target_is_least_squares() -> None:
    # No gain in the box moves a pole to 1e4 rad/s at ζ = 0.9: an outcome, not an error.
    p = place_poles(Teleoperator(), {}, VARIABLES, 1e4, 0.9, starts=2)
    assert p.status is PlacementStatus.LEAST_SQUARES
    assert p.residual > 1e-3


@pytest.mark.parametrize(("wn", "zeta"), [(0.0, 0.5), (100.0, 1.0), (100.0, -0.1)])
def test_bad_targets(wn: float, zeta: float) -> None:
    with pytest.raises(RequestError):
        place_poles(Teleoperator(), {}, VARIABLES, wn, zeta)
