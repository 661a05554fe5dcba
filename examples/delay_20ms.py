"""Design the paper's teleoperator under 20 ms of pure channel delay each way.

Both sides are Table 1 of the paper; a tied position gain Kp (V/m) and a tied force gain Kf
(V/N) are chosen to trade intersystem stiffness against slew drag, with every design on the
front stable with a common gain margin of 1.5, a damping ratio of at least 0.02, for every
channel delay up to 1.5 ms, and in contact with any environment up to 1e5 N/m. The
recommendation (the knee of the front) is then verified independently of the optimizer:
exact-delay roots, every constraint, margins, and two simulations.

Run::

    python examples/delay_20ms.py            # 25 points on the front
    python examples/delay_20ms.py --quick    # 3 points (or TELEOP_QUICK=1)

Copy this file and edit PROBLEM to design your own teleoperator: it is a problem file, the
same TOML that ``teleop-design design PROBLEM.toml`` reads.
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace

from teleop_design import Channel
from teleop_design.analysis.delay import delay_spectrum
from teleop_design.analysis.poles import damping
from teleop_design.problem_file import parse_problem
from teleop_design.synthesis.api import design
from teleop_design.synthesis.report import format_design

PROBLEM = """
title = "Paper teleoperator under 20 ms of channel delay"

[system]
kind = "teleoperator"

[params]
preset = "paper"

[channel]
model = "delay"        # the pure delay e^(-sT), analysed exactly
T = 0.020              # s, each way

[design]
method = "nlp"
points = 25

[design.variables]
Kp = { low = 15.0, high = 800.0, scale = "log", tied = true }   # V/m
Kf = { low = 0.0, high = 0.08, tied = true }                      # V/N

[design.constraints]
common_gain_margin = 1.5
min_damping = 0.02
delay_max = 0.030      # s
Ke_max = 1.0e5         # N/m
"""


def main(argv: list[str]) -> int:
    quick = "--quick" in argv or os.environ.get("TELEOP_QUICK") == "1"
    problem = parse_problem(PROBLEM, "examples/delay_20ms.py")
    designed = problem
    if quick:  # a rational stand-in for the delay, checked against the exact delay below
        pade = Channel("pade", problem.system.to_slave.T, order=6)
        designed = replace(problem, system=replace(problem.system, to_slave=pade, to_master=pade))
    # quick mode: 3 points on the front, not refined near the knee, and the margins not beyond
    # what the constraints need
    result = design(designed, points=3 if quick else None, with_margins=not quick,
                    refine=not quick)
    spec = result.spec
    note = ["quick mode: the 20 ms delay replaced by its Padé approximant of order 6; 3 front "
            "points; margins beyond the constraints skipped"] if quick else []
    print(format_design(result, spec, title=problem.title, source=problem.source, note=note))
    if quick and result.verification is not None:
        exact = delay_spectrum(problem.system.closed_loop(result.verification.gains))
        cplx = exact.roots[abs(exact.roots.imag) > 1e-9 * abs(exact.roots)]
        print(f"exact 20 ms delay at these gains: spectral abscissa "
              f"{exact.spectral_abscissa:.5g} rad/s (Padé model: "
              f"{result.verification.spectral_abscissa:.5g} rad/s), smallest damping ratio "
              f"{min(damping(cplx)):.4g} (limit {spec.constraints.min_damping:g})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
