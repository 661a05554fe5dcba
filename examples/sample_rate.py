"""What sample rate does the paper's teleoperator need? Design it at several rates.

Both sides are Table 1 of the paper and the law runs on a computer (``[controller]``): every
measurement sampled every ``Ts``, each command applied through a zero-order hold half a sample
after its samples, ``Kd`` unused. At each rate a tied position gain Kp (V/m) and a tied force
gain Kf (V/N) trade intersystem stiffness against slew drag, every design stable with a
common gain margin of 1.5 and a damping ratio of at least 0.02 in the sampled-data loop.
The stiffest design with a slew drag of at most 120 N·s/m is recommended at each rate and
verified with the controller running at that rate (two simulations of the continuous plant
under the sampled law). The table at the end answers the question: the stiffness each rate
allows.

Run::

    python examples/sample_rate.py            # 0.5, 1, 2 and 5 kHz, 9 points each
    python examples/sample_rate.py --quick    # 1 and 5 kHz, 3 points (or TELEOP_QUICK=1)

Copy this file and edit PROBLEM (a problem file, the same TOML that ``teleop-design design``
reads) and RATES.
"""

from __future__ import annotations

import os
import sys

from teleop_design.problem_file import parse_problem
from teleop_design.synthesis.api import design
from teleop_design.synthesis.report import format_design

PROBLEM = """
title = "Paper teleoperator under a digital controller"

[system]
kind = "teleoperator"

[params]
preset = "paper"

[controller]
Ts = {Ts}                      # s
compute_delay_samples = 0.5    # the command half a sample after its samples

[gains.master]
Kp = 1000.0

[gains.slave]
Kp = 1000.0

[design]
method = "nlp"
points = 9
objectives = ["intersystem_stiffness", "drag"]

[design.variables]
Kp = {{ low = 200.0, high = 20000.0, scale = "log", tied = true }}
Kf = {{ low = 0.0, high = 0.05, tied = true }}

[design.constraints]
common_gain_margin = 1.5
min_damping = 0.02
"""

RATES = (500.0, 1000.0, 2000.0, 5000.0)  # Hz
QUICK_RATES = (1000.0, 5000.0)
MAX_DRAG = 120.0  # N·s/m


def main(argv: list[str]) -> int:
    quick = "--quick" in argv or os.environ.get("TELEOP_QUICK") == "1"
    rows = []
    for rate in QUICK_RATES if quick else RATES:
        problem = parse_problem(PROBLEM.format(Ts=repr(1.0 / rate)),
                                default_title=f"{rate:g} Hz")
        # quick mode: 3 points, not refined near the knee, margins beyond the constraints
        # skipped
        result = design(problem, points=3 if quick else None, max_drag=MAX_DRAG,
                        with_margins=not quick, refine=not quick)
        note = (["quick mode: 3 front points, not refined near the knee; margins beyond the "
                 "constraints skipped"] if quick else [])
        print(format_design(result, result.spec, title=f"{problem.title}, {rate:g} Hz",
                            source="examples/sample_rate.py", note=note))
        print()
        rows.append((rate, result))
    print(f"the stiffest design with a slew drag of at most {MAX_DRAG:g} N·s/m, by sample rate:")
    print(f"  {'rate (Hz)':>10}  {'k_is (N/m)':>11}  {'drag (N·s/m)':>12}  verified")
    for rate, r in rows:
        if r.gains is None:
            print(f"  {rate:>10g}  {'-':>11}  {'-':>12}  no design")
            continue
        print(f"  {rate:>10g}  {r.intersystem_stiffness:>11.5g}  {r.drag:>12.5g}  "
              f"{'yes' if r.verified else 'no'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
