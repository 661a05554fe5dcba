"""Root-locus plots in the paper's manner.

The paper's loci use markedly different scales on the real and imaginary axes, and crop the
far-left real poles and zeros (the electrical pole near −5000 rad/s) so that the lightly damped
modes can be seen; :func:`view_limits` chooses such a window from the locus itself. matplotlib
is imported inside the functions only, and figures are drawn on the Agg canvas without pyplot,
so nothing here touches global plotting state.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..analysis.locus import RootLocus
from ..errors import RequestError

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes

__all__ = ["plot_locus", "save_locus_plot", "view_limits"]

_FAR = 3.0
"""A real pole or zero further left than ``_FAR`` times the window's height is cropped."""
_SUFFIXES = (".png", ".pdf", ".svg")


def view_limits(locus: RootLocus) -> tuple[tuple[float, float], tuple[float, float]]:
    """A paper-like window ``((x_low, x_high), (y_low, y_high))`` in rad/s.

    The height covers the starting poles, the zeros and the crossing frequencies (those at
    values up to ten times the first crossing's) with a 15 % margin; real poles and zeros further left than three window heights are left out (the
    paper's footnote), and the width covers the rest with a 30 % margin on the left and a
    quarter of that width into the right half-plane.
    """
    keys = [np.asarray(locus.start)]
    if locus.zeros is not None:
        keys.append(np.asarray(locus.zeros))
    cs = [c for c in locus.limits.crossings if np.isfinite(c.omega)]
    if cs:
        # Crossings far along the path (beyond ten times the first one's value) would stretch
        # the window to frequencies the lightly damped modes never reach: leave them out.
        first = min(abs(c.gain) for c in cs)
        omegas = [c.omega for c in cs if abs(c.gain) <= 10.0 * max(first, 1e-300)]
        keys.append(1j * np.asarray(omegas, dtype=float))
    pts = np.concatenate(keys)
    pts = pts[np.isfinite(pts)]
    if pts.size == 0:
        return (-1.0, 1.0), (-1.0, 1.0)
    top = float(np.max(np.abs(pts.imag)))
    if top == 0.0:
        top = float(np.max(np.abs(pts.real)))
    if top == 0.0:
        top = 1.0
    ymax = 1.15 * top
    near = pts[~((np.abs(pts.imag) <= 1e-9 * np.abs(pts)) & (pts.real < -_FAR * ymax))]
    left = float(np.min(near.real)) if near.size else -0.1 * ymax
    left = min(left, 0.0)
    if left == 0.0:
        left = -0.05 * ymax
    xmin = 1.3 * left
    xmax = 0.25 * abs(xmin)
    right = float(np.max(near.real)) if near.size else 0.0
    if right > 0:
        xmax = max(xmax, 1.3 * right)
    return (xmin, xmax), (-ymax, ymax)


