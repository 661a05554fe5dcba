"""Stability margins and the contact range of a loop under a digital controller.

The counterparts of :mod:`teleop_design.analysis.margins` and
:func:`teleop_design.analysis.criteria.contact_range`, with the same result types:

- spectral abscissa ``ln ρ / Ts`` and the smallest damping ratio of the discrete poles mapped
  back to ``s = ln z / Ts`` (a pole at ``z = 0``, a sample of pure delay, has no damping and
  is left out);
- gain margins: the stable interval around each nominal gain from the exact unit-circle
  crossings along it (:mod:`~teleop_design.analysis.sampled.stability`), over the whole line;
- the common gain margin along ``F(α) = F_0 + α Σ g_i F_i`` (the low-rank unit-circle pencil;
  a loop too large for it by continuation up to ``α = 1e3``, and ``searched_ratio`` says so);
- the delay margin in time: an extra channel delay ``Δ`` adds to each delayed command part's
  ``m Ts + φ``, and its whole samples and fraction change ``F`` non-affinely, so ``Δ`` is
  scanned from 0 in steps of ``Ts / resolution`` (default ``Ts / 16``) and the first change
  of the unstable count is bracketed to 1e-9 relative; the scan stops at the first
  instability or at the search bound (:func:`delay_search_bound`). A stability window
  narrower than the step may be missed: the step is the stated resolution;
- the contact range: ``slave.Ke`` (``Ke`` for an effector) in ``[0, Ke_max]`` enters ``F``
  through matrix exponentials, so it is followed by continuation (400 logarithmic values,
  each change of the unstable count bracketed to 1e-12 relative).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from ..._args import check_mapping, check_real
from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.digital import SampledLoop, sample_loop
from ...models.system import CHANNELS, Effector, Teleoperator
from ..criteria import ContactRange
from ..delay.margin import DIRECTIONS, DelayMargin
from ..margins import DELAY_SEARCH, GainMargin, Margins, _margin_from, _min_damping
from .stability import (
    as_sampled,
    exact_over_the_line,
    sampled_limits,
    sampled_path,
    sampled_spectrum,
    scale_path_sampled,
)

__all__ = [
    "gain_margin_sampled", "gain_margins_sampled", "common_gain_margin_sampled",
    "delay_margin_sampled", "delay_search_bound", "margins_sampled", "contact_range_sampled",
    "min_damping_sampled", "DELAY_RESOLUTION",
]

DELAY_RESOLUTION = 16
"""Default steps per sample period of the delay-margin scan (``Ts / 16``)."""
_DELAY_REL = 1e-9  # relative width of the bracketed delay margin


def _unit(system: object, loop: SampledLoop, name: str) -> str:
    if isinstance(system, (Effector, Teleoperator)):
        try:
            return system.gain_unit(name)
        except RequestError:
            return ""
    return loop.gain_unit(name)


@with_single_blas_thread
def min_damping_sampled(system: object, gains: Mapping[str, float] | None = None) -> float | None:
    """Smallest damping ratio ``−Re s / |s|`` of the complex discrete poles mapped to ``s``
    (1), ``None`` if none (as :func:`~teleop_design.analysis.margins.min_damping`)."""
    s = sampled_spectrum(system, gains).poles
    return _min_damping(s[np.isfinite(s)])


@with_single_blas_thread
def gain_margin_sampled(system: object, gains: Mapping[str, float] | None, name: str) -> GainMargin:
    """The stable interval around the nominal value of gain ``name`` of a digital system
    (exact unit-circle crossings over the whole line).

    Raises
    ------
    RequestError
        An unknown gain.
    """
    loop = as_sampled(system, gains)
    loop.check_gain(name)
    nominal = float(loop.gains[name])
    lim = sampled_limits(sampled_path(loop, None, name), -np.inf, np.inf)
    return _margin_from(name, _unit(system, loop, name), nominal, lim, None)


@with_single_blas_thread
def gain_margins_sampled(system: object, gains: Mapping[str, float] | None = None) -> dict[str, GainMargin]:
    """:func:`gain_margin_sampled` of every nonzero gain, keyed like ``"master.Kp"``."""
    loop = as_sampled(system, gains)
    return {n: gain_margin_sampled(system, gains, n) for n, v in loop.gains.items() if v != 0}


@with_single_blas_thread
def common_gain_margin_sampled(system: object, gains: Mapping[str, float] | None = None) -> GainMargin:
    """The factor by which all gains together can grow and keep the digital loop stable
    (:func:`~teleop_design.analysis.margins.common_gain_margin`). Exact over ``α >= 0``
    where a pencil method applies; a loop too large for them
    (:func:`~teleop_design.analysis.sampled.stability.exact_over_the_line`) is followed by
    continuation over ``α`` in ``[0, 1e3]``, and ``searched_ratio`` is then 1e3.

    Raises
    ------
    RequestError
        Every gain is zero.
    """
    loop = as_sampled(system, gains)
    if not any(loop.gains.values()):
        raise RequestError("every gain is zero: there is no common gain margin")
    path = scale_path_sampled(loop)
    if not exact_over_the_line(path):
        top = 1e3
        lim = sampled_limits(path, 0.0, top)
        return _margin_from("scale", "1", 1.0, lim, top)
    lim = sampled_limits(path, 0.0, np.inf)
    return _margin_from("scale", "1", 1.0, lim, None)


# --------------------------------------------------------------------------- delay margin


def _delay_loop(system: Teleoperator, gains: Mapping[str, float],
                chosen: tuple[str, ...]) -> tuple[float, object]:
    """``(base, F(Δ))``: the chosen channels' present delay and the transition at an extra
    delay ``Δ`` (s) on them."""
    plant = system.loop_plant(delay_terms=chosen)
    assert system.controller is not None
    ctrl = system.controller
    on = [set(t.channels) <= set(chosen) and bool(t.channels) for t in plant.Cy_delayed]
    base = max([t.tau for t, o in zip(plant.Cy_delayed, on) if o] + [0.0])

    def F(delta: float) -> np.ndarray:
        terms = tuple(replace(t, tau=t.tau + delta) if o else t
                      for t, o in zip(plant.Cy_delayed, on))
        return sample_loop(replace(plant, Cy_delayed=terms), ctrl, gains).transition()

    return base, F


def delay_search_bound(system: Teleoperator, gains: Mapping[str, float] | None = None, *,
                       directions: str = "both") -> float:
    """How far (s) :func:`delay_margin_sampled` scans the extra delay: twice the delay margin
    of the continuous counterpart (the same teleoperator without the controller,
    :func:`~teleop_design.analysis.delay.delay_margin`) plus 8 sample periods; 64 sample
    periods where no delay destabilizes the continuous loop (or it is unstable)."""
    from ..delay import delay_margin

    assert system.controller is not None
    Ts = system.controller.Ts
    dm = delay_margin(system.with_controller(None), gains, directions=directions)  # type: ignore[arg-type]
    if dm.margin is None or dm.margin == 0.0:
        return 64 * Ts
    return 2 * float(dm.margin) + 8 * Ts


@with_single_blas_thread
def delay_margin_sampled(
    system: Teleoperator,
    gains: Mapping[str, float] | None = None,
    *,
    directions: str = "both",
    resolution: int = DELAY_RESOLUTION,
    search: float | None = None,
) -> DelayMargin:
    """Smallest extra channel delay (s) that makes the digital teleoperator unstable.

    Parameters
    ----------
    system
        A :class:`Teleoperator` with a digital controller.
    gains
        Gain values (missing gains 0).
    directions
        ``"both"`` (the same extra delay each way), ``"to_slave"`` or ``"to_master"``.
    resolution
        Steps per sample period of the scan (2 to 1024): a change of stability between two
        steps that comes back before the next is not seen.
    search
        Top of the scan, s (default :func:`delay_search_bound`).

    Returns
    -------
    DelayMargin
        ``margin`` 0.0 if unstable without extra delay, ``None`` if no delay up to the
        search bound destabilizes; ``omega`` the frequency ``|arg z| / Ts`` of the pole
        nearest the circle at the margin (rad/s); ``total_delay`` the chosen channels'
        delay at the margin; ``method`` ``"scan"`` (or ``"spectrum"`` at margin 0).

    Raises
    ------
    RequestError
        Not a digital teleoperator, an unknown direction, or a bad ``resolution``/``search``.
    """
    if not (isinstance(system, Teleoperator) and system.digital):
        raise RequestError("the digital delay margin needs a Teleoperator with a digital "
                           "controller (an effector has no channel)", key="system")
    if not isinstance(directions, str) or directions not in DIRECTIONS:
        raise RequestError(f"directions must be one of {', '.join(DIRECTIONS)}, got "
                           f"{directions!r}", key="directions")
    if isinstance(resolution, bool) or not isinstance(resolution, int) or not 2 <= resolution <= 1024:
        raise RequestError(f"resolution must be an integer from 2 to 1024, got {resolution!r}",
                           key="resolution")
    g = dict(gains or {})
    system.sampled_loop(g)  # checks the gains and sensors
    chosen = CHANNELS if directions == "both" else (directions,)
    base, F = _delay_loop(system, g, chosen)
    Ts = system.controller.Ts  # type: ignore[union-attr]
    top = delay_search_bound(system, g, directions=directions) if search is None else \
        check_real(search, "search", 0.0, 10.0, open_low=True)

    def count(d: float) -> int:
        z = np.linalg.eigvals(F(d))
        return int(np.sum(~(np.abs(z) < 1.0)))

    if count(0.0):
        return DelayMargin(0.0, None, base, "spectrum")  # type: ignore[arg-type]
    step = Ts / resolution
    n = max(1, math.ceil(top / step - 1e-9))
    prev = 0.0
    for i in range(1, n + 1):
        d = min(i * step, top)
        if count(d):
            def c(x: float) -> int:
                return 0 if count(x) == 0 else 1
            while d - prev > _DELAY_REL * d:
                m = 0.5 * (prev + d)
                if c(m):
                    d = m
                else:
                    prev = m
            z = np.linalg.eigvals(F(d))
            w = float(abs(np.angle(z[np.argmax(np.abs(z))]))) / Ts
            return DelayMargin(d, w, base + d, "scan")  # type: ignore[arg-type]
        prev = d
    return DelayMargin(None, None, None, "scan")  # type: ignore[arg-type]


# --------------------------------------------------------------------------- summary


@with_single_blas_thread
def margins_sampled(
    system: object,
    gains: Mapping[str, float] | None = None,
    *,
    delay_search: float = DELAY_SEARCH,
    resolution: int = DELAY_RESOLUTION,
) -> Margins:
    """:func:`~teleop_design.analysis.margins.margins` of a digital system or a sampled loop.

    ``delay_search`` is accepted for the continuous signature's sake and unused (the gain
    crossings are exact over the whole line). The delay margin needs a digital
    :class:`Teleoperator` (``delay_applicable`` false otherwise); ``resolution`` is its
    scan's steps per sample period.
    """
    check_mapping(gains, "gains")
    check_real(delay_search, "delay_search", 1.0, 1e3, open_low=True)
    loop = as_sampled(system, gains)
    sp = sampled_spectrum(loop)
    s = sp.poles
    g = dict(gains or {})
    if sp.stable:
        gm = gain_margins_sampled(loop)
        for name, m in gm.items():
            gm[name] = replace(m, unit=_unit(system, loop, name))
        common = common_gain_margin_sampled(loop) if any(loop.gains.values()) else None
    else:
        gm = {n: GainMargin(n, _unit(system, loop, n), float(v), None, None, None)
              for n, v in loop.gains.items() if v != 0}
        common = (GainMargin("scale", "1", 1.0, None, None, None)
                  if any(loop.gains.values()) else None)
    if isinstance(system, Teleoperator):
        dm = delay_margin_sampled(system, g, directions="both", resolution=resolution)
        dmargin = None if dm.margin is None else float(dm.margin)
        domega = None if dm.omega is None else float(dm.omega)
        applicable = True
    else:
        dmargin, domega, applicable = None, None, False
    return Margins(sp.stable, float(sp.spectral_abscissa), _min_damping(s[np.isfinite(s)]),
                   gm, common, dmargin, domega, applicable)


@with_single_blas_thread
def contact_range_sampled(system: Effector | Teleoperator, gains: Mapping[str, float] | None = None,
                          *, Ke_max: float = 1e9) -> ContactRange:
    """:func:`~teleop_design.analysis.criteria.contact_range` of a digital system: the stable
    intervals of ``Ke`` in ``[0, Ke_max]`` N/m by continuation (``searched_to = Ke_max``).

    Raises
    ------
    RequestError
        Not a digital effector or teleoperator, or a bad ``Ke_max``.
    """
    if not (isinstance(system, (Effector, Teleoperator)) and system.digital):
        raise RequestError("contact_range_sampled needs an Effector or a Teleoperator with a "
                           "digital controller", key="system")
    if not (isinstance(Ke_max, (int, float)) and np.isfinite(Ke_max) and Ke_max > 0):
        raise RequestError(f"Ke_max must be a positive finite stiffness (N/m), got {Ke_max!r}",
                           key="Ke_max")
    vary = "slave.Ke" if isinstance(system, Teleoperator) else "Ke"
    path = sampled_path(system, gains or {}, vary)
    top = float(Ke_max)
    lim = sampled_limits(path, 0.0, top)  # a parameter: continuation (A0 = A1 = None)
    iv = tuple((float(a), float(b)) for a, b in lim.stable_intervals)
    if not iv or iv[0][0] > 0:
        critical: float | None = 0.0
    else:
        critical = None if iv[0][1] >= top else iv[0][1]
    return ContactRange(iv, critical, lim.crossings, vary, top)

