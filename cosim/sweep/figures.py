"""Figures of a sweep (matplotlib, headless), written beside its table.

- A grid of two or more variables: for the first two, a map of the outcome
  and one map per chosen metric (``[study] maps``; the levitated cases only,
  the others grey), one row of maps for each combination of the other grid
  variables (e.g. the controller's mode).
- A grid of one variable: each chosen metric against it, outcomes as markers.
- Monte-Carlo samples: histograms of the chosen metrics (levitated cases) and
  scatter plots of each chosen metric against each sampled variable, coloured
  by outcome.
- ``[study] tradeoff = [[x, y], ...]``: each pair of metrics against each
  other, one point per levitated case, coloured by the first grid variable,
  the cases of equal second grid variable joined by a line (labelled at its
  first point), one row per pair and one panel per combination of the other
  grid variables (``tradeoff.png``).
"""
from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import ScalarFormatter  # noqa: E402

from maglev.modes import MODES  # noqa: E402

from .metrics import COUNTS, LEVELS, METRICS, RESOLUTION  # noqa: E402
from .runner import OUTCOMES, rel_column  # noqa: E402

#: Outcome -> colour of its cells and markers.
COLOURS = {"levitated": "#2ca02c", "fell": "#d62728", "fmu_error": "#ff7f0e", "timed_out": "#9467bd",
           "crashed": "#000000", "error": "#7f7f7f"}
#: Outcome -> what the legend calls it.
OUTCOME_LABELS = {"levitated": "levitated", "fell": "fell (touched track or stops)", "fmu_error": "FMU error",
                  "timed_out": "timed out", "crashed": "worker crashed", "error": "sweep error"}
#: Colour of a metric's cell drawn "at zero" (below its resolution), and of a case that did not levitate.
AT_ZERO, NOT_HELD = "white", "0.85"


def axis_column(var) -> str:
    """The table column a variable is drawn against: its factor if relative."""
    return rel_column(var.name) if var.relative else var.name


def axis_label(var) -> str:
    return f"{var.name} / nominal" if var.relative else var.name


def _facets(df, variables):
    if not variables:
        yield "", df
        return
    values = [list(v.values) for v in variables]
    for combo in itertools.product(*values):
        sel = np.ones(len(df), dtype=bool)
        for v, x in zip(variables, combo):
            col = axis_column(v)
            target = x
            sel &= np.isclose(df[col].to_numpy(dtype=float), float(target)) if col != "scenario.order" \
                else (df[col] == target).to_numpy()
        yield ", ".join(_value_text(v.name, x) for v, x in zip(variables, combo)), df[sel]


def _value_text(name: str, x) -> str:
    """``controller.mode = 1 (zero-power)``: a value, with the mode's name for a mode."""
    text = f"{name} = {_fmt(x)}"
    if name == "controller.mode" and int(float(x)) in MODES:
        text += f" ({MODES[int(float(x))]})"
    return text


def _fmt(x) -> str:
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def _unit(m):
    u = METRICS[m][0]
    return "" if u == "1" else f" [{u}]"


def _display(m):
    """(factor, unit text) a metric is drawn in: gaps in mm, the rest in their SI unit."""
    return (1e3, " [mm]") if METRICS[m][0] == "m" else (1.0, _unit(m))


def _res_text(m) -> str:
    """A metric's resolution as the figures' notes write it, e.g. ``0.1 um``, ``0.1 mA``."""
    r, u = RESOLUTION[m], METRICS[m][0]
    if u == "m":
        return f"{r * 1e6:g} um"
    if u == "A":
        return f"{r * 1e3:g} mA"
    if m in COUNTS:
        return f"{r:g}"          # a count: below one is none
    if u == "1":
        return f"{100 * r:g} %"
    return f"{r:g} {u}"


def _panel_display(m, values):
    """(factor, unit text) of one map: gaps in mm, currents in mA when all are below 0.1 A."""
    if METRICS[m][0] == "A":
        finite = np.abs(values[np.isfinite(values)])
        if finite.size and finite.max() < 0.1:
            return 1e3, " [mA]"
    return _display(m)


