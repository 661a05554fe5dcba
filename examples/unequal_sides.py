"""Design a teleoperator whose master and slave differ, with the Python API instead of TOML.

The master is a light handle (load mass 1 kg, damping 8 N·s/m, stiffer structure
K4 = 5e5 N/m); the slave a heavier arm with a more compliant structure (load mass 4 kg,
K4 = 1.5e5 N/m). The channel is a pure delay of 2 ms each way. The position gains are tied
by a force reflection ratio of 1 (slave Kp = master Kp); the master's force gain is designed
and the slave's is held at 0.02 V/N.

The problem is built from the library's dataclasses directly (:class:`DesignSpec` and its
parts); :func:`teleop_design.problem_file.parse_design` builds the same from a ``[design]``
table and checks every value, which a hand-built spec skips: keep bounds positive and
``low < high``.

Run::

    python examples/unequal_sides.py            # 25 points on the front
    python examples/unequal_sides.py --quick    # 3 points (or TELEOP_QUICK=1)
"""

from __future__ import annotations

import os
import sys

from teleop_design import Channel, Teleoperator, preset
from teleop_design.synthesis.api import design
from teleop_design.synthesis.report import format_design
from teleop_design.synthesis.spec import Constraints, DesignSpec, Scenario, Variable


def build_spec(points: int = 25) -> DesignSpec:
    """The design problem: gains in V/m and V/N, stiffness N/m, delay s."""
    paper = preset("paper")
    master = paper.replace(M5=1.0, B5=8.0, K4=5.0e5)     # kg, N·s/m, N/m
    slave = paper.replace(M5=4.0, K4=1.5e5)              # kg, N/m
    delay = Channel("delay", 0.002)                      # s, exact
    system = Teleoperator(master=master, slave=slave, to_slave=delay, to_master=delay)
    return DesignSpec(
        method="nlp",
        points=points,
        objectives=("intersystem_stiffness", "drag"),
        variables=(
            Variable("master.Kp", ("master.Kp",), 100.0, 8000.0, "log"),   # V/m
            Variable("master.Kf", ("master.Kf",), 0.0, 0.08, "linear"),    # V/N
        ),
        constraints=Constraints(common_gain_margin=1.5, min_damping=0.02, delay_max=0.003,
                                Ke_max=1.0e5),
        scenarios=(Scenario("nominal", system),),
        base_gains={"slave.Kf": 0.02},                                     # V/N, held
        force_reflection=1.0,                                              # slave.Kp = master.Kp
    )


def main(argv: list[str]) -> int:
    quick = "--quick" in argv or os.environ.get("TELEOP_QUICK") == "1"
    spec = build_spec(points=3 if quick else 25)
    # quick mode: 3 points on the front, not refined near the knee, and the margins not beyond
    # what the constraints need
    result = design(spec, with_margins=not quick, refine=not quick)
    note = (["quick mode: 3 front points, not refined near the knee; margins beyond the "
             "constraints skipped"] if quick else [])
    print(format_design(result, spec, title="Unequal master and slave, 2 ms of channel delay",
                        source="examples/unequal_sides.py", note=note))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
