"""Design a teleoperator whose slave is read from transfer functions, as identified on a rig.

The slave is known only by its transfer functions from its two inputs, the actuator command u
(V, into a current amplifier) and the environment's force on the tool F (N), to its outputs:
the motor encoder's position x (m), the motor's velocity v (m/s, a tachometer), the tool's
position x_tip (m) and velocity v_tip (m/s):

    [x, v, x_tip, v_tip] = G(s) [u, F]

The position entries share one denominator: a free rigid-body mode (the pole at s = 0), the
viscous pole and a lightly damped structural mode near 547 rad/s (damping ratio 0.046); the
velocity entries are s times them, the pole at 0 cancelled. They are written below as an
identification would give them, polynomial coefficients in SI units. The numbers are
illustrative: they are those of a two-mass model (motor side 1 kg and 30 N·s/m, driven by
6 N/V; transmission 2e5 N/m and 20 N·s/m; tool side 2 kg and 5 N·s/m), not of a published
device. ``StateSpaceDevice.from_control`` realizes the 4 x 2 transfer function minimally: its
eight entries, 28 states stacked, reduce to the McMillan degree 4.

The slave has no force sensor, so ``slave.Kf`` is not a gain it has. The master is the paper's
effector (Table 1 of Biggers, Jacobsen and Davis), so both commands are in V and the position
gain Kp (V/m) is tied between the sides; the master's force gain master.Kf (V/N) is designed.
The channel is a pure delay of 2 ms each way.

Run::

    python examples/tf_device.py            # 25 points on the front, verified design
    python examples/tf_device.py --quick    # 3 points, checked but not simulated (or TELEOP_QUICK=1)

Copy this file and replace the coefficients in ``slave()`` with your own identification.
"""

from __future__ import annotations

import os
import sys
from typing import NamedTuple

import control

from teleop_design import (
    Channel,
    StateSpaceDevice,
    Teleoperator,
    design,
    evaluate,
    pareto_front,
    preset,
    recommend,
)
from teleop_design.synthesis.recommend import Recommendation
from teleop_design.synthesis.result import Front
from teleop_design.synthesis.spec import Constraints, DesignSpec, Scenario, Variable

# s^4 … s^0: the rigid body (s = 0), the viscous pole, the structural mode
DEN = [2.0, 125.0, 6.0085e5, 7.0e6, 0.0]
DEN_V = DEN[:-1]                                  # the velocities: the pole at 0 cancelled
X_U = [12.0, 150.0, 1.2e6]                        # X/U, m/V (V/U: m/s per V)
X_F = [20.0, 2.0e5]                               # X/F, m/N
XTIP_U = [120.0, 1.2e6]                           # Xtip/U, m/V
XTIP_F = [1.0, 50.0, 2.0e5]                       # Xtip/F, m/N


def slave() -> StateSpaceDevice:
    """The identified slave: inputs u (V), F (N); outputs x, v, x_tip, v_tip (m, m/s)."""
    tf = control.tf(
        [[X_U, X_F], [X_U, X_F], [XTIP_U, XTIP_F], [XTIP_U, XTIP_F]],
        [[DEN, DEN], [DEN_V, DEN_V], [DEN, DEN], [DEN_V, DEN_V]],
        inputs=["u", "F"], outputs=["x", "v", "x_tip", "v_tip"],
    )
    return StateSpaceDevice.from_control(
        tf,
        ports={"command": "u", "position": "x", "velocity": "v",
               "interaction_force": "F", "interaction_position": "x_tip",
               "interaction_velocity": "v_tip"},
        units={"u": "V"},                 # the command's unit; the ports are SI
    )


def build_spec(points: int = 25) -> DesignSpec:
    """The design problem: Kp tied (V/m), master.Kf (V/N)."""
    delay = Channel("delay", 0.002)                                   # s, exact
    system = Teleoperator(master=preset("paper"), slave=slave(), to_slave=delay,
                          to_master=delay)
    return DesignSpec(
        method="nlp",
        points=points,
        objectives=("intersystem_stiffness", "drag"),
        variables=(
            Variable("Kp", ("master.Kp", "slave.Kp"), 100.0, 8000.0, "log"),   # V/m, tied
            Variable("master.Kf", ("master.Kf",), 0.0, 0.08, "linear"),        # V/N
        ),
        constraints=Constraints(common_gain_margin=1.5, min_damping=0.02, delay_max=0.003,
                                Ke_max=1.0e5),
        scenarios=(Scenario("nominal", system),),
        base_gains={},
    )


def main(argv: list[str]) -> int:
    quick = "--quick" in argv or os.environ.get("TELEOP_QUICK") == "1"
    spec = build_spec(points=3 if quick else 25)
    system = spec.scenarios[0].system
    dev = system.device("slave")
    print("The paper's master and a slave identified as transfer functions, 2 ms of delay"
          "  (examples/tf_device.py)")
    print(f"slave: minimal realization of {dev.n_states} states, velocity "
          f"{dev.velocity_source}, force sensor: {dev.has_force_sensor}")
    if quick:
        print("quick mode: 3 front points, not refined near the knee; the recommendation is "
              "re-checked by the exact analyses but not simulated (no verification)")
    return report(system, solve(spec, quick))


class Outcome(NamedTuple):
    """What the design gave: the front, its recommendation, and the recommended design."""

    front: Front
    recommendation: Recommendation
    gains: dict[str, float] | None     # units: system.gain_unit(name)
    stiffness: float | None            # N/m
    drag: float | None                 # N·s/m
    verified: bool | None              # None: not verified (quick mode)


def solve(spec: DesignSpec, quick: bool) -> Outcome:
    """The design: in full, :func:`design` (front, refinement, recommendation, verification
    with both simulations); in quick mode the front, its knee, and every constraint re-checked
    at the knee by the exact analyses (:func:`evaluate`)."""
    if not quick:
        r = design(spec)
        return Outcome(r.front, r.recommendation, r.gains, r.intersystem_stiffness, r.drag,
                       r.verified)
    front = pareto_front(spec, points=3)
    rec = recommend(front, spec)
    if rec.point is None:
        return Outcome(front, rec, None, None, None, None)
    ev = evaluate(spec, rec.point.gains)
    return Outcome(front, rec, dict(ev.gains), ev.objectives["intersystem_stiffness"],
                   ev.objectives["drag"], None)


def report(system: Teleoperator, out: Outcome) -> int:
    """Print the outcome, every number with its unit; return the exit status of the design
    command (0 verified or not run, 1 not verified, 2 no design)."""
    front = out.front
    print(f"front: method {front.method}, {len(front.points)} points, {front.status.value}"
          + (f" ({front.message})" if front.message else ""))
    print(f"recommendation: {out.recommendation.message}")
    if out.gains is None:
        print("no design to recommend")
        return 2
    print("gains:")
    for name in sorted(out.gains):
        print(f"  {name:<10} = {out.gains[name]:.6g} {system.gain_unit(name)}")
    print(f"intersystem_stiffness = {out.stiffness:.6g} N/m")
    print(f"drag = {out.drag:.6g} N·s/m (slew drag b_fs)")
    if out.verified is None:
        print("verification: not run (quick mode)")
        return 0
    print("VERIFIED: every check passed" if out.verified
          else "NOT VERIFIED: see design(spec).verification.issues")
    return 0 if out.verified else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