def metric_map(fig, ax, m, values, held) -> str:
    """Draw one metric map; returns a note for its title ("" if none).

    ``values``: the metric per cell (NaN: no case); ``held``: the cells whose case levitated.
    Cells whose case did not levitate are grey (their metric would set the scale for the
    rest). A magnitude below its resolution (``metrics.RESOLUTION``) is drawn white with a
    "0": at zero. Values that all lie within one resolution are drawn in one colour and named
    in the title, not spread over a colour scale of noise.
    """
    res = RESOLUTION[m]
    v = np.where(held, values, np.nan)
    zero = held & np.isfinite(v) & (np.abs(v) < res) if m not in LEVELS else np.zeros_like(held)
    shown = np.where(zero, np.nan, v)
    finite = shown[np.isfinite(shown)]
    scale, unit = _panel_display(m, shown)
    ax.set_facecolor(NOT_HELD)
    if zero.any():
        ax.imshow(np.ma.masked_invalid(np.where(zero, 1.0, np.nan)), origin="lower", aspect="auto",
                  cmap=ListedColormap([AT_ZERO]), vmin=0, vmax=2)
        for i, j in zip(*np.nonzero(zero)):
            ax.text(j, i, "0", ha="center", va="center", fontsize=7, color="0.4")
    if not finite.size:
        return f"all at zero (< {_res_text(m)})" if zero.any() else "no case levitated"
    lo, hi = float(finite.min()), float(finite.max())
    note = ""
    if hi - lo < res:                                 # one value, up to noise
        mid = 0.5 * (lo + hi)
        shown = np.where(np.isfinite(shown), mid, np.nan)
        lo, hi = mid - res, mid + res
        note = f"all {mid * scale:.6g}{unit.strip(' []') and ' ' + unit.strip(' []')} (within {_res_text(m)})"
    im = ax.imshow(np.ma.masked_invalid(shown * scale), origin="lower", aspect="auto",
                   cmap=plt.get_cmap("viridis"), vmin=lo * scale, vmax=hi * scale)
    if not note:
        bar = fig.colorbar(im, ax=ax, fraction=0.046)
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        bar.ax.yaxis.set_major_formatter(fmt)
        bar.ax.tick_params(labelsize=7)
        bar.set_label(unit.strip(" []"), fontsize=7)
    return note


def grid_maps(spec, df, out_dir: Path) -> Path:
    """Outcome and metric maps over the first two grid variables, one row per facet."""
    xv, yv = spec.grid[0], spec.grid[1]
    facets = list(_facets(df, spec.grid[2:]))
    ncol = 1 + len(spec.maps)
    fig, axes = plt.subplots(len(facets), ncol, figsize=(4.2 * ncol, 3.4 * len(facets) + 0.7),
                             squeeze=False)
    xs, ys = list(xv.values), list(yv.values)
    code = {o: k for k, o in enumerate(OUTCOMES)}
    cmap = ListedColormap([COLOURS[o] for o in OUTCOMES])
    seen = set()
    for r, (title, sub) in enumerate(facets):
        grid_o = np.full((len(ys), len(xs)), np.nan)
        grids = {m: np.full((len(ys), len(xs)), np.nan) for m in spec.maps}
        for _, row in sub.iterrows():
            i = _index(ys, row[axis_column(yv)])
            j = _index(xs, row[axis_column(xv)])
            if i is None or j is None:
                continue
            grid_o[i, j] = code[row["outcome"]]
            seen.add(row["outcome"])
            for m in spec.maps:
                grids[m][i, j] = row[m]
        held = grid_o == code["levitated"]
        ax = axes[r, 0]
        ax.imshow(grid_o, cmap=cmap, vmin=-0.5, vmax=len(OUTCOMES) - 0.5, origin="lower", aspect="auto")
        ax.set_title(f"outcome{' - ' + title if title else ''}", fontsize=8)
        for c, m in enumerate(spec.maps, start=1):
            ax = axes[r, c]
            note = metric_map(fig, ax, m, grids[m], held)
            for i, j in itertools.product(range(len(ys)), range(len(xs))):
                if np.isfinite(grid_o[i, j]) and not held[i, j]:
                    ax.text(j, i, "x", ha="center", va="center", fontsize=9, color="0.45")
            ax.set_title(f"{m}{' - ' + title if title else ''}" + (f"\n{note}" if note else ""),
                         fontsize=8)
        for ax in axes[r]:
            ax.set_xticks(range(len(xs)), [_fmt(x) for x in xs], fontsize=7, rotation=45)
            ax.set_yticks(range(len(ys)), [_fmt(y) for y in ys], fontsize=7)
            ax.set_xlabel(axis_label(xv), fontsize=8)
            ax.set_ylabel(axis_label(yv), fontsize=8)
    handles = [Patch(color=COLOURS[o], label=OUTCOME_LABELS[o]) for o in OUTCOMES if o in seen]
    handles += [Patch(facecolor=NOT_HELD, edgecolor="0.45", label="x: did not levitate (no metric)"),
                Patch(facecolor=AT_ZERO, edgecolor="0.45",
                      label="0: at zero (below " + ", ".join(f"{_res_text(m)} for {m}" for m in spec.maps
                                                              if m not in LEVELS) + ")")]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8, frameon=False)
    over = f"{axis_label(xv)} (across) by {axis_label(yv)} (up)"
    rows = f"; one row per {', '.join(v.name for v in spec.grid[2:])}" if spec.grid[2:] else ""
    fig.suptitle(f"{spec.title}\nvaried: {over}{rows}", fontsize=9)
    height = 3.4 * len(facets) + 0.7        # inches
    # the legend below, the two lines of the title above (about 0.45 in each)
    fig.tight_layout(rect=(0, 0.45 / height, 1, 1 - 0.45 / height))
    return _save(fig, out_dir / "maps.png")


