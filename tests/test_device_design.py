"""The design methods, the recommendation, its verification and the report on sides that are
user devices (:class:`~teleop_design.models.StateSpaceDevice`), and on a mixed teleoperator.

References, none from the code under test:

- the paper's effector written as raw matrices must give the very design Table 1 gives (the
  Table 1 design itself is checked against the paper in ``test_recommend``);
- for a device Table 1 cannot express (a current-commanded arm with two structural modes),
  every constraint of the recommended design is checked on a closed loop assembled here by
  hand from the arm's equations of motion and the control law of ``docs/model.md``: its
  eigenvalues by numpy (stability, damping, the common gain margin, contact stiffness) and the
  slew drag from the closed form ``b_fs = C A⁻² B / (C A⁻¹ B)²`` of the free-space impedance
  ``Z = 1/G``, ``G(s) = C (sI − A)⁻¹ B`` from the operator's force to the handle.
"""

from __future__ import annotations

import dataclasses
from importlib.resources import files

import numpy as np
import pytest

from teleop_design import load_problem
from teleop_design.errors import ProblemFileError
from teleop_design.models import Channel, StateSpaceDevice, effector_plant
from teleop_design.params import Params
from teleop_design.synthesis.api import design, design_spec
from teleop_design.synthesis.report import describe_problem, design_markdown, format_design

DEFAULT = files("teleop_design") / "problems" / "design_default.toml"

# ---------------------------------------------------------------------------- devices

_TABLE1_PORTS = dict(command="u", position="x3", velocity="v3", force="F",
                     interaction_force="F_ext", interaction_position="x5",
                     interaction_velocity="v5")


def table1_as_matrices() -> StateSpaceDevice:
    """The paper's fifth-order effector (Table 1) as raw state space."""
    P = effector_plant(Params(), 5)
    return StateSpaceDevice(P.A, P.B, P.C, P.D, inputs=("u", "F_ext"),
                            outputs=("x3", "v3", "F", "x5", "v5"), ports=_TABLE1_PORTS)


# An arm Table 1 cannot express (illustrative values): a current-commanded motor mass, a
# spring to a link mass, a spring (the force sensor) to the tip mass, a weak spring holding
# the tip to ground. Position measured at the motor, velocity differentiated by the
# controller, force measured across the tip spring, the operator/environment at the tip.
M1, M2, M3 = 0.4, 0.25, 0.1  # kg: motor, link, tip
K1, K2, K3 = 3e4, 6e4, 100.0  # N/m: motor-link, link-tip (sensor), tip-ground
B0, B1, B2, B3 = 4.0, 3.0, 3.0, 10.0  # N·s/m: motor-ground, across K1, across K2, tip-ground
KM = 10.0  # N/A, motor force constant


def arm_matrices() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A`` (states x1 v1 x2 v2 x3 v3), ``B`` (inputs i, F_ext), ``C`` (x1, F, x3, v3)."""
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1] = np.array([-K1, -(B0 + B1), K1, B1, 0, 0]) / M1
    A[3] = np.array([K1, B1, -(K1 + K2), -(B1 + B2), K2, B2]) / M2
    A[5] = np.array([0, 0, K2, B2, -(K2 + K3), -(B2 + B3)]) / M3
    B = np.zeros((6, 2))
    B[1, 0] = KM / M1
    B[5, 1] = 1.0 / M3
    C = np.array([[1, 0, 0, 0, 0, 0],
                  [0, 0, K2, B2, -K2, -B2],
                  [0, 0, 0, 0, 1, 0],
                  [0, 0, 0, 0, 0, 1]], float)
    return A, B, C


def arm(force_sensor: bool = True) -> StateSpaceDevice:
    A, B, C = arm_matrices()
    ports = dict(command="i", position="x1", interaction_force="F_ext",
                 interaction_position="x3", interaction_velocity="v3")
    if force_sensor:
        ports["force"] = "F"
    return StateSpaceDevice(A, B, C, None, inputs=("i", "F_ext"),
                            outputs=("x1", "F", "x3", "v3"), ports=ports, units={"i": "A"})


# ---------------------------------------------------------------------------- problems

CONSTRAINTS = {"common_gain_margin": 1.5, "min_damping": 0.02, "Ke_max": 1e5, "max_drag": 50.0}
MIXED_DRAG = 80.0  # N·s/m: the Table 1 master alone drags more than 50 at these bounds


def arm_problem(method: str, master=None, slave=None, variables=None, points: int = 3,
                max_drag: float = CONSTRAINTS["max_drag"]):
    """The default problem with arm sides, direct channels (so every constraint can be checked
    by hand without a delay) and the arm's own gain ranges (A/m, A/N)."""
    prob = load_problem(DEFAULT)
    system = dataclasses.replace(prob.system, master=master or arm(), slave=slave or arm(),
                                 to_slave=Channel(), to_master=Channel())
    variables = variables or {"Kp": {"low": 10.0, "high": 3000.0, "scale": "log", "tied": True},
                              "Kf": {"low": 0.0, "high": 0.08, "tied": True}}
    table = {"method": method, "points": points,
             "objectives": ["intersystem_stiffness", "drag"],
             "variables": variables, "constraints": {**CONSTRAINTS, "max_drag": max_drag}}
    gains = {"master.Kp": 100.0, "slave.Kp": 100.0}
    return dataclasses.replace(prob, system=system, gains=gains, design=table)