def plot_locus(
    locus: RootLocus,
    ax: Axes | None = None,
    *,
    xlim: tuple[float, float] | None = None,
    ylim: tuple[float, float] | None = None,
    title: str | None = None,
    arrows: bool = True,
    mark_crossings: bool = True,
    note_cropped: bool = True,
    color: str = "C0",
) -> Axes:
    """Draw a root locus: branches as lines, starting poles ``x``, zeros ``o``, crossings.

    Parameters
    ----------
    locus
        The locus (:func:`teleop_design.analysis.locus.root_locus`).
    ax
        Axes to draw on; a new figure (Agg canvas, no pyplot) is made when ``None``.
    xlim, ylim
        Window in rad/s; :func:`view_limits` chooses one where not given.
    title
        Axes title.
    arrows
        Draw an arrow on each branch in the direction of increasing value.
    mark_crossings
        Mark the imaginary-axis crossings with their value and frequency.
    note_cropped
        List the starting poles and zeros outside the window in a corner note.
    color
        Colour of the branches.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.
    """
    if ax is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7.0, 6.4), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    auto_x, auto_y = view_limits(locus)
    xlim = auto_x if xlim is None else xlim
    ylim = auto_y if ylim is None else ylim

    ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
    ax.axvline(0.0, color="0.3", lw=0.8, zorder=0)
    poles = np.asarray(locus.poles)
    for j in range(poles.shape[1]):
        br = poles[:, j]
        ax.plot(br.real, br.imag, color=color, lw=1.1)
        if arrows:
            _arrow(ax, br, xlim, ylim, color)
    start = np.asarray(locus.start)
    ax.plot(start.real, start.imag, "x", color="k", ms=8, mew=1.6, label="start poles", ls="none")
    if locus.zeros is not None and locus.zeros.size:
        z = np.asarray(locus.zeros)
        ax.plot(z.real, z.imag, "o", mfc="none", mec="k", ms=7, mew=1.3, label="zeros", ls="none")
    notes: list[tuple[str, str]] = []
    if mark_crossings:
        notes += [(line, "C3") for line in _mark_crossings(ax, locus, ylim)]
    if note_cropped:
        notes += [(line, "0.3") for line in _cropped(start, locus.zeros, xlim, ylim)]
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("Re s (rad/s)")
    ax.set_ylabel("Im s (rad/s)")
    ax.grid(True, lw=0.3, alpha=0.5)
    _legend_below(ax, notes)
    if title is not None:
        import textwrap

        ax.set_title(textwrap.fill(title, 80), fontsize=9)
    return ax


def save_locus_plot(locus: RootLocus, path: str | Path, **kwargs: Any) -> Path:
    """Draw ``locus`` (see :func:`plot_locus` for ``kwargs``) and save it to ``path``.

    The file type follows the suffix: ``.png``, ``.pdf`` or ``.svg``.

    Raises
    ------
    RequestError
        An unsupported suffix.
    """
    p = Path(path)
    if p.suffix.lower() not in _SUFFIXES:
        raise RequestError(
            f"plot file {str(p)!r} must end in one of {', '.join(_SUFFIXES)}"
        )
    ax = plot_locus(locus, **kwargs)
    ax.figure.savefig(p, dpi=120)
    return p


def _legend_below(ax: Axes, notes: list[tuple[str, str]]) -> None:
    """The legend, then the crossings and the cropped poles and zeros, in one box under the
    axes, where it covers no branch (each note a handle-less entry in its colour)."""
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    blank = Line2D([], [], ls="none", marker="none")
    size = 7.5
    leg = ax.legend(
        [*handles, *([blank] * len(notes))], [*labels, *(t for t, _ in notes)],
        loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=ax.transAxes,
        borderaxespad=_below_axis_label(ax) / size, fontsize=size, ncol=1, frameon=False,
        handlelength=1.5,
    )
    for text, (_, colour) in zip(leg.get_texts()[len(labels):], notes):
        text.set_color(colour)


def _below_axis_label(ax: Axes) -> float:
    """How far below the axes (points) the x-axis's ticks, tick labels and label reach, plus a
    gap: where a box under the axes starts without covering them."""
    import matplotlib as mpl
    from matplotlib.font_manager import FontProperties

    rc = mpl.rcParams
    tick = FontProperties(size=rc["xtick.labelsize"]).get_size_in_points()
    label = ax.xaxis.label.get_size()
    return (max(rc["xtick.major.size"], 0.0) + rc["xtick.major.pad"] + 1.3 * tick
            + rc["axes.labelpad"] + 1.3 * label + 4.0)


_LABEL_GAP = 0.05
"""Crossing labels closer than this fraction of the window height share one label."""


