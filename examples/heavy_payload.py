"""Design the paper's teleoperator for a slave carrying a 2 kg payload, and empty.

The slave grips a 2 kg payload (its touch load M6 = 2 kg, moving with the slave's load) in
normal operation, which is the nominal system: the objectives (intersystem stiffness, slew
drag) and the verification simulations are for it. A second parameter set, the empty
gripper, must meet every constraint too, so the recommended gains stay safe when the payload
is released. The channel is a pure delay of 2 ms each way.

Run::

    python examples/heavy_payload.py            # 25 points on the front
    python examples/heavy_payload.py --quick    # 3 points (or TELEOP_QUICK=1)

Copy this file and edit PROBLEM: it is a problem file, the same TOML that
``teleop-design design PROBLEM.toml`` reads; ``[[design.scenarios]]`` adds parameter sets.
"""

from __future__ import annotations

import os
import sys

from teleop_design.problem_file import parse_problem
from teleop_design.synthesis.api import design
from teleop_design.synthesis.report import format_design

PROBLEM = """
title = "Paper teleoperator, slave carrying 2 kg, 2 ms of channel delay"

[system]
kind = "teleoperator"

[params]
preset = "paper"

[params.slave]
M6 = 2.0               # kg: the payload held by the slave

[channel]
model = "delay"
T = 0.002              # s, each way

[design]
method = "nlp"
points = 25

[design.variables]
Kp = { low = 100.0, high = 8000.0, scale = "log", tied = true }   # V/m
Kf = { low = 0.0, high = 0.08, tied = true }                      # V/N

[design.constraints]
common_gain_margin = 1.5
min_damping = 0.02
delay_max = 0.003      # s
Ke_max = 1.0e5         # N/m

[[design.scenarios]]
name = "empty gripper"
params.slave = { M6 = 0.0 }
"""


def main(argv: list[str]) -> int:
    quick = "--quick" in argv or os.environ.get("TELEOP_QUICK") == "1"
    problem = parse_problem(PROBLEM, "examples/heavy_payload.py")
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