# ---------------------------------------------------------------------------- by hand


def hand_loop(gains, Ke: float = 0.0, scale: float = 1.0, master=None):
    """The teleoperator of two arms (or ``master``'s own ``(A, B, C, Sp)`` on the master) with
    direct channels, closed by hand: ``u = Kp (x_other − x_own) + Kd (v_other − v_own) −
    Kf F`` on each side, the slave's tip against a spring ``Ke``. Returns ``(A, b_h, c_h)``:
    the closed-loop matrix, the operator's force input and the handle position output."""
    sides = []
    for side, dev in (("master", master), ("slave", None)):
        if dev is None:
            A, B, C = arm_matrices()
            # rows of x, v (the derivative of the measured position), F, port position
            cx, cF, cp = C[0], C[1], C[2]
            cv = cx @ A
        else:
            A, B, cx, cv, cF, cp = dev
        sides.append((side, A.copy(), B, cx, cv, cF, cp))
    n = [s[1].shape[0] for s in sides]
    N = sum(n)
    off = [0, n[0]]
    Acl = np.zeros((N, N))
    for k, (side, A, B, _, _, _, cp) in enumerate(sides):
        sl = slice(off[k], off[k] + n[k])
        if side == "slave":
            A = A + np.outer(B[:, 1], -Ke * cp)
        Acl[sl, sl] = A
    for k, (side, _, B, cx, cv, cF, _) in enumerate(sides):
        o = 1 - k
        _, _, _, ox, ov, _, _ = sides[o]
        kp, kf, kd = (scale * gains.get(f"{side}.{g}", 0.0) for g in ("Kp", "Kf", "Kd"))
        sl, slo = slice(off[k], off[k] + n[k]), slice(off[o], off[o] + n[o])
        bu = B[:, 0]
        Acl[sl, sl] += np.outer(bu, -kp * cx - kd * cv - kf * cF)
        Acl[sl, slo] += np.outer(bu, kp * ox + kd * ov)
    b_h = np.zeros(N)
    b_h[:n[0]] = sides[0][2][:, 1]
    c_h = np.zeros(N)
    c_h[:n[0]] = sides[0][6]
    return Acl, b_h, c_h


def check_by_hand(gains, master=None, max_drag: float = CONSTRAINTS["max_drag"]) -> float:
    """Assert every constraint of :data:`CONSTRAINTS` at ``gains`` on the loop built by hand;
    return its slew drag ``b_fs`` (N·s/m)."""
    A, b, c = hand_loop(gains, master=master)
    lam = np.linalg.eigvals(A)
    assert np.max(lam.real) < 0
    cplx = lam[np.abs(lam.imag) > 1e-9 * np.abs(lam)]
    zeta = -cplx.real / np.abs(cplx)
    # The library computes the same eigenvalues by its own assembly: rounding of a 12x12
    # eigenproblem of norm ~1e6 1/s (~1e-10 relative to the norm) is far inside 1e-6.
    assert np.min(zeta) >= CONSTRAINTS["min_damping"] * (1 - 1e-6)
    # Common gain margin 1.5: every gain scaled by any factor in [1, 1.5] stays stable. A dense
    # sample (the crossings of a stable design lie beyond 1.5, typically far beyond).
    for s in np.linspace(1.0, CONSTRAINTS["common_gain_margin"], 51):
        assert np.max(np.linalg.eigvals(hand_loop(gains, scale=s, master=master)[0]).real) < 0, s
    # Contact with any Ke in [0, 1e5] N/m, sampled densely on a log scale.
    for ke in np.r_[0.0, np.geomspace(1.0, CONSTRAINTS["Ke_max"], 61)]:
        assert np.max(np.linalg.eigvals(hand_loop(gains, Ke=ke, master=master)[0]).real) < 0, ke
    # Slew drag from the closed form of Z = 1/G at s = 0 (the tip springs to ground make A
    # invertible): G(0) = −c A⁻¹ b, G'(0) = −c A⁻² b, Z'(0) = −G'(0)/G(0)².
    y1 = np.linalg.solve(A, b)
    y2 = np.linalg.solve(A, y1)
    drag = float((c @ y2) / (c @ y1) ** 2)
    assert drag <= max_drag * (1 + 1e-9)
    return drag


def check_design(r) -> None:
    """A verified recommendation whose every constraint holds by the hand check, and whose
    drag the hand's closed form reproduces."""
    assert r.front.status.value == "ok", r.front.message
    assert r.verified, r.verification and r.verification.issues
    drag = check_by_hand(r.gains)
    # Closed form against the library's Taylor series of its own loop: both exact, they
    # differ by the rounding of two linear solves (condition ~1e6 here): 1e-7 relative.
    assert r.drag == pytest.approx(drag, rel=1e-7)


# ---------------------------------------------------------------------------- tests


