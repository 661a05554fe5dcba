"""Pareto fronts by nonlinear programming: CasADi and IPOPT on tracked characteristic roots.

The ε-constraint method: maximise (or minimise) the first objective subject to the second
``<= ε`` (``>= ε`` where it is maximised), each level one smooth NLP with exact derivatives,
warm started from its neighbour on the front; the stability-type constraints act on tracked
characteristic roots of loop cases, the objectives and smooth limits on the bordered port
systems at ``s = 0``, and every point is re-verified by
:func:`~teleop_design.synthesis.evaluate.evaluate` (an active-set loop). The formulation, its
scaling, the branch passes and the counting are derived in ``docs/nlp.md``.

Modules: :mod:`.sweep` (the public entry points and the sweep), :mod:`.formulation` (loop
cases, solves, the active-set check), :mod:`.program` (the CasADi program and one IPOPT run),
:mod:`.cases` and :mod:`.ports` (the loops and port systems in the method's variables),
:mod:`.variables`, :mod:`.checker` (the forked worker pool), :mod:`.settings`
(:class:`NlpSettings`).

``llewellyn`` is not modelled (a condition over all frequencies): the check enforces it.
``force_bandwidth`` is not supported as an objective; use the ``grid`` method.
"""

from .point import NlpPoint, NlpStatus
from .settings import NlpSettings
from .sweep import nlp_front, nlp_level, nlp_point

__all__ = ["NlpStatus", "NlpPoint", "NlpSettings", "nlp_point", "nlp_front", "nlp_level"]
