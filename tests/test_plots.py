"""Plots take results and draw them where a reader can see them.

Locus legends and notes sit under the axes, never over a branch; crossing labels do not overlap
(measured with matplotlib's renderer extents); the impedance plot's phase is continuous through
the channel delay and its ideal lines are at 0° (h12) and 180° (h21).
"""

from __future__ import annotations

import numpy as np
import pytest

from teleop_design import Channel, Teleoperator
from teleop_design.analysis.phase import hybrid_delays
from teleop_design.analysis.twoport import hybrid_response
from teleop_design.paper.locus import figure_locus
from teleop_design.paper.report import load_figure_problems
from teleop_design.plots.bode import plot_impedance
from teleop_design.plots.locus import plot_locus


@pytest.fixture(scope="module")
def problems():
    return load_figure_problems()


def _boxes(ax):
    ax.figure.canvas.draw()
    renderer = ax.figure.canvas.get_renderer()
    labels = [t for t in ax.texts if t.get_text()[:1].isdigit()]
    return labels, [t.get_window_extent(renderer) for t in labels], renderer


@pytest.mark.parametrize("key", ["fig4b", "fig5a", "fig7a", "fig7b", "fig9a"])
def test_the_legend_is_outside_the_axes(problems, key) -> None:
    ax = plot_locus(figure_locus(problems[key]))
    ax.figure.canvas.draw()
    renderer = ax.figure.canvas.get_renderer()
    legend = ax.get_legend().get_window_extent(renderer)
    frame = ax.get_window_extent(renderer)
    assert legend.y1 <= frame.y0  # wholly below the plotting area: covers no branch
    # and below the axis label and tick labels (a new user saw "Re s (rad/s)" overprinted)
    assert legend.y1 <= ax.xaxis.get_tightbbox(renderer).y0
    # and inside the figure: nothing cut off
    page = ax.figure.bbox
    assert page.y0 <= legend.y0 and legend.x0 >= page.x0 and legend.x1 <= page.x1


def test_crossing_labels_do_not_overlap(problems) -> None:
    # Figure 9(A): crossings at 124.7 and 136.2 rad/s lie a label's height apart
    ax = plot_locus(figure_locus(problems["fig9a"]))
    labels, boxes, _ = _boxes(ax)
    assert [t.get_text() for t in labels] == ["1, 2", "3"]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), (labels[i].get_text(), labels[j].get_text())


def test_a_zoomed_window_keeps_labels_apart(problems) -> None:
    # the same crossings in a window tall enough to tell them apart: two labels, still apart
    ax = plot_locus(figure_locus(problems["fig9a"]), xlim=(-5.0, 5.0), ylim=(100.0, 160.0))
    labels, boxes, _ = _boxes(ax)
    assert [t.get_text() for t in labels] == ["1", "2"]
    assert not boxes[0].overlaps(boxes[1])


def test_impedance_phase_is_continuous_and_ideals_sit_at_the_ideal() -> None:
    T = 2e-3
    tel = Teleoperator(to_slave=Channel("delay", T), to_master=Channel("delay", T))
    r = hybrid_response(tel, {"master.Kp": 1e4, "slave.Kp": 1e4}, np.geomspace(1e-1, 5e5, 400))
    # the response records its channels' delays (read from the loop's tagged delayed terms)
    assert dict(r.delays) == hybrid_delays(tel) == {"Z": 0.0, "h11": 0.0, "h12": T,
                                                     "h21": T, "h22": 0.0}
    fig = plot_impedance(r)
    phase_axes = fig.axes[5:]
    for j, ideal in ((2, 0.0), (3, 180.0)):
        lines = phase_axes[j].get_lines()
        curve, dashed = lines[0], lines[1]
        assert np.allclose(dashed.get_ydata(), ideal)
        y = np.asarray(curve.get_ydata())
        assert abs(y[0] - ideal) < 1.0  # the curve starts on the ideal's turn
        # -omega*T at 5e5 rad/s is -57,296 deg; the rational rest adds a few hundred degrees
        assert -60000.0 < y[-1] < -57000.0
