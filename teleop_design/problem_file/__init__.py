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
