"""Exact delays: characteristic roots, delay margins, and limits and loci along a gain.

A loop with a pure-delay channel is ``dx/dt = A x(t) + Σ_k A_k x(t − τ_k)``:

- :mod:`.roots`: :func:`characteristic_roots` (Chebyshev collocation + Newton, the node rule),
  :func:`delay_spectrum` of a closed loop;
- :mod:`.margin`: :func:`delay_margin` (the smallest destabilizing extra channel delay),
  :func:`matrix_delay_margin`, :func:`delay_crossings`;
- :mod:`.limits`: :func:`delay_limits`, :func:`gain_crossings`, :func:`delay_locus` along a gain,
  :func:`resolvable_top`.

The methods and their derivations: ``docs/delay.md``.
"""

from .limits import DelayLocus, delay_limits, delay_locus, gain_crossings, resolvable_top
from .margin import DelayCrossing, DelayMargin, delay_crossings, delay_margin, matrix_delay_margin
from .roots import MAX_COUNT_PER_STATE, MAX_NODES, DelayRoots, characteristic_roots, delay_spectrum

__all__ = [
    "DelayRoots", "characteristic_roots", "delay_spectrum",
    "DelayCrossing", "delay_crossings",
    "DelayMargin", "matrix_delay_margin", "delay_margin",
    "delay_limits", "gain_crossings", "DelayLocus", "delay_locus", "resolvable_top",
    "MAX_NODES", "MAX_COUNT_PER_STATE",
]
