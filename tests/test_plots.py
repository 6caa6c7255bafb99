"""The report's figure helpers (cosim.paper.plots): nothing a reader looks for is hidden."""
from __future__ import annotations

import numpy as np

from cosim.paper import plots


def test_equal_pole_traces_share_one_line_and_name_it():
    fig, axes = plots.new_figure(1)
    ax = axes[0, 0]
    t = np.linspace(0.0, 1.0, 101)
    a, b = np.sin(t), np.cos(t)
    plots.pole_traces(ax, t, [a, b, b + 1e-12, a], ["pole 1", "pole 2", "pole 3", "pole 4"])
    assert [line.get_label() for line in ax.get_lines()] == ["pole 1 = pole 4", "pole 2 = pole 3"]
    fig, axes = plots.new_figure(1)
    plots.pole_traces(axes[0, 0], t, [a, b, a + 1e-3, b], ["e1", "e2", "e3", "e4"])
    assert [line.get_label() for line in axes[0, 0].get_lines()] == ["e1", "e2 = e4", "e3"]


def test_event_names_stand_above_the_top_panel_only():
    fig, axes = plots.new_figure(2)
    plots.column(axes[:, 0], ("gap [mm]", "current [A]"), [0.5], ["load on"])
    top, bottom = axes[0, 0], axes[1, 0]
    assert [x.get_text() for x in top.texts] == ["load on"] and not bottom.texts
    assert top.texts[0].get_position()[1] > 1.0          # above the frame, in axes fraction
