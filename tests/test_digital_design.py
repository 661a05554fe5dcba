"""Design under a digital controller (synthesis/digital.py).

The front's designs are checked against a discretization built here by hand, independent of
``models/digital.py``: python-control's ``c2d`` (zero-order hold) of the continuous plant, and
the law with a backward-difference velocity added as matrices, for a controller with no
computation delay and no channel delay.
"""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np
import pytest

from teleop_design import (
    Constraints,
    DesignSpec,
    DigitalController,
    Scenario,
    Teleoperator,
    Variable,
    design,
    evaluate,
    pareto_front,
)
from teleop_design.synthesis.digital import continuous_counterpart

TS = 1e-3  # 1 kHz: slow enough that the continuous proposals must be pulled back


@pytest.fixture(scope="module")
def spec() -> DesignSpec:
    tele = Teleoperator().with_controller(DigitalController(TS))
    return DesignSpec(
        method="nlp", points=3, objectives=("intersystem_stiffness", "drag"),
        variables=(Variable("Kp", ("master.Kp", "slave.Kp"), 200.0, 20000.0, "log"),
                   Variable("Kf", ("master.Kf", "slave.Kf"), 0.0, 0.05)),
        constraints=Constraints(common_gain_margin=1.5, min_damping=0.02),
        scenarios=(Scenario("nominal", tele),), base_gains={})


@pytest.fixture(scope="module")
def front(spec):
    return pareto_front(spec)


def _transition_by_hand(system: Teleoperator, gains: dict[str, float],
                        Ts: float = TS) -> np.ndarray:
    """``ξ_{k+1} = F ξ_k`` with ``ξ = [x_k; u_{k−1}; positions_{k−1}]``: the plant by
    ``control.c2d`` (ZOH) at ``Ts``, ``u_k = K (y_k)`` with each velocity the backward
    difference of its position, no computation delay, and the force sensor reading the
    command held before ``t_k`` (also used by test_digital_rate.py)."""
    plant = system.loop_plant()
    n, m = plant.Bu.shape
    d = control.c2d(control.ss(plant.A, plant.Bu, np.eye(n), np.zeros((n, m))), Ts, "zoh")
    Phi, Gam = np.asarray(d.A), np.asarray(d.B)
    K = sum(g * plant.structure[k] for k, g in gains.items())
    pos = sorted(set(plant.velocity_rows.values()))
    npos = len(pos)
    N = n + m + npos
    # y_k as a map of ξ_k: rows of Cy on x, Dyu on u_{k-1}, velocities differenced
    Y = np.zeros((plant.Cy.shape[0], N))
    Y[:, :n] = plant.Cy
    Y[:, n:n + m] = plant.Dyu
    for v, p in plant.velocity_rows.items():
        Y[v] = (Y[p] - np.eye(N)[n + m + pos.index(p)]) / Ts
    U = K @ Y  # u_k
    F = np.zeros((N, N))
    F[:n, :n] = Phi
    F[:n] += Gam @ U
    F[n:n + m] = U
    for i, p in enumerate(pos):
        F[n + m + i] = np.r_[plant.Cy[p], plant.Dyu[p], np.zeros(npos)]
    return F


def test_front_designs_are_stable_with_their_margin_in_an_independent_model(spec, front):
    assert front.points, front.message
    system = spec.scenarios[0].system
    for p in front.points:
        g = dict(p.gains)
        # common gain margin >= 1.5: every common scale of the gains in [1, 1.5] is stable;
        # a grid of 26 scales, each spectral radius below 1 by more than the eigenvalues'
        # rounding (1e-9 here, for a matrix of norm ~1e3 and size 14: 1e-12)
        for a in np.linspace(1.0, 1.5, 26):
            F = _transition_by_hand(system, {k: a * v for k, v in g.items()})
            rho = float(np.max(np.abs(np.linalg.eigvals(F))))
            assert rho < 1.0 - 1e-9, (g, a, rho)
        # the smallest damping of the plant's order of rightmost poles, mapped to s
        z = np.linalg.eigvals(_transition_by_hand(system, g))
        s = np.log(z[np.abs(z) > 1e-12]) / TS
        s = s[np.argsort(-s.real)][:10]
        c = s[np.abs(s.imag) > 1e-9 * np.abs(s)]
        assert np.min(-c.real / np.abs(c)) >= 0.02 * (1 - 1e-6)