def _index(values, x):
    for k, v in enumerate(values):
        if (isinstance(v, str) and v == x) or (not isinstance(v, str) and np.isclose(float(v), float(x))):
            return k
    return None


def grid_lines(spec, df, out_dir: Path) -> Path:
    """Each chosen metric against the one grid variable, outcome as marker colour."""
    xv = spec.grid[0]
    fig, axes = plt.subplots(len(spec.maps), 1, figsize=(6, 2.6 * len(spec.maps)), squeeze=False)
    for ax, m in zip(axes[:, 0], spec.maps):
        x = df[axis_column(xv)].to_numpy()
        ax.plot(x, df[m], color="0.6", lw=0.8)
        for o in OUTCOMES:
            s = df["outcome"] == o
            if s.any():
                ax.scatter(x[s.to_numpy()], df[m][s], color=COLOURS[o], s=14, label=o, zorder=3)
        ax.set_ylabel(f"{m}{_unit(m)}", fontsize=8)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(axis_label(xv), fontsize=8)
    fig.suptitle(spec.title, fontsize=9)
    fig.tight_layout()
    return _save(fig, out_dir / "lines.png")


def mc_figures(spec, df, out_dir: Path) -> list:
    """Histograms of the chosen metrics and scatter plots against each sampled variable."""
    out = []
    lev = df[df["outcome"] == "levitated"]
    fig, axes = plt.subplots(1, len(spec.maps), figsize=(4 * len(spec.maps), 3.4), squeeze=False)
    for ax, m in zip(axes[0], spec.maps):
        vals = lev[m].to_numpy(dtype=float)
        ok = np.isfinite(vals)
        zero = np.zeros(vals.shape, bool) if m in LEVELS else ok & (np.abs(vals) < RESOLUTION[m])
        rest = vals[ok & ~zero]
        scale, unit = _panel_display(m, rest)
        if rest.size:                   # one outline per facet (mode), on common bins
            edges = np.histogram_bin_edges(rest * scale, bins=max(5, min(40, int(np.sqrt(rest.size)) + 1)))
            for k, (title, sub) in enumerate(_facets(lev, spec.grid)):
                v = sub[m].to_numpy(dtype=float)
                v = v[np.isfinite(v) & ((np.abs(v) >= RESOLUTION[m]) | (m in LEVELS))]
                if v.size:                  # a facet's colour is the same in every panel
                    ax.hist(v * scale, bins=edges, histtype="step", lw=1.3, color=f"C{k}",
                            label=title or "levitated")
        ax.set_xlabel(f"{m}{unit}", fontsize=8)
        ax.set_ylabel("cases", fontsize=8)
        ax.tick_params(labelsize=7)
        if zero.any():
            ax.set_title(f"{int(zero.sum())} of {int(ok.sum())} at zero (< {_res_text(m)}), not drawn", fontsize=8)
    handles, labels = _most_handles(axes)
    if len(handles) > 1:
        fig.legend(handles, labels, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"{spec.title}\nthe metrics of the {len(lev)} of {len(df)} cases that levitated", fontsize=9)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    out.append(_save(fig, out_dir / "histograms.png"))
    mc = spec.monte_carlo
    fig, axes = plt.subplots(len(spec.maps), len(mc), figsize=(3.2 * len(mc), 2.8 * len(spec.maps)),
                             squeeze=False)
    for (r, m), (c, v) in itertools.product(enumerate(spec.maps), enumerate(mc)):
        ax = axes[r, c]
        scale, unit = _display(m)
        for k, (title, sub) in enumerate(_facets(lev, spec.grid)):
            ax.scatter(sub[axis_column(v)].to_numpy(), sub[m].to_numpy() * scale, s=6, color=f"C{k}",
                       label=title or "levitated")
        ax.set_xlabel(axis_label(v), fontsize=7)
        if c == 0:
            ax.set_ylabel(f"{m}{unit}", fontsize=7)
        ax.tick_params(labelsize=6)
    handles, labels = _most_handles(axes)
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=len(handles), fontsize=8, frameon=False,
                   markerscale=2)
    fig.suptitle(f"{spec.title}\nmetrics of the levitated cases against each sampled variable", fontsize=9)
    fig.tight_layout(rect=(0, 0.35 / (2.8 * len(spec.maps)), 1, 1))
    out.append(_save(fig, out_dir / "scatter.png"))
    out.append(held_fractions(spec, df, out_dir))
    return out


