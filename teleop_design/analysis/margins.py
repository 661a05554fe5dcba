"""Stability margins of a closed loop (``docs/model.md``, section 3).

- spectral abscissa: the largest real part of the poles (rad/s), of the exact delay system
  where a channel is a pure delay;
- smallest damping ratio ``−Re s / |s|`` of the complex poles;
- per-gain gain margin: for each nonzero gain, the ends of the stable interval that contains
  its nominal value (the exact crossings along that gain), as ratios to the nominal value;
- common gain margin: the largest ``α`` such that every gain scaled by the same factor in
  ``[1, α)`` keeps the loop stable. ``A(α) = A_0 + α Σ_i g_i A_i`` is affine in ``α``, so this
  is a crossing problem like a single gain's (of rank above one: the Kronecker method);
- delay margin: the smallest extra channel delay that destabilizes
  (:func:`teleop_design.analysis.delay.delay_margin`).

With exact delays, the gain crossings are those of the delay system
(:func:`teleop_design.analysis.delay.delay_limits`), searched up to ``delay_search`` times
the nominal value (default :data:`DELAY_SEARCH`; a delay system has crossings without end as
a gain grows, so the search must stop somewhere).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._args import check_mapping, check_real
from .._threads import with_single_blas_thread
from ..errors import RequestError
from ..models.closed_loop import ClosedLoop
from ..models.system import System, Teleoperator, as_loop, gain_unit
from ._dispatch import digital as _digital
from ._dispatch import is_digital as _is_digital
from .crossings import StabilityLimits, stability_limits
from .path import Path, path_along
from .poles import damping, spectrum

__all__ = [
    "GainMargin",
    "Margins",
    "spectral_abscissa",
    "min_damping",
    "gain_margin",
    "gain_margins",
    "scaled_loop",
    "scale_path",
    "common_gain_margin",
    "margins",
]

DELAY_SEARCH = 4.0
"""Default multiple of the nominal value up to which gain crossings are searched with exact
delays (the search costs seconds per gain: its frequency bound grows with the range)."""


def _poles(loop: ClosedLoop) -> tuple[np.ndarray, float]:
    """The poles (rightmost roots with delays) and the spectral abscissa, rad/s."""
    if loop.has_delay:
        from .delay import delay_spectrum

        roots = delay_spectrum(loop)
        return roots.roots, float(roots.spectral_abscissa)
    sp = spectrum(loop)
    return sp.poles, float(sp.spectral_abscissa)


@with_single_blas_thread
def spectral_abscissa(system: System | ClosedLoop, gains: Mapping[str, float] | None = None) -> float:
    """Largest real part of the closed-loop poles, rad/s (the exact delay system's roots
    where a channel is a pure delay)."""
    if _is_digital(system):
        from .poles import spectrum

        return float(spectrum(system, gains).spectral_abscissa)
    return _poles(as_loop(system, gains))[1]


@with_single_blas_thread
def min_damping(system: System | ClosedLoop, gains: Mapping[str, float] | None = None) -> float | None:
    """Smallest damping ratio ``−Re s / |s|`` of the complex poles (1), ``None`` if none.

    A pole counts as complex when ``|Im s| > 1e-9 |s|``. With exact delays, the rightmost
    ``n`` characteristic roots (``n`` the model order) are the ones considered.
    """
    if _is_digital(system):
        min_damping_sampled = _digital("min_damping_sampled")

        return min_damping_sampled(system, gains)
    return _min_damping(_poles(as_loop(system, gains))[0])


def _min_damping(poles: np.ndarray) -> float | None:
    cplx = poles[np.abs(poles.imag) > 1e-9 * np.abs(poles)]
    return float(np.min(damping(cplx))) if cplx.size else None


# --------------------------------------------------------------------------- one gain


@dataclass(frozen=True)
class GainMargin:
    """Where one gain (or the common scale of all gains) leaves the stable region.

    Attributes
    ----------
    name, unit
        The gain and its unit (``"scale"``, ``"1"`` for the common factor).
    nominal
        Its nominal value.
    interval
        The stable interval ``(low, high)`` that contains the nominal value, in the gain's
        unit, or ``None`` if the loop is unstable at it.
    upper_ratio
        How far the gain can grow (away from zero) and stay stable, as a ratio to the nominal
        value: ``high / nominal`` for a positive gain (``inf``: unbounded); ``None`` if unstable.
    lower_ratio
        How far it can shrink: ``low / nominal`` for a positive gain (0 or below: stable down
        to zero and past it; ``-inf``: for every smaller value); ``None`` if unstable.
    searched_ratio
        With exact delays the crossings were searched over ``[0, searched_ratio · nominal]``
        only, and an ``inf`` ratio means "stable to there"; ``None`` where the search is exact
        over the whole line.
    """

    name: str
    unit: str
    nominal: float
    interval: tuple[float, float] | None
    upper_ratio: float | None
    lower_ratio: float | None
    searched_ratio: float | None = None


def _margin_from(
    name: str, unit: str, nominal: float, lim: StabilityLimits, searched: float | None
) -> GainMargin:
    found = None
    for lo, hi in lim.stable_intervals:
        if lo < nominal < hi:
            found = (lo, hi)
    if found is None or nominal == 0:
        return GainMargin(name, unit, nominal, found, None, None, searched)
    lo, hi = found
    if searched is not None:
        # the ends of the searched range are not crossings: report them as unbounded
        if hi >= lim.high and nominal > 0:
            hi = np.inf
        if lo <= lim.low and nominal < 0:
            lo = -np.inf
    far, near = (hi, lo) if nominal > 0 else (lo, hi)
    return GainMargin(name, unit, nominal, (float(lo), float(hi)), float(far / nominal),
                      float(near / nominal), searched)


@with_single_blas_thread
def gain_margin(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None,
    name: str,
    *,
    delay_search: float = DELAY_SEARCH,
) -> GainMargin:
    """The gain margin of one gain: the stable interval around its nominal value.

    ``system`` and ``gains`` as :func:`~teleop_design.models.as_loop`. Delay-free, the
    crossings are the exact ones along ``path_along(system, gains, name)`` over the whole
    real line; with exact delays, those of the delay system over ``[0, delay_search ·
    nominal]``.

    Raises
    ------
    RequestError
        An unknown gain.
    """
    if _is_digital(system):
        gain_margin_sampled = _digital("gain_margin_sampled")

        return gain_margin_sampled(system, gains, name)
    return _gain_margin(system, gains, name, delay_search, None)


def _gain_margin(
    system: System | ClosedLoop, gains: Mapping[str, float] | None, name: str,
    delay_search: float, stable: bool | None,
) -> GainMargin:
    """:func:`gain_margin`; ``stable``: the loop's certified stability at its nominal gains
    where the caller has it (then no root computation repeats it)."""
    loop = as_loop(system, gains)
    loop.check_gain(name)
    nominal = float(loop.gains[name])
    unit = gain_unit(system, name)
    if loop.has_delay:
        from .delay import delay_limits, resolvable_top

        _check_search(delay_search)
        if nominal == 0:
            return GainMargin(name, unit, 0.0, None, None, None, delay_search)
        ends = sorted((0.0, delay_search * nominal))
        if nominal > 0:  # the exact-delay roots resolve only to a stated limit: search to it
            top = resolvable_top(loop, name, nominal, ends[1])
            if top is not None and top < ends[1]:
                ends[1] = top
                delay_search = top / nominal
        known = None if stable is None else (nominal, stable)
        lim = delay_limits(loop, name, ends[0], ends[1], known=known)
        return _margin_from(name, unit, nominal, lim, delay_search)
    lim = stability_limits(path_along(system, gains, name), -np.inf, np.inf)
    return _margin_from(name, unit, nominal, lim, None)


@with_single_blas_thread
def gain_margins(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    delay_search: float = DELAY_SEARCH,
) -> dict[str, GainMargin]:
    """:func:`gain_margin` of every nonzero gain, keyed like ``"master.Kp"``."""
    if _is_digital(system):
        gain_margins_sampled = _digital("gain_margins_sampled")

        return gain_margins_sampled(system, gains)
    return _gain_margins(system, gains, delay_search, None)


def _gain_margins(
    system: System | ClosedLoop, gains: Mapping[str, float] | None, delay_search: float,
    stable: bool | None,
) -> dict[str, GainMargin]:
    loop = as_loop(system, gains)
    return {
        n: _gain_margin(system, gains, n, delay_search, stable)
        for n, v in loop.gains.items() if v != 0
    }


def _check_search(delay_search: float) -> None:
    if not (isinstance(delay_search, (int, float)) and np.isfinite(delay_search) and delay_search > 1):
        raise RequestError(f"delay_search must be a finite number above 1, got {delay_search!r}")


# --------------------------------------------------------------------------- all gains


def scaled_loop(loop: ClosedLoop) -> ClosedLoop:
    """The loop with one gain ``"scale"`` (nominal 1) multiplying all its gains at once.

    Every matrix ``M_0 + Σ g_i M_i`` becomes ``M_0 + α (Σ g_i M_i)``: affine in ``α``
    (the loop along its gains from zero, :meth:`~teleop_design.models.ClosedLoop.along`).
    """
    return loop.along(loop.gains, origin={}, name="scale", nominal=1.0)


def scale_path(loop: ClosedLoop) -> Path:
    """The path ``A(α) = A_0 + α Σ_i g_i A_i`` (name ``"scale"``, unit ``"1"``, ``α ≥ 0``).

    Its exact delays, if any, are not part of a :class:`Path`; see :func:`common_gain_margin`.
    """
    sl = scaled_loop(loop)
    A0, A1 = sl.A.const, sl.A.terms["scale"]
    return Path(
        "scale", "1", 1.0, loop.E, A0, A1, lambda k: A0 + k * A1, loop.n_dynamic, 0.0
    )


@with_single_blas_thread
def common_gain_margin(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    delay_search: float = DELAY_SEARCH,
) -> GainMargin:
    """The factor by which all gains together can grow and keep the loop stable.

    ``upper_ratio`` is the largest ``α`` such that the gains ``α g`` are stable for every
    ``α`` in ``[1, α)`` (``inf``: for all); ``lower_ratio`` how far they can shrink together.
    Delay-free: :func:`~teleop_design.analysis.crossings.stability_limits` along
    :func:`scale_path` (rank of ``Σ g_i A_i`` above one: the Kronecker method). With exact
    delays: the crossings of the delay system along ``α`` in ``[0, delay_search]``.

    Raises
    ------
    RequestError
        Every gain is zero (nothing to scale).
    """
    if _is_digital(system):
        common_gain_margin_sampled = _digital("common_gain_margin_sampled")

        return common_gain_margin_sampled(system, gains)
    return _common_gain_margin(as_loop(system, gains), delay_search, None)


def _common_gain_margin(loop: ClosedLoop, delay_search: float, stable: bool | None) -> GainMargin:
    """:func:`common_gain_margin` of a loop; ``stable`` as :func:`_gain_margin`."""
    if not any(loop.gains.values()):
        raise RequestError("every gain is zero: there is no common gain margin")
    if loop.has_delay:
        from .delay import delay_limits, resolvable_top

        _check_search(delay_search)
        top = resolvable_top(scaled_loop(loop), "scale", 1.0, float(delay_search))
        if top is not None:  # the exact-delay roots resolve only to a stated limit
            delay_search = top
        known = None if stable is None else (1.0, stable)
        lim = delay_limits(scaled_loop(loop), "scale", 0.0, float(delay_search), known=known)
        return _margin_from("scale", "1", 1.0, lim, delay_search)
    lim = stability_limits(scale_path(loop), 0.0, np.inf)
    return _margin_from("scale", "1", 1.0, lim, None)


# --------------------------------------------------------------------------- summary


@dataclass(frozen=True)
class Margins:
    """Stability margins of one design.

    Attributes
    ----------
    stable
        Whether the spectral abscissa is negative.
    spectral_abscissa
        rad/s (of the exact delay system with a delay channel).
    min_damping
        Smallest damping ratio of the complex poles (1); ``None`` without complex poles.
    gain_margins
        Per nonzero gain (keyed ``"master.Kp"``, ...).
    common
        The common gain margin (name ``"scale"``); ``None`` if every gain is zero.
    delay_margin
        Smallest destabilizing extra delay in both channels, s; ``None`` if no delay
        destabilizes, and for an :class:`Effector` (no channel; see ``delay_applicable``).
    delay_omega
        Crossing frequency at the delay margin, rad/s (or ``None``).
    delay_applicable
        ``False`` for an effector (no channel) and for a closed loop given as such.
    """

    stable: bool
    spectral_abscissa: float
    min_damping: float | None
    gain_margins: Mapping[str, GainMargin]
    common: GainMargin | None
    delay_margin: float | None
    delay_omega: float | None
    delay_applicable: bool

    @property
    def common_gain_margin(self) -> float | None:
        """``common.upper_ratio`` (``None`` if unstable or no gain is set)."""
        return None if self.common is None else self.common.upper_ratio

    def as_dict(self) -> dict[str, Any]:
        """The ``"margins"`` object of ``analyze --json``.

        ``None`` is JSON ``null``; an unbounded margin is ``inf`` here (JSON has no infinity:
        the caller chooses how to write it).
        """
        return {
            "spectral_abscissa": self.spectral_abscissa,
            "min_damping": self.min_damping,
            "gain_margins": {k: v.upper_ratio for k, v in self.gain_margins.items()},
            "common_gain_margin": self.common_gain_margin,
            "delay_margin": self.delay_margin,
        }


@with_single_blas_thread
def margins(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    delay_search: float = DELAY_SEARCH,
) -> Margins:
    """Every margin of ``docs/model.md``, section 3, for ``system`` at ``gains``.

    ``system`` and ``gains`` as :func:`~teleop_design.models.as_loop`. Gain margins are
    computed only for a stable loop (no stable interval contains unstable nominal gains).
    With exact delays they are searched up to ``delay_search`` times the nominal values,
    which takes seconds per gain. The delay margin needs a :class:`Teleoperator` (a closed
    loop does not know its delay-free channels): for a loop, as for an effector, it is
    ``None`` with ``delay_applicable`` false.

    Raises
    ------
    RequestError
        Not a system or a loop (``key="system"``), or an unknown gain.
    """
    check_mapping(gains, "gains")
    if _is_digital(system):
        margins_sampled = _digital("margins_sampled")

        return margins_sampled(system, gains, delay_search=delay_search)
    loop = as_loop(system, gains)
    delay_search = check_real(delay_search, "delay_search", 1.0, 1e3, open_low=True)
    g = dict(gains or {})
    poles, sa = _poles(loop)
    # delay-free: the decision of spectrum(), which refuses a pole within its error bound
    stable = bool(sa < 0) if loop.has_delay else spectrum(loop).stable
    if stable:
        # the nominal gains' stability is the certified one just computed: the margins'
        # searches take it for the interval around them instead of computing it again
        gm = _gain_margins(system, g, delay_search, True)
        common = (
            _common_gain_margin(loop, delay_search, True) if any(loop.gains.values()) else None
        )
    else:  # no stable interval contains the nominal gains
        gm = {
            n: GainMargin(n, gain_unit(system, n), float(v), None, None, None,
                          delay_search if loop.has_delay else None)
            for n, v in loop.gains.items() if v != 0
        }
        common = (
            GainMargin("scale", "1", 1.0, None, None, None,
                       delay_search if loop.has_delay else None)
            if any(loop.gains.values()) else None
        )
    if isinstance(system, Teleoperator):
        from .delay import delay_margin

        dm = delay_margin(system, g, directions="both")
        dmargin = None if dm.margin is None else float(dm.margin)
        domega = None if dm.omega is None else float(dm.omega)
        applicable = True
    else:
        dmargin, domega, applicable = None, None, False
    return Margins(stable, sa, _min_damping(poles), gm, common, dmargin, domega, applicable)
