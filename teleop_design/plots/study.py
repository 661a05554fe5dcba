"""A design study's map: the achievable intersystem stiffness against the delay, one line per
combination of the other conditions (per payload).

The stiffest design under the study's drag limit is drawn (the knee where the study sets
none); a condition without a design is left out of its line. matplotlib is imported inside
the function only and the figure is built without pyplot; nothing is written to disk.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.figure import Figure

    from ..synthesis.study import StudyResult

__all__ = ["plot_study"]


def plot_study(result: StudyResult, *, x: str | None = None, fig: Figure | None = None,
               title: str | None = None) -> Figure:
    """Draw ``k_is`` of each condition's design against one axis of the study.

    Parameters
    ----------
    result
        The study's map (:func:`~teleop_design.synthesis.study.study`).
    x
        The axis along the horizontal (default ``"delay"`` where the study varies it, else
        its first numeric axis; a study of scenario sets only draws them in order).
    fig
        A matplotlib figure to draw on; its existing axes are cleared.
    title
        Axes title (default: the study's title).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    spec = result.spec
    names = [n for n, _ in spec.axes]
    if x is None:
        numeric = [n for n in names if n != "scenarios"]
        x = "delay" if "delay" in names else (numeric[0] if numeric else names[0])
    design = "stiffest" if spec.max_drag is not None else "knee"
    if fig is None:
        fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    else:
        fig.clear()
    ax = fig.add_subplot()
    lines: dict[tuple, list[tuple[object, float]]] = {}
    for r in result.records:
        cond = r["condition"]
        label = tuple((n, cond[n]) for n in names if n != x)
        k = (r.get(design) or {}).get("intersystem_stiffness")
        if k is not None:
            lines.setdefault(label, []).append((cond[x], float(k)))
    order = {v: i for i, v in enumerate(dict(spec.axes)[x])}
    scale = 1e3 if x == "delay" else 1.0
    for i, (label, pts) in enumerate(lines.items()):
        pts.sort(key=lambda p: order[p[0]])
        if x == "Ts":  # a sample period reads as the rate it gives
            xs = [1e-3 / p[0] for p in pts]
        else:
            xs = [(p[0] * scale if x != "scenarios" else order[p[0]]) for p in pts]
        text = ", ".join(f"{n} = {v:g} {_unit(n)}".rstrip() if isinstance(v, float)
                         else f"{n} = {v}" for n, v in label) or "k_is"
        ax.plot(xs, [p[1] for p in pts], "o-", color=f"C{i % 10}", label=text)
    if x == "scenarios":
        vals = dict(spec.axes)[x]
        ax.set_xticks(range(len(vals)), [str(v) for v in vals])
    unit = {"delay": "ms", "Ts": "kHz"}.get(x, "")
    label = {"delay": "channel delay T", "Ts": "sample rate 1/Ts"}.get(x, x)
    ax.set_xlabel(label + (f" ({unit})" if unit else ""))
    if x == "Ts":
        from matplotlib.ticker import ScalarFormatter

        ax.set_xscale("log")
        for axis in (ax.xaxis,):  # plain numbers of kHz, not powers of ten
            axis.set_major_formatter(ScalarFormatter())
            axis.set_minor_formatter(ScalarFormatter())
    limit = f" with slew drag ≤ {spec.max_drag:g} N·s/m" if spec.max_drag is not None else \
        " (the knee)"
    ax.set_ylabel(f"achievable k_is (N/m){limit}")
    ax.grid(True, alpha=0.3)
    if lines:
        ax.legend(fontsize="small")
    else:
        ax.text(0.5, 0.5, "no condition has a design", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_title(title if title is not None else spec.title)
    return fig


def _unit(name: str) -> str:
    from ..params import PARAM_INFO

    if name in ("delay", "Ts"):
        return "s"
    info = PARAM_INFO.get(name.rpartition(".")[2])
    return info[0] if info else ""
