"""The continuous phase of a delayed response (analysis/phase.py).

References are closed forms: the phase of ``e^{−jωT}/(1 + jω/a)`` is ``−ωT − atan(ω/a)``
exactly; a hybrid parameter's phase is checked against plain unwrapping on a grid fine
enough for its delays.
"""

from __future__ import annotations

import numpy as np
import pytest

from teleop_design import Channel, Teleoperator
from teleop_design.analysis.phase import delay_phase, hybrid_delays
from teleop_design.analysis.twoport import hybrid_response
from teleop_design.errors import RequestError

GAINS = {"master.Kp": 1e4, "slave.Kp": 1e4}


def test_a_delay_times_a_lag_against_its_closed_form() -> None:
    T, a = 2e-3, 300.0
    w = np.geomspace(1e-2, 5e5, 400)  # 3.9 % apart: wider than pi/T above ~4e4 rad/s
    h = np.exp(-1j * w * T) / (1 + 1j * w / a)
    exact = -w * T - np.arctan(w / a)
    # omega*T reaches 1e3 rad: rounding of exp(1j*w*T) is ~1e3 * eps, far below 1e-9 rad
    assert np.allclose(delay_phase(w, h, T), exact, rtol=0, atol=1e-9)
    # plain unwrapping of the same samples aliases (the defect this function removes)
    assert abs(np.unwrap(np.angle(h))[-1] - exact[-1]) > 100.0


def test_reference_picks_the_turn_of_the_first_value() -> None:
    w = np.geomspace(1.0, 10.0, 5)
    h = -np.ones(5) + 1e-12j * np.array([-1, 1, 1, 1, 1])  # starts at -pi (principal angle)
    assert delay_phase(w, h)[0] == pytest.approx(-np.pi)
    assert delay_phase(w, h, reference=np.pi)[0] == pytest.approx(np.pi)
    assert np.allclose(delay_phase(w, h, reference=np.pi), np.pi, atol=1e-9)


def test_hybrid_phase_against_a_dense_unwrapping() -> None:
    Ts, Tm = 2e-3, 1.5e-3
    delayed = Teleoperator(to_slave=Channel("delay", Ts), to_master=Channel("delay", Tm))
    d = hybrid_delays(delayed)
    assert d == {"Z": 0.0, "h11": 0.0, "h12": Tm, "h21": Ts, "h22": 0.0}
    w = np.geomspace(1e-1, 5e5, 400)  # 400 points, as hybrid_response's default
    # The reference: plain unwrapping on a grid fine enough for every delay (25 rad/s apart
    # above 1e3 rad/s: the phase of e^{-jw(Ts+Tm)} turns by 0.09 rad a step), holding w.
    dense = np.unique(np.concatenate([w, np.geomspace(1e-1, 1e3, 4000),
                                      np.linspace(1e3, 5e5, 20000)]))
    at = np.searchsorted(dense, w)
    sparse, fine = hybrid_response(delayed, GAINS, w), hybrid_response(delayed, GAINS, dense)
    for attr in ("Z", "h11", "h12", "h21", "h22"):
        ref = np.unwrap(np.angle(getattr(fine, attr)))[at]
        got = delay_phase(w, getattr(sparse, attr), d[attr])
        turns = np.round((got[0] - ref[0]) / (2 * np.pi))  # both start on the principal turn
        # both exact to rounding (phases up to 1e3 rad, eps-relative): 1e-6 rad
        assert np.allclose(got, ref + 2 * np.pi * turns, rtol=0, atol=1e-6), attr
    # the numbers: about -57,300 deg of h21 at 5e5 rad/s (T = 2 ms), not -3,500
    assert np.degrees(delay_phase(w, sparse.h21, Ts))[-1] < -57000.0


def test_bad_input_is_named() -> None:
    with pytest.raises(RequestError, match="shapes"):
        delay_phase([1.0, 2.0], [1.0])
    with pytest.raises(RequestError, match="increasing"):
        delay_phase([2.0, 1.0], [1.0, 1.0])
    with pytest.raises(RequestError, match="delay"):
        delay_phase([1.0, 2.0], [1.0, 1.0], -1.0)
