"""Continuous phase of a frequency response that carries an exact delay.

A delay's phase ``−ωT`` cannot be unwrapped from samples spaced wider than ``π/T``: between two
such samples the phase turns by more than half a turn, and :func:`numpy.unwrap` takes the
shorter way round. A response ``h(jω) = e^{−jωT} R(jω)`` with ``R`` rational is unwrapped
instead as the exact delay phase plus the unwrapped phase of the remainder ``R``, which is
smooth wherever the samples resolve the poles and zeros.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import RequestError

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ..models.closed_loop import ClosedLoop
    from ..models.system import Teleoperator

__all__ = ["delay_phase", "hybrid_delays"]


def delay_phase(
    omega: ArrayLike, h: ArrayLike, delay: float = 0.0, *, reference: float | None = None
) -> NDArray[np.float64]:
    """The continuous phase (rad) of ``h`` sampled at ``omega``, with the delay ``delay`` exact.

    ``−ω·delay + unwrap(angle(h·e^{jω·delay}))``: exact for ``h = e^{−jω·delay} R(jω)`` with
    ``R`` rational, whatever the spacing of ``omega``, as long as it resolves ``R``.

    Parameters
    ----------
    omega
        Frequencies, rad/s, increasing.
    h
        The response at ``jω``, one value per frequency.
    delay
        The pure delay (s) contained in ``h`` as a factor ``e^{−jω·delay}``.
    reference
        A phase (rad) the curve should start near: the result is shifted by whole turns so that
        its first value lies within half a turn of ``reference`` (e.g. ``π`` for a response
        whose ideal is −1). ``None``: the first value is the principal angle, in (−π, π].

    Raises
    ------
    RequestError
        ``omega`` and ``h`` differ in shape or are not 1-D, ``omega`` is not finite and
        increasing, or ``delay`` is negative or not finite.
    """
    w = np.asarray(omega, dtype=float)
    hh = np.asarray(h, dtype=complex)
    if w.ndim != 1 or hh.shape != w.shape:
        raise RequestError(f"omega and h must be 1-D of one length, got shapes {w.shape} and "
                           f"{hh.shape}", key="h")
    if not np.all(np.isfinite(w)) or np.any(np.diff(w) <= 0):
        raise RequestError("omega must be finite and increasing (rad/s)", key="omega")
    if not (math.isfinite(delay) and delay >= 0):
        raise RequestError(f"delay must be a non-negative number of seconds, got {delay!r}",
                           key="delay")
    rest = np.unwrap(np.angle(hh * np.exp(1j * w * delay)))
    if reference is not None and rest.size:
        rest = rest - 2 * np.pi * np.round((rest[0] - w[0] * delay - reference) / (2 * np.pi))
    return -w * delay + rest


def hybrid_delays(system: Teleoperator | ClosedLoop) -> dict[str, float]:
    """The exact delay (s) to take out of each hybrid parameter of ``system`` before unwrapping.

    ``system`` is a teleoperator, or its closed loop (whose delayed terms name their
    channels); a channel without an exact delay (none, lag, Padé) contributes 0.

    With the master clamped the force reflection ``h12`` reaches the operator through the
    channel to the master, and with the slave free the motion tracking ``h21`` reaches the
    slave through the channel to the slave: ``h12 = e^{−sT_m} R12`` and ``h21 = e^{−sT_s} R21``,
    where ``R`` is rational but for round trips ``e^{−s(T_s+T_m)}`` through the other side's
    drive, whose phase stays within a quarter turn of a rational one while the round trip's
    loop gain is below one. ``Z``, ``h11`` (a round trip added to a direct term) and ``h22``
    (the slave alone) have no delay to take out: 0. Keys as the attributes of
    :class:`~teleop_design.analysis.twoport.HybridResponse`.
    """
    from ..models.closed_loop import ClosedLoop

    if isinstance(system, ClosedLoop):
        tau = {ch: float(term.tau) for term in system.delayed for ch in term.channels}
        to_master, to_slave = tau.get("to_master", 0.0), tau.get("to_slave", 0.0)
    else:
        to_master, to_slave = float(system.to_master.delay), float(system.to_slave.delay)
    return {"Z": 0.0, "h11": 0.0, "h12": to_master, "h21": to_slave, "h22": 0.0}
