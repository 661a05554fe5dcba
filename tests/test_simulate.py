"""Time-domain simulation against python-control and against a Padé model of the delay."""

from __future__ import annotations

import control
import numpy as np
import pytest

from teleop_design import Channel, RequestError, Teleoperator
from teleop_design.analysis.simulate import PiecewiseAffineInputs, simulate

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


# ----------------------------------------------------------------- block stepping

def _wall_law(loop, K: int, fh: np.ndarray, kw: float, bw: float, x_wall: float):
    """A unilateral wall as a two-mode PiecewiseAffineInputs, and the same law as a callable."""
    names = [o.name for o in loop.outputs]
    ie, iv = names.index("x_e"), names.index("v_e")
    contact = np.zeros((2, len(names)))
    contact[1, ie], contact[1, iv] = -kw, -bw

    def mode(z: np.ndarray) -> np.ndarray:
        d = z[:, ie] - x_wall
        return ((d > 0) & (kw * d + bw * z[:, iv] > 0)).astype(int)

    law = PiecewiseAffineInputs(np.c_[fh, np.zeros(K)], (np.zeros((2, len(names))), contact),
                                (np.zeros(2), np.array([0.0, kw * x_wall])), mode)

    def by_step(t: float, z: np.ndarray, h: float) -> np.ndarray:
        k = min(int(t / h + 0.5), K - 1)
        d = z[ie] - x_wall
        fw = kw * d + bw * z[iv] if d > 0 else 0.0
        return np.array([fh[k], -fw if fw > 0 else 0.0])

    return law, by_step


@pytest.mark.parametrize(("T", "h"), [(0.002, 2e-5), (0.00113, 3e-5), (0.0, 1e-4)])
def test_block_stepping_matches_the_step_by_step_recurrence(T: float, h: float) -> None:
    # The blocks rearrange the same recurrence (zero-order hold, the delayed state read by
    # linear interpolation): every sample must agree with the step-by-step loop (the
    # callable law, one Python step each) to rounding. A delay of 1.13 ms on a 30 µs step
    # is 37.67 steps (interpolated, blocks of 37); a wall that the slave strikes, leaves
    # and presses switches the law's mode inside blocks. 1e-9 relative: rounding only
    # (the products are summed in another order), amplified by at most the run's growth.
    chans = {"to_slave": Channel("delay", T), "to_master": Channel("delay", T)} if T else {}
    loop = Teleoperator(**chans).closed_loop(GAINS)
    duration = 0.4
    K = int(np.ceil(duration / h)) + 1
    t = np.arange(K) * h
    fh = 10.0 * np.clip(t / 0.05, 0.0, 1.0) + 10.0 * (t > 0.25)
    law, by_step = _wall_law(loop, K, fh, 1e5, 5.0, 0.002)
    blocks = simulate(loop, law, duration, step=h)
    steps = simulate(loop, lambda tk, z: by_step(tk, z, h), duration, step=h)
    touching = blocks.input("F_e") < 0
    assert touching.any() and (~touching[np.argmax(touching):]).any()  # struck and bounced
    for a, b in ((blocks.x, steps.x), (blocks.z, steps.z), (blocks.w, steps.w)):
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))


def test_block_stepping_constant_input_matches_python_control() -> None:
    # An independent integrator: with no delay and a constant input the exact discretisation
    # is exact, so the blocks must agree with python-control to rounding (as the
    # step-by-step loop does above).
    loop = Teleoperator().closed_loop(GAINS)
    h, duration = 1e-4, 0.3
    K = int(np.ceil(duration / h)) + 1
    law = PiecewiseAffineInputs(np.tile([1.0, 0.0], (K, 1)), (np.zeros((2, 8)),), (np.zeros(2),))
    sim = simulate(loop, law, duration, step=h)
    ref = control.forced_response(loop.to_statespace(), T=sim.t, U=sim.w.T)
    want = ref.outputs[0]
    assert np.max(np.abs(sim.output("x_h") - want)) <= 1e-8 * np.max(np.abs(want))


def test_bad_piecewise_law() -> None:
    loop = Teleoperator().closed_loop(GAINS)
    with pytest.raises(RequestError, match="reference must have shape"):
        simulate(loop, PiecewiseAffineInputs(np.zeros((5, 2)), (np.zeros((2, 8)),), (np.zeros(2),)),
                 0.01, step=1e-3)