def _mark_crossings(ax: Axes, locus: RootLocus, ylim: tuple[float, float]) -> list[str]:
    """Markers at the crossings, numbered (close ones share a label); returns the list of
    crossings, one line each."""
    lines = []
    first = True
    shown: list[tuple[float, int]] = []
    for k, c in enumerate(locus.limits.crossings, start=1):
        where = "∞" if not np.isfinite(c.omega) else f"{c.omega:.4g} rad/s"
        lines.append(f"{k}: {locus.vary} = {c.gain:.6g} {locus.unit}, ω = {where} ({c.direction})")
        if not np.isfinite(c.omega):
            continue
        mk = "D" if c.direction == "unstable" else "s"
        ax.plot([0.0, 0.0], [c.omega, -c.omega], mk, color="C3", ms=6, ls="none",
                label="crossing (◆ to unstable, ■ to stable)" if first else None)
        first = False
        if ylim[0] <= c.omega <= ylim[1]:
            shown.append((float(c.omega), k))
    for omega, ks in _label_groups(shown, _LABEL_GAP * (ylim[1] - ylim[0])):
        ax.annotate(", ".join(map(str, ks)), (0.0, omega), xytext=(5, 3),
                    textcoords="offset points", fontsize=8, color="C3")
    return lines


def _label_groups(shown: list[tuple[float, int]], gap: float) -> list[tuple[float, list[int]]]:
    """``(ω, number)`` pairs grouped where consecutive ω (sorted) lie closer than ``gap``: each
    group labelled once, at its highest ω."""
    groups: list[tuple[float, list[int]]] = []
    last = -np.inf
    for omega, k in sorted(shown):
        if groups and omega - last < gap:
            groups[-1] = (omega, sorted([*groups[-1][1], k]))
        else:
            groups.append((omega, [k]))
        last = omega
    return groups


def _inside(s: complex, xlim: tuple[float, float], ylim: tuple[float, float]) -> bool:
    return xlim[0] <= s.real <= xlim[1] and ylim[0] <= s.imag <= ylim[1]


def _arrow(ax: Axes, br: NDArray[np.complex128], xlim: tuple[float, float],
           ylim: tuple[float, float], color: str) -> None:
    """One arrow at the middle (by arc length, in window units) of the visible part."""
    inside = np.array([_inside(s, xlim, ylim) for s in br])
    idx = np.flatnonzero(inside)
    if idx.size < 3:
        return
    w, h = xlim[1] - xlim[0], ylim[1] - ylim[0]
    seg = br[idx]
    d = np.hypot(np.diff(seg.real) / w, np.diff(seg.imag) / h)
    if d.sum() < 0.03:
        return  # a pole that hardly moves: no arrow
    cum = np.concatenate([[0.0], np.cumsum(d)])
    k = int(np.searchsorted(cum, 0.5 * cum[-1]))
    k = min(max(k, 1), seg.size - 1)
    a, b = seg[k - 1], seg[k]
    if a == b:
        return
    ax.annotate(
        "", xy=(b.real, b.imag), xytext=(a.real, a.imag),
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.0, "mutation_scale": 12},
    )


def _cropped(start: NDArray[np.complex128], zeros: NDArray[np.complex128] | None,
             xlim: tuple[float, float], ylim: tuple[float, float]) -> list[str]:
    """One line each for the starting poles and the zeros outside the window."""
    lines = []
    for label, pts in (("poles", start), ("zeros", zeros)):
        if pts is None:
            continue
        out = [s for s in np.asarray(pts) if not _inside(s, xlim, ylim)]
        if out:
            vals = ", ".join(_fmt(s) for s in sorted(out, key=lambda s: (s.real, s.imag))[:4])
            more = f" (+{len(out) - 4})" if len(out) > 4 else ""
            lines.append(f"not shown: {label} {vals}{more} rad/s")
    return lines


def _fmt(s: complex) -> str:
    if abs(s.imag) <= 1e-9 * max(abs(s), 1.0):
        return f"{s.real:.4g}"
    sign = "+" if s.imag >= 0 else "−"
    return f"{s.real:.4g}{sign}{abs(s.imag):.4g}j"
