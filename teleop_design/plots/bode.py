"""Bode plots of the free-space impedance and of Hannaford's hybrid parameters.

One figure, five columns (``Z = F_h/x_h``, ``h11``, ``h12``, ``h21``, ``h22``), magnitude above
and phase below, each hybrid parameter beside its ideal value (``[[0, 1], [−1, 0]]``; a zero
ideal has no place on a log axis and is stated in the panel). The phase is continuous with
the channels' exact delays taken out before unwrapping
(:func:`~teleop_design.analysis.phase.delay_phase`), and an ideal's phase is drawn where it is
(h12 at 0°, h21 at 180°), the curve starting on the same turn. matplotlib is imported inside the
functions only and the figure is built without pyplot, so nothing here touches global plotting
state; nothing is written to disk (the caller calls ``fig.savefig``). Nothing here computes a
response: :func:`~teleop_design.analysis.twoport.hybrid_response` does.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from ..analysis.phase import delay_phase
from ..analysis.twoport import HybridResponse

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure

__all__ = ["plot_impedance"]

_PANELS = (
    ("Z", "Z = F_h / x_h", "N/m", None),
    ("h11", "h11 = F_h / v_h (input impedance)", "N·s/m", 0.0),
    ("h12", "h12 (force reflection)", "1", 1.0),
    ("h21", "h21 (motion tracking)", "1", -1.0),
    ("h22", "h22 (output admittance)", "m/(N·s)", 0.0),
)


def plot_impedance(response: HybridResponse, fig: Figure | None = None, *,
                   delays: Mapping[str, float] | None = None,
                   nyquist: float | None = None) -> Figure:
    """Draw the Bode plots of ``response`` on ``fig`` (a new figure if ``None``).

    Parameters
    ----------
    response
        From :func:`teleop_design.analysis.twoport.hybrid_response`.
    fig
        A matplotlib figure to draw on; its existing axes are cleared.
    delays
        The exact delay (s) in each panel (``"Z"``, ``"h11"``, ``"h12"``, ``"h21"``,
        ``"h22"``); default ``response.delays``, which
        :func:`~teleop_design.analysis.twoport.hybrid_response` records from the loop
        (:func:`teleop_design.analysis.phase.hybrid_delays`). Without them the phase of a
        delayed channel aliases where the samples are further apart than ``π/T``.
    nyquist
        A digital controller's Nyquist frequency ``π / Ts`` (rad/s), drawn as a vertical line
        in every panel (the response above it is the fundamental only; the sampled law sees
        it aliased); ``None`` for a continuous controller.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    if fig is None:
        fig = Figure(figsize=(17.0, 6.5), layout="constrained")
    else:
        fig.clear()
    axes = fig.subplots(2, len(_PANELS), sharex=True)
    w = response.omega
    for j, (attr, title, unit, ideal) in enumerate(_PANELS):
        h = np.asarray(getattr(response, attr))
        mag, ph = axes[0, j], axes[1, j]
        mag.loglog(w, np.abs(h), label="model")
        target = None if not ideal else (0.0 if ideal > 0 else 180.0)
        delay = float((response.delays if delays is None else delays).get(attr, 0.0))
        phase = np.degrees(delay_phase(w, h, delay,
                                       reference=None if target is None else np.radians(target)))
        ph.semilogx(w, phase)
        if ideal is None:
            mag.text(0.03, 0.04, "ideal: 0 (free motion)", transform=mag.transAxes, fontsize=8)
        elif ideal == 0:
            mag.text(0.03, 0.04, "ideal: 0", transform=mag.transAxes, fontsize=8)
        else:
            mag.axhline(abs(ideal), color="k", ls="--", lw=0.8, label=f"ideal {ideal:+g}")
            ph.axhline(target, color="k", ls="--", lw=0.8, label=f"ideal {target:g}°")
            mag.legend(fontsize=8, loc="best")
        mag.set_title(title, fontsize=9)
        mag.set_ylabel(f"|{attr}| ({unit})")
        ph.set_ylabel("phase (deg)")
        ph.set_xlabel("ω (rad/s)")
        mag.grid(True, which="both", lw=0.3)
        ph.grid(True, which="both", lw=0.3)
        if nyquist is not None:
            # the response ends at the Nyquist frequency: leave room right of it for the line
            for ax in (mag, ph):
                ax.axvline(nyquist, color="C3", ls=":", lw=1.2,
                           label=f"Nyquist π/Ts = {nyquist:.4g} rad/s"
                           if (ax is mag and j == 0) else None)
                ax.set_xlim(right=max(float(w[-1]), nyquist) * 2.0)
            if j == 0:
                mag.legend(fontsize=8, loc="best")
    return fig