def _most_handles(axes):
    """The legend entries of the panel that has the most (a facet may be empty elsewhere)."""
    return max((ax.get_legend_handles_labels() for ax in np.ravel(axes)), key=lambda hl: len(hl[0]))


#: Bins of a sampled variable in ``held_fractions``.
HELD_BINS = 6


def held_fractions(spec, df, out_dir: Path) -> Path:
    """Monte-Carlo: the fraction of cases that levitated in bins of each sampled variable, per grid facet."""
    mc = spec.monte_carlo
    ncol = min(5, len(mc))
    nrow = -(-len(mc) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.0 * ncol, 2.6 * nrow), squeeze=False, sharey=True)
    for ax in axes.flat[len(mc):]:
        ax.set_visible(False)
    for ax, v in zip(axes.flat, mc):
        x_all = df[axis_column(v)].to_numpy(dtype=float)
        edges = np.linspace(np.nanmin(x_all), np.nanmax(x_all), HELD_BINS + 1)
        mid = 0.5 * (edges[1:] + edges[:-1])
        for colour, (title, sub) in enumerate(_facets(df, spec.grid)):
            x = sub[axis_column(v)].to_numpy(dtype=float)
            held = (sub["outcome"] == "levitated").to_numpy()
            k = np.clip(np.digitize(x, edges) - 1, 0, HELD_BINS - 1)
            n = np.bincount(k, minlength=HELD_BINS)
            frac = np.bincount(k, weights=held, minlength=HELD_BINS) / np.maximum(n, 1)
            ax.plot(mid[n > 0], frac[n > 0], "o-", ms=3, lw=1, color=f"C{colour}", label=title or "all")
        ax.set_xlabel(axis_label(v), fontsize=7)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(True, lw=0.3)
        ax.tick_params(labelsize=6)
    axes[0][0].set_ylabel("fraction levitated", fontsize=7)
    axes[0][0].legend(fontsize=6)
    fig.suptitle(f"{spec.title}: cases levitated, by sampled variable ({HELD_BINS} bins each)", fontsize=8)
    fig.tight_layout()
    return _save(fig, out_dir / "held.png")


def write_figures(spec, df, out_dir) -> list:
    """The figures that fit the spec, as paths."""
    out_dir = Path(out_dir)
    out = []
    if len(df) == 0:
        return out
    if spec.monte_carlo:
        out += mc_figures(spec, df, out_dir)
    elif len(spec.grid) >= 2:
        out.append(grid_maps(spec, df, out_dir))
    elif len(spec.grid) == 1:
        out.append(grid_lines(spec, df, out_dir))
    if spec.tradeoff and spec.grid:
        out.append(tradeoff_figure(spec, df, out_dir))
    return out


