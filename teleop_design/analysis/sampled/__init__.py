"""Sampled-data analyses: the loop under a digital controller (:mod:`teleop_design.models.digital`).

The public analyses (``spectrum``, ``path_along``, ``stability_limits``, ``root_locus``,
``margins``, ``criteria``, ``hybrid_response``, ``contact_range``) take a system with a
``controller`` and dispatch here; see ``docs/digital.md``.
"""