def test_slew_drag_matches_b_fs_in_blocks() -> None:
    # The verification's slew, now stepped in blocks: its time-domain drag must still match
    # the Taylor-series b_fs (free_space_impedance, a frequency-domain computation) within
    # 1 % (the hold adds about step/2 of delay: well under 1 %, CONSISTENCY's reasoning),
    # and its samples must be the step-by-step recurrence's (1e-9, rounding).
    from teleop_design.analysis.criteria import free_space_impedance
    from teleop_design.synthesis import trials

    system = Teleoperator(to_slave=Channel("delay", 0.002), to_master=Channel("delay", 0.002))
    fs = free_space_impedance(system, GAINS)
    s = trials.SlewSettings(cruise=0.4, hold=0.3)
    res = trials.slew_trial(system, GAINS, s, fs.stiffness, fs.drag)
    assert res.drag_error <= 0.01
    assert res.bounded and res.settled
    sim = res.simulation
    names = list(sim.output_names)
    ih, iv = names.index("x_h"), names.index("v_h")
    F = sim.input("F_h")
    # the hand's force recomputed from the outputs as the step-by-step law would
    ref_force = F + s.hand_stiffness * sim.z[:, ih] + s.hand_damping * sim.z[:, iv]
    steps = simulate(system.closed_loop(GAINS),
                     lambda t, z: np.array([ref_force[min(int(t / sim.step + 0.5), sim.t.size - 1)]
                                            - s.hand_stiffness * z[ih] - s.hand_damping * z[iv], 0.0]),
                     float(sim.t[-1]) - 0.5 * sim.step, step=sim.step)
    assert steps.t.size == sim.t.size
    assert np.max(np.abs(steps.x - sim.x)) <= 1e-9 * np.max(np.abs(sim.x))


# --------------------------------------------------------------------------- Padé realisation


@pytest.mark.parametrize("order", range(1, 11))
def test_pade_realisation_is_bitwise_scipys_controller_form(order: int) -> None:
    """Channel.realization builds the Padé approximant's controller canonical form itself
    (no scipy.signal import: about 1 s the slew and wall trials' decay rate paid): it must
    be bitwise what scipy.signal.tf2ss gives for the same coefficients (the reference), and
    the coefficients those of the closed form (Golub & Van Loan, Matrix Computations, 3rd
    ed., §11.3.1: a_k = (2n−k)! n! / ((2n)! k! (n−k)!)), computed here in exact rationals."""
    from fractions import Fraction
    from math import factorial

    from scipy.signal import tf2ss

    from teleop_design.models.channel import pade_coefficients

    n = order
    exact = [Fraction(factorial(2 * n - k) * factorial(n), factorial(2 * n) * factorial(k) * factorial(n - k))
             for k in range(n + 1)]
    num, den = pade_coefficients(n)
    # one rounding of an exact rational: within half an ulp (1.2e-16 relative)
    assert np.allclose(den[::-1], [float(a) for a in exact], rtol=2.3e-16, atol=0.0)
    assert np.allclose(num[::-1], [float(a) * (-1) ** k for k, a in enumerate(exact)],
                       rtol=2.3e-16, atol=0.0)
    T = 0.004
    r = Channel("pade", T, n).realization()
    a, b, c, d = tf2ss(num, den)
    assert np.array_equal(r.A, a / T) and np.array_equal(r.B, b / T)
    assert np.array_equal(r.C, c) and r.D == float(d[0, 0])


def test_the_trials_decay_rate_needs_no_scipy_signal() -> None:
    """The surrogate Padé loop of the trials' decay rate is built without importing
    scipy.signal (run in a fresh interpreter: other tests import it)."""
    import subprocess
    import sys

    code = ("import sys; from teleop_design import Channel, Teleoperator; "
            "from teleop_design.synthesis.trials import _decay_rate; "
            "t = Teleoperator(to_slave=Channel('delay', 0.002), to_master=Channel('delay', 0.002)); "
            f"r = _decay_rate(t, {GAINS!r}); assert r > 0, r; "
            "print('scipy.signal' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
