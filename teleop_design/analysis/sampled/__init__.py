"""Sampled-data analyses: the loop under a digital controller (:mod:`teleop_design.models.digital`).

The public analyses (``spectrum``, ``path_along``, ``stability_limits``, ``root_locus``,
``margins``, ``criteria``, ``hybrid_response``, ``contact_range``) take a system with a
``controller`` and dispatch here; see ``docs/digital.md``.
"""

from .._dispatch import register
from . import margins, passivity, response, simulate, stability

__all__ = ["margins", "passivity", "response", "simulate", "stability"]

# what the generic analyses hand a digital system to (analysis/_dispatch.py)
register(
    sampled_spectrum=stability.sampled_spectrum,
    sampled_path=stability.sampled_path,
    sampled_crossings=stability.sampled_crossings,
    sampled_limits=stability.sampled_limits,
    log_poles=stability.log_poles,
    sampled_locus_poles=stability.sampled_locus_poles,
    sampled_locus_zeros=stability.sampled_locus_zeros,
    sampled_root_locus=stability.sampled_root_locus,
    min_damping_sampled=margins.min_damping_sampled,
    gain_margin_sampled=margins.gain_margin_sampled,
    gain_margins_sampled=margins.gain_margins_sampled,
    common_gain_margin_sampled=margins.common_gain_margin_sampled,
    margins_sampled=margins.margins_sampled,
    delay_margin_sampled=margins.delay_margin_sampled,
    contact_range_sampled=margins.contact_range_sampled,
    static_contact=response.static_contact,
    free_space_impedance=response.free_space_impedance,
    force_bandwidth=response.force_bandwidth,
    hybrid_response=response.hybrid_response,
    kind=response.kind,
    as_sampled=response.as_sampled,
    hybrid_problem=response._hybrid_problem,
    default_omega=response._default_omega,
)