def test_pulled_back_designs_sit_on_the_boundary(spec, front):
    """A design that is not the continuous proposal itself was pulled back: 1 % further out
    along its ray, some constraint fails (the pull-back's bisection is to 0.5 %)."""
    proposals = [dict(p.gains) for p in pareto_front(continuous_counterpart(spec)).points]
    pulled = [p for p in front.points
              if not any(all(np.isclose(p.gains[k], q[k], rtol=1e-12) for k in q)
                         for q in proposals)]
    assert pulled  # at 1 kHz the continuous designs are too stiff
    for p in pulled:
        values = {v.name: min(v.high, 1.01 * p.gains[v.targets[0]]) for v in spec.variables}
        if all(values[v.name] <= v.low for v in spec.variables):
            continue  # every variable at its lower bound: there is no ray to go out along
        assert not evaluate(spec, spec.gains(values)).feasible


def test_front_reports_the_sampled_loops_values(spec, front):
    """The objectives are the sampled-data loop's, not the continuous counterpart's: the
    slew drag of each design differs from the continuous law's at the same gains."""
    from teleop_design import free_space_impedance

    cont = continuous_counterpart(spec).scenarios[0].system
    for p in front.points:
        digital = p.objectives["drag"]
        assert digital == pytest.approx(
            free_space_impedance(spec.scenarios[0].system, p.gains).drag, rel=1e-12)
        assert abs(digital - free_space_impedance(cont, p.gains).drag) > 1e-6 * digital


def test_design_is_verified_with_the_law_at_the_sample_rate(spec):
    result = design(spec)
    v = result.verification
    assert result.verified, v.issues
    # the slew and the wall ran the controller at Ts: the simulations' grids hold the
    # sample instants, and the time-domain drag and force reflection agree with the series
    # (the verification's 5 % consistency; measured 0.04 % and 0.2 %)
    t = v.slew.simulation.t
    assert np.min(np.abs(t[:, None] - TS * np.arange(1, 50)[None, :]), axis=0).max() < 1e-12
    assert v.slew.drag_consistent and v.wall.ratio_consistent


def test_design_cli_states_the_controller(tmp_path):
    import subprocess
    import sys

    p = tmp_path / "d.toml"
    p.write_text("""
[system]
kind = "teleoperator"
[gains.master]
Kp = 1000.0
[gains.slave]
Kp = 1000.0
[controller]
Ts = 1e-3
[design]
method = "nlp"
points = 3
objectives = ["intersystem_stiffness", "drag"]
[design.variables]
Kp = { low = 200.0, high = 20000.0, scale = "log", tied = true }
Kf = { low = 0.0, high = 0.05, tied = true }
[design.constraints]
common_gain_margin = 1.5
min_damping = 0.02
""")
    res = subprocess.run([sys.executable, "-m", "teleop_design", "pareto", str(p)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "controller: digital, 1 kHz (Ts = 1 ms)" in res.stdout
    assert "evaluated in the sampled-data loop" in res.stdout or "pulled back" in res.stdout


def test_a_digital_problem_keeps_its_controller_in_every_scenario(spec):
    heavy = replace(spec, scenarios=spec.scenarios + (
        Scenario("payload", spec.scenarios[0].system.with_parameters("slave", {"M6": 2.0})),))
    assert all(sc.system.digital for sc in heavy.scenarios)
    assert not any(sc.system.digital for sc in continuous_counterpart(heavy).scenarios)
