"""Problem files (TOML) to systems, gains and requests, with every error a user can make.

A problem file::

    title = "Figure 7(A)"                     # optional
    [system]
    kind = "teleoperator"                     # or "effector"
    master_order = 5                          # effector: order = 5 | 3 | 2
    slave_order = 5
    [params]
    preset = "paper"                          # Table 1; any Table 1 name overrides it
    [params.master]                           # per-side overrides (teleoperator)
    M5 = 3.0
    [gains.master]                            # effector: [gains] with Kp, Kf, Kd
    Kp = 10000.0
    [gains.slave]
    Kp = 10000.0
    [channel]                                 # teleoperator only; model is required
    model = "lag"                             # none | lag | pade | delay
    T = 0.001                                 # s; T_to_slave / T_to_master per direction
    order = 3                                 # Padé order, 1 to 10 (used by "pade")
    [locus]                                   # defaults for `teleop-design locus`
    vary = "master.Kp"
    from = 0.0
    to = 1e5

Each side may instead be the user's own linear model, a *device table* (``[system.master]``,
``[system.slave]``; an effector's is ``[system.device]``)::

    [system.slave]
    model = "statespace"                      # "table1" (the default) takes `order` instead
    A = [[0.0, 1.0], [0.0, -2.0]]             # n x n, SI units
    B = [[0.0, 0.0], [3.0, 0.5]]              # n x inputs, columns in the order of `inputs`
    C = [[1.0, 0.0], [0.0, 1.0], [0.0, 2.0]]  # outputs x n, rows in the order of `outputs`
    D = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]  # outputs x inputs; absent: zero
    inputs = ["u", "F_port"]
    outputs = ["x", "v", "F"]                 # F: the damper's force, 2 v
    units = { u = "A" }                       # the command's unit (default V); ports are SI
    states = ["x", "v"]                       # optional names
    [system.slave.ports]
    command = "u"                             # the controller's output drives this input
    position = "x"                            # measured position (Kp)
    velocity = "v"                            # optional: measured velocity (Kd), else the
                                              # derivative of the position
    force = "F"                               # optional: measured force; Kf needs it
    interaction_force = "F_port"              # the operator's / environment's force, N
    interaction_position = "x"                # the port's position, m
    interaction_velocity = "v"                # optional

(:class:`~teleop_design.models.StateSpaceDevice` checks the model; every error names the
file key, ``system.slave.B``, ``system.slave.ports.force``, ``system.slave.units.x``.) A
Table 1 side's table holds ``model = "table1"`` and ``order``, which must agree with
``system.master_order`` where both are given; a state-space side takes no order. For a
state-space side ``[params.<side>]`` (and the shared ``[params]``) hold only its contact load
``Ke``, ``B6``, ``M6``; a nonzero ``Kf`` gain on a side without a force port is refused.

Missing gains are 0; a missing order is 5. ``[locus] vary`` is checked against the system
(see :func:`~teleop_design.analysis.path.vary_names`). Errors are
:class:`~teleop_design.errors.ProblemFileError` naming the file and the key, with the closest
known key suggested for a misspelt one.

The ``[design]`` table (:mod:`teleop_design.synthesis.spec` lists its keys) is read by
:func:`parse_design` into a :class:`~teleop_design.synthesis.spec.DesignSpec`; :func:`load_problem`
checks it too, so that every command reports a bad table alike.

Modules: :mod:`~teleop_design.problem_file.problem` (the file, its top-level tables) and
:mod:`~teleop_design.problem_file.design_table` (the ``[design]`` table).
"""

from .design_table import parse_design
from .problem import (
    MAX_FILE_BYTES,
    LocusRequest,
    Problem,
    load_problem,
    locus_end_problem,
    parse_problem,
    problem_from_dict,
    vary_problem,
)

__all__ = [
    "MAX_FILE_BYTES", "Problem", "LocusRequest", "load_problem", "parse_problem", "problem_from_dict",
    "parse_design",
    "vary_problem", "locus_end_problem",
]
