"""The ``lmi`` design method: structured static gains that minimise an H∞ norm under a decay
rate, by a monotone iteration of LMIs, with certificates.

The loop closed by ``u = K y``, ``K = Σ g_i K_i``, is affine in the gains; the method
minimises a certified bound ``γ`` on the H∞ norm of a chosen transfer (for a teleoperator,
the operator's force to the hand-tool mismatch ``x_h − x_e``, m/N) with every pole left of
``−α``, over the gains in their bounds. The bilinear problem is solved by an inner convex
(Young) relaxation whose bounds never increase, every point checked again in float64; beside
it, a full state-feedback bound says how far any controller could go by the same conditions.
The derivation, the proof of monotonicity, the start, the scaling and the references are in
``docs/lmi_design.md``.

Modules: ``setup`` (the request and its data affine in the variables), ``problem`` (the
scaled problem, its float64 check, an independent H∞ norm), ``iteration`` (the steps and
the monotone iteration), ``design`` (:func:`lmi_design`, :class:`LmiSettings`),
``state_feedback`` (:func:`state_feedback_bound`), ``results`` (what they return) and
``front`` (:func:`lmi_front`, the method of :func:`~teleop_design.synthesis.front.pareto_front`).
"""

from .design import LmiSettings, lmi_design
from .front import lmi_front
from .results import LmiDesign, LmiScaling, LmiStatus, StateFeedbackBound
from .setup import MISMATCH
from .state_feedback import state_feedback_bound

__all__ = [
    "LmiSettings",
    "LmiStatus",
    "LmiScaling",
    "StateFeedbackBound",
    "LmiDesign",
    "lmi_design",
    "state_feedback_bound",
    "MISMATCH",
    "lmi_front",
]