def _table1_and_matrices(**kw):
    prob = load_problem(DEFAULT)
    dev = table1_as_matrices()
    ss = dataclasses.replace(prob, system=dataclasses.replace(prob.system, master=dev, slave=dev))
    return design(prob, **kw), design(ss, **kw)


def _same(a, b) -> None:
    assert a.recommendation.status == b.recommendation.status
    assert a.recommendation.index == b.recommendation.index
    assert set(a.gains) == set(b.gains)
    # The two loops come from the same matrices (the raw device copies effector_plant's);
    # only the contact and the hand load are formed differently (Table 1 adds them to K5, B5
    # inside the chain; the device closes them on its port by an outer product), so the
    # computations are the same floating-point operations up to their order: 1e-9 relative
    # leaves a factor 1e7 over rounding for the optimizer's and the root finders' conditioning.
    for k in a.gains:
        assert b.gains[k] == pytest.approx(a.gains[k], rel=1e-9, abs=1e-12), k
    assert b.intersystem_stiffness == pytest.approx(a.intersystem_stiffness, rel=1e-9)
    assert b.drag == pytest.approx(a.drag, rel=1e-9)
    assert a.verified and b.verified


@pytest.mark.slow
def test_table1_as_raw_state_space_designs_alike():
    # the default settings (25 points, the knee refined, margins): about 20 s each
    a, b = _table1_and_matrices()
    _same(a, b)
    # the slew and wall trials load the hand and the wall through with_port_load/in_contact:
    # the same simulations on both (the step and the holds follow from the same spectra)
    sa, sb = a.verification.slew, b.verification.slew
    assert sb.drag_measured == pytest.approx(sa.drag_measured, rel=1e-9)
    wa, wb = a.verification.wall, b.verification.wall
    assert wb.incremental_ratio == pytest.approx(wa.incremental_ratio, rel=1e-9)
    assert np.allclose(wb.steady_wall_force, wa.steady_wall_force, rtol=1e-9, atol=0)


@pytest.mark.parametrize("method", ["grid", "nlp", "placement", "lmi"])
def test_two_mode_arm_every_method(method):
    r = design(arm_problem(method), refine=False, with_margins=False)
    check_design(r)
    # gains in the arm's command unit, A (current-commanded)
    units = r.front.units
    assert units["master.Kp"] == "A/m" and units["slave.Kf"] == "A/N"


def test_mixed_teleoperator_table1_master_arm_slave():
    prob = arm_problem("nlp", master=Params(), max_drag=MIXED_DRAG, variables={
        "master.Kp": {"low": 200.0, "high": 20000.0, "scale": "log"},
        "slave.Kp": {"low": 10.0, "high": 3000.0, "scale": "log"}})
    prob = dataclasses.replace(prob, gains={"master.Kp": 2000.0, "slave.Kp": 100.0})
    r = design(prob, refine=False, with_margins=False)
    assert r.front.status.value == "ok", r.front.message
    assert r.verified, r.verification.issues
    # by hand: the Table 1 master's matrices (its chain is checked against the paper in
    # test_models) with the arm as slave, closed as above
    P = effector_plant(Params(), 5)
    master = (P.A, P.B, P.C[0], P.C[1], P.C[2], P.C[3])
    drag = check_by_hand(r.gains, master=master, max_drag=MIXED_DRAG)
    assert r.drag == pytest.approx(drag, rel=1e-7)  # as in check_design
    units = r.front.units
    assert (units["master.Kp"], units["slave.Kp"]) == ("V/m", "A/m")
    text = format_design(r, r.spec)
    assert "master.Kp  = " in text and " V/m" in text and " A/m" in text
    md = design_markdown(r, r.spec, title="mixed", source="<test>")
    assert "gains master.Kp in V/m, master.Kf in V/N, master.Kd in V·s/m, slave.Kp in A/m" in md
    desc = " ".join(describe_problem(r.spec))
    assert "slave a state-space device of 6 states commanded by i (A)" in desc
    assert "no force sensor" not in desc and "velocity differentiated" in desc


@pytest.mark.parametrize("name, key", [("Kf", "design.variables.Kf"),
                                       ("slave.Kf", "design.variables.slave.Kf")])
def test_force_gain_refused_without_force_sensor(name, key):
    variables = {"Kp": {"low": 10.0, "high": 3000.0, "scale": "log", "tied": True},
                 name: {"low": 0.0, "high": 0.08, "tied": name == "Kf"}}
    prob = arm_problem("nlp", slave=arm(force_sensor=False), variables=variables)
    # read from a problem's [design] table: the file's error naming the key
    with pytest.raises(ProblemFileError) as info:
        design_spec(prob)
    assert info.value.key == key
    assert "force sensor" in str(info.value)
    # the master's force gain alone is fine: the master has its sensor
    ok = dict(variables)
    del ok[name]
    ok["master.Kf"] = {"low": 0.0, "high": 0.08}
    spec, _ = design_spec(dataclasses.replace(prob, design={**prob.design, "variables": ok}))
    assert [v.targets for v in spec.variables][-1] == ("master.Kf",)
