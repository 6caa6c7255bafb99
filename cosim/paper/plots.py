"""Figure helpers for the experiments: headless matplotlib, laid out like the paper's figures.

Figures are made with ``matplotlib.figure.Figure`` directly (no pyplot, no
GUI backend, no global state), so they render headless with the Agg canvas
whatever backend the host has configured. Time axes are in s; the helpers
take SI data and a display scale (e.g. 1e3 for mm).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

class _Undrawn:
    """Stands for a figure or its axes when the run's hooks want no figures
    (``cosim.paper.experiment.run_hooks(figures=False)``): every attribute, call and
    index gives itself back, so an experiment's plotting code runs without drawing."""

    def __getattr__(self, name):
        if name.startswith("__"):       # numpy's and copy's protocol probes: not a drawing call
            raise AttributeError(name)
        return self

    def __call__(self, *args, **kwargs):
        return self

    def __getitem__(self, key):
        return self


UNDRAWN = _Undrawn()


def _drawing() -> bool:
    from .experiment import current_hooks
    return current_hooks().figures


#: Colours of poles 1..4 and of the compared runs, the same in every figure.
POLE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
RUN_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple")


def new_figure(rows: int, cols: int = 1, title: str = "", width: float = 7.0,
               row_height: float = 1.9, sharex: bool = True):
    """A figure of ``rows`` x ``cols`` panels sharing their time axis.

    Parameters
    ----------
    rows, cols : int
        Panel grid.
    title : str
        Figure title (the paper's figure number and caption).
    width, row_height : float
        Size in inches.
    sharex : bool
        Panels of a column share the x axis.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : numpy.ndarray of Axes, shape (rows, cols)

    Where the run's hooks want no figures, ``UNDRAWN`` and an array of it.
    """
    if not _drawing():
        axes = np.empty((rows, cols), dtype=object)
        axes.fill(UNDRAWN)
        return UNDRAWN, axes
    fig = Figure(figsize=(width, 0.6 + row_height * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex="col" if sharex else False, squeeze=False)
    if title:
        fig.suptitle(title, fontsize=10)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    return fig, axes


def mosaic_figure(mosaic, size, title: str = "", **kw):
    """A figure of named panels (``Figure.subplot_mosaic``), for layouts beyond a grid.

    Parameters
    ----------
    mosaic : list of list of str
        Panel names by position, as ``subplot_mosaic`` takes them.
    size : (float, float)
        Width and height in inches.
    title : str
        Figure title.
    **kw
        Passed on to ``subplot_mosaic`` (width_ratios, ...).

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : dict of name -> Axes

    Where the run's hooks want no figures, ``UNDRAWN`` for both.
    """
    if not _drawing():
        return UNDRAWN, UNDRAWN
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplot_mosaic(mosaic, **kw)
    if title:
        fig.suptitle(title, fontsize=10)
    for ax in axes.values():
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    return fig, axes


def trace(ax, t, y, label=None, scale: float = 1.0, **kw):
    """Plot ``y * scale`` against time ``t`` [s] on ``ax``."""
    ax.plot(t, np.asarray(y) * scale, label=label, lw=kw.pop("lw", 1.2), **kw)


def pole_traces(ax, t, ys, names, scale: float = 1.0, colours=POLE_COLOURS, rel: float = 1e-6, **kw):
    """Plot one trace per pole; poles whose traces are equal share one line and one label.

    Traces that coincide (within ``rel`` of the largest trace's range, e.g. the four voltages of a
    level magnet) would hide each other under the last one drawn: they are drawn once, named
    "e1 = e2 = e3 = e4", in the first one's colour.
    """
    ys = [np.asarray(y, dtype=float) for y in ys]
    span = max(float(np.ptp(y)) for y in ys) or 1.0
    groups = []
    for k, y in enumerate(ys):
        for grp in groups:
            if np.max(np.abs(ys[grp[0]] - y)) <= rel * span:
                grp.append(k)
                break
        else:
            groups.append([k])
    for grp in groups:
        trace(ax, t, ys[grp[0]], " = ".join(names[k] for k in grp), scale, color=colours[grp[0]], **kw)


def label(ax, ylabel: str, panel: str | None = None, legend: bool = True):
    """Y label, a panel letter such as "(a)" in the top left corner, and a legend if any."""
    ax.set_ylabel(ylabel, fontsize=8)
    if panel:
        ax.text(0.01, 0.97, panel, transform=ax.transAxes, va="top", ha="left", fontsize=9,
                fontweight="bold")
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")


def events(ax, times, text=None):
    """Dashed vertical lines at the times [s] of events (a load put on, a step ...), each named
    by ``text`` just above the panel's frame, where no curve runs."""
    for k, t in enumerate(times):
        if t is None:
            continue
        ax.axvline(t, color="0.5", ls="--", lw=0.8)
        if text and k < len(text) and text[k]:
            ax.text(t, 1.01, text[k], transform=ax.get_xaxis_transform(), fontsize=7,
                    color="0.35", va="bottom", ha="center")


def column(axes, ylabels, times=(), text=None, panel: str | None = None):
    """Finish a column of panels, top to bottom: on each, the event lines at ``times`` [s]
    (``events``; named by ``text`` above the top one only) and its y label from ``ylabels``;
    the panel letter on the top one (``label``)."""
    for k, (ax, ylabel) in enumerate(zip(axes, ylabels)):
        events(ax, times, text if k == 0 else None)
        label(ax, ylabel, panel if k == 0 else None)


def finish(axes, xlabel: str = "time [s]"):
    """Label the bottom row's x axes."""
    for ax in np.atleast_2d(axes)[-1]:
        ax.set_xlabel(xlabel, fontsize=8)


def save(fig, path) -> Path:
    """Write ``fig`` as PNG to ``path`` (folders created) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def pole_layout(ax, d: float, load_xy=None, load_text: str = "", side: float | None = None):
    """Plan view of the four poles at d (s_a, s_b) and a payload position, for Fig. 21 (a).

    Parameters
    ----------
    ax : Axes
    d : float
        Distance of the poles from the tilt axes [m].
    load_xy : (float, float) or None
        Payload position [m].
    load_text : str
        Label of the payload.
    side : float or None
        Side of a (square) pole face [m]; default 0.5 d.
    """
    from maglev.geometry import S_A, S_B
    half = 0.5 * (0.5 * d if side is None else side)
    for k, (sa, sb) in enumerate(zip(S_A, S_B)):
        x, y = d * sa * 1e3, d * sb * 1e3
        ax.add_patch(_square(x, y, half * 1e3, POLE_COLOURS[k]))
        ax.text(x, y, f"pole {k + 1}", ha="center", va="center", fontsize=7)
    lim = 1.6 * d * 1e3
    ax.plot([-lim, lim], [0, 0], color="0.6", lw=0.6)
    ax.plot([0, 0], [-lim, lim], color="0.6", lw=0.6)
    # the axes' names inside the frame, clear of the title and of the tick labels
    ax.text(0.97 * lim, 0, "alpha ", fontsize=7, ha="right", va="bottom", color="0.35")
    ax.text(0, 0.97 * lim, " beta", fontsize=7, ha="left", va="top", color="0.35")
    if load_xy is not None:
        ax.plot(load_xy[0] * 1e3, load_xy[1] * 1e3, "kv", ms=9)
        ax.text(load_xy[0] * 1e3, load_xy[1] * 1e3 - 0.25 * d * 1e3, load_text, ha="center",
                va="top", fontsize=7)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]", fontsize=8)
    ax.set_ylabel("y [mm]", fontsize=8)


def _square(x, y, half, colour):
    from matplotlib.patches import Rectangle
    return Rectangle((x - half, y - half), 2 * half, 2 * half, facecolor=colour, alpha=0.35,
                     edgecolor=colour)
