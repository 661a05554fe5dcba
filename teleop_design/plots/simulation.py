"""The verification simulations: the operator slewing the master, the slave striking a wall.

Positions are drawn in millimetres, forces in newtons, time in seconds. Long runs are thinned
to at most 20000 samples per curve for drawing (the results keep every sample). matplotlib is
imported inside the functions only and the figures are built without pyplot; nothing is
written to disk (the caller calls ``fig.savefig``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure

    from ..synthesis.trials import SlewResult, WallResult

__all__ = ["plot_slew", "plot_wall"]

_MAX_SAMPLES = 20000


def _thin(n: int) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / _MAX_SAMPLES))))


def _new(fig: Figure | None, rows: int) -> Figure:
    from matplotlib.figure import Figure

    if fig is None:
        return Figure(figsize=(8.0, 2.6 * rows + 0.6), layout="constrained")
    fig.clear()
    return fig


def plot_slew(result: SlewResult, fig: Figure | None = None) -> Figure:
    """Positions, operator force and tracking error of the free-space slew.

    The force panel sets beside the simulated ``F_h`` the two-term prediction
    ``k_fs x_h + b_fs v_h`` of the impedance series; the two coincide at constant speed.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _new(fig, 3)
    sim = result.simulation
    k = _thin(sim.t.size)
    t = sim.t[k]
    xh, vh, xe = sim.output("x_h")[k], sim.output("v_h")[k], sim.output("x_e")[k]
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    ax1.plot(t, 1e3 * result.reference[k], "k--", lw=0.9, label="hand reference")
    ax1.plot(t, 1e3 * xh, label="handle x_h (master)")
    ax1.plot(t, 1e3 * xe, label="slave x_e")
    ax1.set_ylabel("position (mm)")
    ax1.legend(fontsize=8, loc="best")
    s = result.settings
    ax1.set_title(
        f"slew at {s.speed:g} m/s, hand {s.hand_stiffness:g} N/m, {s.hand_damping:g} N·s/m: "
        f"peak force {result.peak_force:.3g} N\ndrag {result.drag_measured:.4g} N·s/m "
        f"measured at cruise, {result.drag_predicted:.4g} N·s/m from the impedance series",
        fontsize=9)
    ax2.plot(t, sim.input("F_h")[k], label="operator force F_h")
    ax2.plot(t, result.free_stiffness * xh + result.drag_predicted * vh, "k--", lw=0.8,
             label="k_fs x_h + b_fs v_h (impedance series)")
    ax2.set_ylabel("force (N)")
    ax2.legend(fontsize=8, loc="best")
    ax3.plot(t, 1e3 * (xh - xe), color="C2")
    ax3.set_ylabel("x_h − x_e (mm)")
    ax3.set_xlabel("time (s)")
    for ax in (ax1, ax2, ax3):
        ax.grid(True, lw=0.3, alpha=0.6)
    return fig


def plot_wall(result: WallResult, fig: Figure | None = None) -> Figure:
    """Positions and forces of the wall strike: handle, slave, wall; operator and wall forces.

    The force panel also draws the predicted wall force ``ratio · F_h`` offset to match the
    first steady level, so the second level shows the static force reflection ratio.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _new(fig, 2)
    sim = result.simulation
    k = _thin(sim.t.size)
    t = sim.t[k]
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, 1e3 * sim.output("x_h")[k], label="handle x_h (master)")
    ax1.plot(t, 1e3 * sim.output("x_e")[k], label="slave x_e")
    ax1.axhline(1e3 * result.wall_position, color="k", lw=1.2, label="wall")
    ax1.set_ylabel("position (mm)")
    ax1.legend(fontsize=8, loc="best")
    s = result.settings
    ax1.set_title(
        f"wall {s.stiffness:.3g} N/m, {s.damping:g} N·s/m at {1e3 * result.wall_position:g} mm: "
        f"peak {result.peak_force:.3g} N, {result.bounces} bounce(s)\nforce reflection "
        f"{result.incremental_ratio:.4g} measured (ΔF_wall/ΔF_h), {result.predicted_ratio:.4g} "
        f"static", fontsize=9)
    fh = sim.input("F_h")
    ax2.plot(t, fh[k], label="operator force F_h")
    ax2.plot(t, result.wall_force[k], label="force on the wall")
    f1 = s.forces[0]
    w1 = result.steady_wall_force[0]
    pred = w1 + result.predicted_ratio * (fh - f1)
    after = sim.t >= (result.contact_time or 0.0)
    ax2.plot(sim.t[after][k], pred[after][k], "k--", lw=0.8,
             label="first level + static ratio × ΔF_h")
    ax2.set_ylabel("force (N)")
    ax2.set_xlabel("time (s)")
    ax2.legend(fontsize=8, loc="best")
    for ax in (ax1, ax2):
        ax.grid(True, lw=0.3, alpha=0.6)
    return fig
