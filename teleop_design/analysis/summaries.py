"""Results the command reports that no single analysis returns as such.

- :func:`loop_stability`: the poles and the stability verdict of a closed loop at its gains,
  with or without exact delays (the rightmost characteristic roots then);
- :func:`delay_root_locus`: the root locus under an exact delay along a gain (a bare gain name
  of a teleoperator ties both sides) or a Table 1 parameter.

Numerics only: nothing here prints or reads files.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..models.closed_loop import ClosedLoop
from ..models.digital import SampledLoop
from ..models.system import GAIN_UNITS, Effector, System
from ..params import PARAM_INFO
from .locus import RootLocus
from .poles import damping, spectrum

__all__ = ["LoopStability", "delay_root_locus", "loop_stability"]

@dataclass(frozen=True)
class LoopStability:
    """The poles of a closed loop at its gains and whether it is stable.

    Attributes
    ----------
    poles
        The finite poles, rad/s (with an exact delay: the ``n_dynamic`` rightmost
        characteristic roots of the delay system).
    natural_frequency, damping
        ``|s|`` (rad/s) and ``−Re s / |s|`` of each pole.
    spectral_abscissa
        The largest real part, rad/s (negative: stable).
    condition
        The largest eigenvalue condition number (``None`` with an exact delay).
    stable
        ``True`` only when the verdict is ``"stable"``.
    stability
        ``"stable"``, ``"unstable"`` or ``"undecided"`` (a pole within its error bound of the
        axis, or delay roots that did not converge).
    reason
        Why undecided, else ``None``.
    delay
        Whether the loop has an exact delay.
    spectral_radius
        Under a digital controller, the largest ``|z|`` of the sampled-data loop (below 1:
        stable); ``None`` for a continuous one.
    """

    poles: NDArray[np.complex128]
    natural_frequency: NDArray[np.float64]
    damping: NDArray[np.float64]
    spectral_abscissa: float
    condition: float | None
    stable: bool
    stability: str
    reason: str | None
    delay: bool
    spectral_radius: float | None = None


def loop_stability(loop: ClosedLoop | SampledLoop) -> LoopStability:
    """The poles and stability verdict of ``loop`` at its gains (see :class:`LoopStability`).

    A :class:`~teleop_design.models.SampledLoop` (a digital controller) gives its poles mapped
    back to ``s``, the rightmost ``n_plant`` of them, and its spectral radius; a channel's
    delay is then part of the loop's memory (``delay`` is whether one is).

    Raises
    ------
    RequestError
        The loop's algebraic part is singular at these gains.
    """
    if isinstance(loop, SampledLoop):
        spec = spectrum(loop)
        poles = np.asarray(spec.poles, dtype=complex)
        poles = poles[np.isfinite(poles)]
        poles = poles[np.lexsort((poles.imag, -poles.real))][: loop.n_plant]
        has_delay = any(p.name != "local" for p in loop.parts)
        return LoopStability(poles, np.abs(poles), np.asarray(damping(poles), dtype=float),
                             float(spec.spectral_abscissa), float(spec.condition),
                             bool(spec.stable), spec.stability, spec.reason, has_delay,
                             float(spec.spectral_radius))
    if loop.has_delay:
        from .delay import delay_spectrum

        roots = delay_spectrum(loop, count=loop.n_dynamic)
        poles, sa, cond = roots.roots, float(roots.spectral_abscissa), None
        stable = bool(sa < 0 and roots.converged)
        stability, reason = ("stable" if stable else "unstable"), None
        if not roots.converged:
            stability = "undecided"
            reason = (f"the characteristic roots did not converge with {roots.n_nodes} "
                      "collocation nodes")
    else:
        spec = spectrum(loop)
        poles, sa, cond, stable = (spec.poles, float(spec.spectral_abscissa), spec.condition,
                                   bool(spec.stable))
        stability, reason = spec.stability, spec.reason
    poles = np.asarray(poles, dtype=complex)
    return LoopStability(poles, np.abs(poles), np.asarray(damping(poles), dtype=float), sa,
                         None if cond is None else float(cond), stable, stability, reason,
                         bool(loop.has_delay))


def delay_root_locus(system: System, gains: Mapping[str, float], vary: str, low: float,
                     high: float) -> RootLocus:
    """The rightmost characteristic roots of ``system`` under its exact delay along ``vary``
    over ``[low, high]`` (finite), as a :class:`~teleop_design.analysis.locus.RootLocus`
    (``zeros`` ``None``; ``start`` the roots at ``low``).

    ``vary`` is a gain (``"master.Kp"``; ``"Kp"`` of a teleoperator ties both sides) or a
    parameter of a side's device (``"slave.Ke"``), whose unit (the gain's: its device's
    command unit, ``"V/m"`` or ``"A/m"``) the locus carries.

    Raises
    ------
    RequestError
        An unknown name or a bad range (from :func:`~teleop_design.analysis.delay.delay_locus`).
    """
    from .delay import delay_locus
    from .path import parameter_loop

    side, _, base = vary.rpartition(".")
    if base in GAIN_UNITS:
        loop = system.closed_loop(gains)
        names: str | list[str] = vary
        if not side and not isinstance(system, Effector):
            names = [f"master.{base}", f"slave.{base}"]
    else:
        loop = parameter_loop(system, gains, vary)
        names = vary
    d = delay_locus(loop, names, low, high)
    unit = system.gain_unit(vary) if base in GAIN_UNITS else PARAM_INFO[base][0]
    # named as asked, as the delay-free locus is ("Kp", tied on both sides)
    limits = replace(d.limits, vary=vary, unit=unit)
    return RootLocus(vary, unit, d.gains, d.roots, d.roots[0].copy(), None, limits)
