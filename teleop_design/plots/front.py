"""The Pareto front: stiffness against slew drag, with the recommended design marked.

The second objective (slew drag, N·s/m, by default) runs along the horizontal axis and the
first (intersystem stiffness, N/m) up the vertical one, so the ideal corner is the top left.
matplotlib is imported inside the function only and the figure is built without pyplot;
nothing is written to disk (the caller calls ``fig.savefig``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure

    from ..synthesis.recommend import Recommendation
    from ..synthesis.result import Front

__all__ = ["plot_front"]

_LABELS = {
    "intersystem_stiffness": "intersystem stiffness k_is",
    "drag": "slew drag b_fs",
    "sample_rate": "sample rate 1/Ts",
    "mass": "apparent mass m_fs",
    "force_bandwidth": "force-reflection bandwidth",
}


def plot_front(
    front: Front,
    recommendation: Recommendation | None = None,
    *,
    fig: Figure | None = None,
    title: str | None = None,
) -> Figure:
    """Draw ``front`` (points joined in order, active constraints in the legend).

    Parameters
    ----------
    front
        The Pareto front.
    recommendation
        Marked with a star; its ``max_drag`` (if any) as a vertical dashed line.
    fig
        A matplotlib figure to draw on; its existing axes are cleared.
    title
        Axes title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    from ..synthesis.spec import OBJECTIVE_UNITS

    if fig is None:
        fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    else:
        fig.clear()
    ax = fig.add_subplot()
    y_name, x_name = front.objectives
    if front.points:
        x = np.array([p.objectives[x_name] for p in front.points], float)
        y = np.array([p.objectives[y_name] for p in front.points], float)
        ax.plot(x, y, "-", color="C0", lw=1.0, zorder=1)
        active = np.array([bool(p.active) for p in front.points])
        ax.plot(x[~active], y[~active], "o", color="C0", ms=5, label="front point", ls="none")
        if np.any(active):
            names = sorted({n for p in front.points for n in p.active})
            ax.plot(x[active], y[active], "o", mfc="none", mec="C3", ms=7, mew=1.4, ls="none",
                    label=f"constraint active ({', '.join(names)})")
    else:
        ax.text(0.5, 0.5, f"no feasible design ({front.status.value})", ha="center",
                va="center", transform=ax.transAxes)
    if recommendation is not None and recommendation.point is not None:
        p = recommendation.point
        ax.plot([p.objectives[x_name]], [p.objectives[y_name]], "*", color="C1", ms=16,
                mec="k", mew=0.8, ls="none", label=f"recommended ({recommendation.status.value})")
    if recommendation is not None and recommendation.max_drag is not None and x_name == "drag":
        ax.axvline(recommendation.max_drag, color="0.3", ls="--", lw=0.9,
                   label=f"max drag {recommendation.max_drag:g} N·s/m")
    ax.set_xlabel(f"{_LABELS.get(x_name, x_name)} ({OBJECTIVE_UNITS.get(x_name, '')})")
    ax.set_ylabel(f"{_LABELS.get(y_name, y_name)} ({OBJECTIVE_UNITS.get(y_name, '')})")
    ax.grid(True, lw=0.3, alpha=0.6)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best")
    note = (f"method {front.method}: {len(front.points)} points, "
            f"{front.evaluations} model evaluations, {front.seconds:.3g} s")
    ax.set_title(note if title is None else f"{title}\n{note}", fontsize=9)
    return fig
