"""Time-domain simulation against python-control and against a Padé model of the delay."""

from __future__ import annotations

import control
import numpy as np
import pytest

from teleop_design import Channel, RequestError, Teleoperator
from teleop_design.analysis.simulate import simulate

GAINS = {"master.Kp": 3000.0, "slave.Kp": 3000.0, "master.Kf": 0.01, "slave.Kf": 0.01}


def step_force(t: float, z: np.ndarray) -> np.ndarray:
    """1 N on the handle from t = 5 ms, nothing on the slave."""
    return np.array([1.0 if t >= 0.005 else 0.0, 0.0])


def constant_force(t: float, z: np.ndarray) -> np.ndarray:
    """1 N on the handle from t = 0 (constant, so held and interpolated inputs coincide)."""
    return np.array([1.0, 0.0])


def test_no_delay_matches_python_control() -> None:
    # A constant input is integrated exactly by the matrix exponential; python-control
    # (which interpolates inputs linearly between samples) integrates the same linear system
    # independently, so the two must agree to rounding.
    loop = Teleoperator().closed_loop(GAINS)
    h = 1e-4
    sim = simulate(loop, constant_force, 0.3, step=h)
    u = np.array([constant_force(t, None) for t in sim.t]).T
    ref = control.forced_response(loop.to_statespace(), T=sim.t, U=u)
    for name in ("x_h", "x_e", "master_x3"):
        got = sim.output(name.replace("master_", "master."))
        want = ref.outputs[[s.replace(".", "_") for s in sim.output_names].index(name)]
        assert np.max(np.abs(got - want)) <= 1e-8 * np.max(np.abs(want))


def test_exact_delay_matches_high_order_pade() -> None:
    # A [10/10] Padé model of a 1 ms delay is accurate to ~1e-10 below 1e3 rad/s; the delayed
    # state is held over each step (first order in h), so agreement to ~1e-3 relative is expected.
    T = 0.001
    delay = Teleoperator(to_slave=Channel("delay", T), to_master=Channel("delay", T))
    pade = Teleoperator(to_slave=Channel("pade", T, 10), to_master=Channel("pade", T, 10))
    h = 1e-5
    sim = simulate(delay.closed_loop(GAINS), step_force, 0.2, step=h)
    u = np.array([step_force(t, None) for t in sim.t]).T
    ref = control.forced_response(pade.closed_loop(GAINS).to_statespace(), T=sim.t, U=u)
    for i, name in enumerate(sim.output_names[:4]):
        got, want = sim.z[:, i], ref.outputs[i]
        assert np.max(np.abs(got - want)) <= 2e-3 * np.max(np.abs(want)), name


def test_output_feedback_input_law() -> None:
    # The operator's hand as a spring to a fixed point: the handle must settle where the hand
    # spring and the free-space spring k_fs balance (a static check by hand, k in N/m).
    loop = Teleoperator().closed_loop(GAINS)
    k_hand, x_ref = 2000.0, 0.01

    def hand(t: float, z: np.ndarray) -> np.ndarray:
        return np.array([k_hand * (x_ref - z[0]) - 60.0 * z[1], 0.0])

    sim = simulate(loop, hand, 3.0, step=1e-4)
    from teleop_design.analysis.criteria import free_space_impedance

    k_fs = free_space_impedance(Teleoperator(), GAINS).stiffness
    want = k_hand * x_ref / (k_hand + k_fs)
    assert sim.output("x_h")[-1] == pytest.approx(want, rel=1e-3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": 0.1, "step": -1.0}, "step"),
        ({"duration": 0.1, "step": 0.01}, "longer than the shortest delay"),
    ],
)
def test_bad_requests(kwargs: dict, message: str) -> None:
    loop = Teleoperator(to_slave=Channel("delay", 0.001), to_master=Channel("delay", 0.001)).closed_loop(GAINS)
    with pytest.raises(RequestError, match=message):
        simulate(loop, step_force, **kwargs)


def test_input_law_of_the_wrong_size() -> None:
    loop = Teleoperator().closed_loop(GAINS)
    with pytest.raises(RequestError, match="must return 2 values"):
        simulate(loop, lambda t, z: np.zeros(3), 0.01, step=1e-3)