def tradeoff_figure(spec, df, out_dir: Path) -> Path:
    """The ``[study] tradeoff`` pairs of metrics, one row per pair; see the module docstring."""
    cv = spec.grid[0]
    lv = spec.grid[1] if len(spec.grid) >= 2 else None
    facets = list(_facets(df, spec.grid[2:]))
    pairs = spec.tradeoff
    fig, axes = plt.subplots(len(pairs), len(facets), figsize=(4.6 * len(facets), 3.6 * len(pairs)),
                             squeeze=False)
    cvals = [float(x) for x in cv.values]
    cmap = plt.get_cmap("viridis")
    norm = matplotlib.colors.LogNorm(min(cvals), max(cvals)) if min(cvals) > 0 and \
        max(cvals) / min(cvals) > 3 else matplotlib.colors.Normalize(min(cvals), max(cvals))

    def scaled(m):
        return (1e3, " [mm]") if METRICS[m][0] == "m" else (1.0, _unit(m))
    for r, (mx, my) in enumerate(pairs):
        (sx, ux), (sy, uy) = scaled(mx), scaled(my)
        for ax, (title, sub) in zip(axes[r], facets):
            lev = sub[sub["outcome"] == "levitated"]
            groups = [(None, lev)] if lv is None else [
                (x, lev[np.isclose(lev[axis_column(lv)].to_numpy(dtype=float), float(x))]) for x in lv.values]
            marks = []                      # (x, y, value) where each line is labelled
            for k, (x, g) in enumerate(groups):
                g = g.sort_values(axis_column(cv))
                if not len(g):
                    continue
                if len(g) > 1:
                    ax.plot(g[mx] * sx, g[my] * sy, "-", color="0.6", lw=0.8, zorder=1)
                if x is not None:
                    marks.append((g[mx].iloc[0] * sx, g[my].iloc[0] * sy, x))
                ax.scatter(g[mx] * sx, g[my] * sy, c=g[axis_column(cv)].to_numpy(dtype=float), cmap=cmap,
                           norm=norm, s=22, zorder=2, edgecolors="k", linewidths=0.3)
            if marks:
                _line_labels(ax, marks, lv.name.split(".")[-1])
            n_bad = int((sub["outcome"] != "levitated").sum())
            ax.set_title((title or spec.name) + (f" ({n_bad} not held, left out)" if n_bad else ""),
                         fontsize=8)
            ax.set_xlabel(mx + ux, fontsize=8)
            ax.set_ylabel(my + uy, fontsize=8)
            ax.grid(True, lw=0.3)
            ax.tick_params(labelsize=7)
    joined = f", the cases of equal {lv.name} joined by a line" if lv is not None else ""
    rows = f"; one panel per {', '.join(v.name for v in spec.grid[2:])}" if spec.grid[2:] else ""
    fig.suptitle(f"{spec.title}\none point per levitated case, coloured by {axis_label(cv)}{joined}{rows}",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0, 0.9, 1))
    cax = fig.add_axes((0.915, 0.15, 0.015, 0.7))
    bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), cax=cax)
    bar.set_ticks(cvals, labels=[_fmt(x) for x in cv.values])
    bar.minorticks_off()
    bar.ax.tick_params(labelsize=7)
    bar.set_label(axis_label(cv), fontsize=8)
    return _save(fig, Path(out_dir) / "tradeoff.png")


def _line_labels(ax, marks, name: str, near: float = 0.05) -> None:
    """Label each line at its first point; lines that start at one place (within ``near`` of the
    axes' size) share one label, e.g. "fc 0.1, 0.2, 0.5", instead of overprinting."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    groups = []                           # [x, y, [values]] in axes fractions
    for x, y, value in marks:
        fx, fy = (x - x0) / ((x1 - x0) or 1.0), (y - y0) / ((y1 - y0) or 1.0)
        for grp in groups:
            if abs(grp[0] - fx) < near and abs(grp[1] - fy) < near:
                grp[2].append(value)
                break
        else:
            groups.append([fx, fy, [value]])
    for fx, fy, values in groups:
        ax.annotate(f"{name} " + ", ".join(_fmt(v) for v in values), (fx, fy), xycoords="axes fraction",
                    fontsize=6, color="0.3", xytext=(4, 2), textcoords="offset points")


def _save(fig, path: Path) -> Path:
    """Write ``fig`` as a PNG of at most 256 colours (a quarter of the bytes, the same picture)."""
    from PIL import Image
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    with Image.open(path) as im:
        small = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    small.save(path, optimize=True)
    return path
