"""Design a teleoperator whose master is a direct-drive haptic handle, given as a state space.

The master is the user's own model, not the paper's Table 1 chain: a handle of mass m on a
linear voice-coil motor (no reducer), viscous damping b, driven by a current amplifier, so the
controller's output is a current command in A and the master's gains are in A/m and A·s/m.
The amplifier's current loop is a first-order lag of bandwidth 2 kHz. An encoder measures the
handle's position; there is no velocity sensor (the controller differentiates the position,
exactly: ``v = C A x``) and no force sensor (``master.Kf`` is refused). The operator holds the
handle itself, so the interaction port is the measured position.

The parameters are illustrative, of the order of a desktop haptic handle; they are not a
datasheet's:

    m  = 0.2 kg        handle and coil
    b  = 2 N·s/m       viscous friction and eddy damping
    kf = 10 N/A        force constant of the voice coil
    fc = 2 kHz         bandwidth of the current loop

The slave is the paper's effector (Table 1 of Biggers, Jacobsen and Davis: a DC motor through
a reducer, a compliant structure and the load), voltage-commanded, so its gains are in V/m and
V/N: a mixed pair. The channel is a pure delay of 2 ms each way. Because the two sides'
commands differ in unit, the position gains are designed separately (no tie): master.Kp (A/m),
slave.Kp (V/m) and the slave's force gain slave.Kf (V/N); the master's derivative gain is held
at 2 A·s/m.

Run::

    python examples/haptic_handle.py            # 25 points on the front, verified design
    python examples/haptic_handle.py --quick    # 3 points, checked but not simulated (or TELEOP_QUICK=1)

Copy this file and replace ``handle()`` with your own device's matrices.
"""

from __future__ import annotations

import math
import os
import sys
from typing import NamedTuple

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

M_HANDLE = 0.2                          # kg
B_HANDLE = 2.0                          # N·s/m
KF_COIL = 10.0                          # N/A
TAU_CURRENT = 1.0 / (2 * math.pi * 2000.0)  # s: a 2 kHz current loop


def handle() -> StateSpaceDevice:
    """The haptic handle: states x (m), v (m/s), i (A); inputs i_cmd (A), F_hand (N).

        dx/dt = v
        dv/dt = (kf i − b v + F_hand) / m
        di/dt = (i_cmd − i) / tau
    """
    m, b, kf, tau = M_HANDLE, B_HANDLE, KF_COIL, TAU_CURRENT
    A = [[0.0, 1.0, 0.0],
         [0.0, -b / m, kf / m],
         [0.0, 0.0, -1.0 / tau]]
    B = [[0.0, 0.0],
         [0.0, 1.0 / m],
         [1.0 / tau, 0.0]]
    C = [[1.0, 0.0, 0.0]]               # the encoder: the handle's position
    return StateSpaceDevice(
        A, B, C, None,
        inputs=("i_cmd", "F_hand"), outputs=("x",), states=("x", "v", "i"),
        units={"i_cmd": "A"},           # the command's unit; ports are SI (m, N)
        ports={"command": "i_cmd", "position": "x",
               "interaction_force": "F_hand", "interaction_position": "x"},
    )


def build_spec(points: int = 25) -> DesignSpec:
    """The design problem: the master's gains in A/m and A·s/m, the slave's in V/m and V/N."""
    delay = Channel("delay", 0.002)                                   # s, exact
    system = Teleoperator(master=handle(), slave=preset("paper"), to_slave=delay,
                          to_master=delay)
    return DesignSpec(
        method="nlp",
        points=points,
        objectives=("intersystem_stiffness", "drag"),
        variables=(
            Variable("master.Kp", ("master.Kp",), 10.0, 1000.0, "log"),    # A/m
            Variable("slave.Kp", ("slave.Kp",), 300.0, 20000.0, "log"),    # V/m
            Variable("slave.Kf", ("slave.Kf",), 0.0, 0.08, "linear"),      # V/N
        ),
        constraints=Constraints(common_gain_margin=1.5, min_damping=0.02, delay_max=0.003,
                                Ke_max=1.0e5),
        scenarios=(Scenario("nominal", system),),
        base_gains={"master.Kd": 2.0},                                     # A·s/m, held
    )


def main(argv: list[str]) -> int:
    quick = "--quick" in argv or os.environ.get("TELEOP_QUICK") == "1"
    spec = build_spec(points=3 if quick else 25)
    system = spec.scenarios[0].system
    print("Haptic handle (state space, current-commanded) and the paper's slave, 2 ms of delay"
          "  (examples/haptic_handle.py)")
    print(f"master: {handle().describe()}")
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
