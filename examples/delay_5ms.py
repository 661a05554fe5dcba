"""Design the paper's teleoperator under 5 ms of pure channel delay each way.

Both sides are Table 1 of the paper; a tied position gain Kp (V/m) and a tied force gain Kf
(V/N) are chosen to trade intersystem stiffness against slew drag, with every design on the
front stable with a common gain margin of 1.5, a damping ratio of at least 0.02, for every
channel delay up to 1.5 ms, and in contact with any environment up to 1e5 N/m. The
recommendation (the knee of the front) is then verified independently of the optimizer:
exact-delay roots, every constraint, margins, and two simulations.

Run::

    python examples/delay_5ms.py            # 25 points on the front
    python examples/delay_5ms.py --quick    # 3 points (or TELEOP_QUICK=1)

Copy this file and edit PROBLEM to design your own teleoperator: it is a problem file, the
same TOML that ``teleop-design design PROBLEM.toml`` reads.
"""

from __future__ import annotations

import os
import sys

from teleop_design.problem_file import parse_problem
from teleop_design.synthesis.api import design
from teleop_design.synthesis.report import format_design

PROBLEM = """
title = "Paper teleoperator under 5 ms of channel delay"

[system]
kind = "teleoperator"

[params]
preset = "paper"

[channel]
model = "delay"        # the pure delay e^(-sT), analysed exactly
T = 0.005              # s, each way

[design]
method = "nlp"
points = 25

[design.variables]
Kp = { low = 60.0, high = 3000.0, scale = "log", tied = true }   # V/m
Kf = { low = 0.0, high = 0.08, tied = true }                      # V/N

[design.constraints]
common_gain_margin = 1.5
min_damping = 0.02
delay_max = 0.0075     # s
Ke_max = 1.0e5         # N/m
"""


def main(argv: list[str]) -> int:
    quick = "--quick" in argv or os.environ.get("TELEOP_QUICK") == "1"
    problem = parse_problem(PROBLEM, "examples/delay_5ms.py")
    # quick mode: 3 points on the front, not refined near the knee, and the margins not beyond
    # what the constraints need
    result = design(problem, points=3 if quick else None, with_margins=not quick,
                    refine=not quick)
    note = (["quick mode: 3 front points, not refined near the knee; margins beyond the "
             "constraints skipped"] if quick else [])
    print(format_design(result, result.spec, title=problem.title, source=problem.source, note=note))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
