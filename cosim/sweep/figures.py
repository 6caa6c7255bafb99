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

from .metrics import METRICS  # noqa: E402
from .runner import OUTCOMES, rel_column  # noqa: E402

#: Outcome -> colour of its cells and markers.
COLOURS = {"levitated": "#2ca02c", "fell": "#d62728", "fmu_error": "#ff7f0e", "timed_out": "#9467bd",
           "crashed": "#000000", "error": "#7f7f7f"}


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
        yield ", ".join(f"{v.name} = {_fmt(x)}" for v, x in zip(variables, combo)), df[sel]


def _fmt(x) -> str:
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def _unit(m):
    u = METRICS[m][0]
    return "" if u == "1" else f" [{u}]"


def grid_maps(spec, df, out_dir: Path) -> Path:
    """Outcome and metric maps over the first two grid variables, one row per facet."""
    xv, yv = spec.grid[0], spec.grid[1]
    facets = list(_facets(df, spec.grid[2:]))
    ncol = 1 + len(spec.maps)
    fig, axes = plt.subplots(len(facets), ncol, figsize=(4.2 * ncol, 3.4 * len(facets)), squeeze=False)
    xs, ys = list(xv.values), list(yv.values)
    code = {o: k for k, o in enumerate(OUTCOMES)}
    cmap = ListedColormap([COLOURS[o] for o in OUTCOMES])
    for r, (title, sub) in enumerate(facets):
        grid_o = np.full((len(ys), len(xs)), np.nan)
        grids = {m: np.full((len(ys), len(xs)), np.nan) for m in spec.maps}
        for _, row in sub.iterrows():
            i = _index(ys, row[axis_column(yv)])
            j = _index(xs, row[axis_column(xv)])
            if i is None or j is None:
                continue
            grid_o[i, j] = code[row["outcome"]]
            for m in spec.maps:             # a case that did not levitate has no colour: its
                if row["outcome"] == "levitated":   # metrics would set the scale for the rest
                    grids[m][i, j] = row[m]
        ax = axes[r, 0]
        ax.imshow(grid_o, cmap=cmap, vmin=-0.5, vmax=len(OUTCOMES) - 0.5, origin="lower", aspect="auto")
        for i, j in itertools.product(range(len(ys)), range(len(xs))):
            if np.isfinite(grid_o[i, j]):
                ax.text(j, i, OUTCOMES[int(grid_o[i, j])].replace("_", "\n"), ha="center", va="center",
                        fontsize=6, color="white")
        ax.set_title(f"outcome{' - ' + title if title else ''}", fontsize=8)
        for c, m in enumerate(spec.maps, start=1):
            ax = axes[r, c]
            g = grids[m]
            im = ax.imshow(np.ma.masked_invalid(g), origin="lower", aspect="auto",
                           cmap=plt.get_cmap("viridis").with_extremes(bad="0.85"))
            fig.colorbar(im, ax=ax, fraction=0.046)
            for i, j in itertools.product(range(len(ys)), range(len(xs))):
                if grid_o[i, j] != code["levitated"] and np.isfinite(grid_o[i, j]):
                    ax.text(j, i, "x", ha="center", va="center", fontsize=9, color="red")
            ax.set_title(f"{m}{_unit(m)}{' - ' + title if title else ''}", fontsize=8)
        for ax in axes[r]:
            ax.set_xticks(range(len(xs)), [_fmt(x) for x in xs], fontsize=7, rotation=45)
            ax.set_yticks(range(len(ys)), [_fmt(y) for y in ys], fontsize=7)
            ax.set_xlabel(axis_label(xv), fontsize=8)
            ax.set_ylabel(axis_label(yv), fontsize=8)
    fig.suptitle(f"{spec.title}: outcome and {', '.join(spec.maps)} (grey x: not levitated, left out of "
                 f"the colour scale)", fontsize=9)
    fig.tight_layout()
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
    fig, axes = plt.subplots(1, len(spec.maps), figsize=(4 * len(spec.maps), 3), squeeze=False)
    for ax, m in zip(axes[0], spec.maps):
        vals = lev[m].to_numpy(dtype=float)
        vals = vals[np.isfinite(vals)]
        if vals.size:
            ax.hist(vals, bins=max(5, min(40, int(np.sqrt(vals.size)) + 1)), color=COLOURS["levitated"])
        ax.set_xlabel(f"{m}{_unit(m)}", fontsize=8)
        ax.set_ylabel("cases", fontsize=8)
    fig.suptitle(f"{spec.title}: {len(lev)} of {len(df)} cases levitated", fontsize=9)
    fig.tight_layout()
    out.append(_save(fig, out_dir / "histograms.png"))
    mc = spec.monte_carlo
    fig, axes = plt.subplots(len(spec.maps), len(mc), figsize=(3.2 * len(mc), 2.8 * len(spec.maps)),
                             squeeze=False)
    for (r, m), (c, v) in itertools.product(enumerate(spec.maps), enumerate(mc)):
        ax = axes[r, c]
        for title, sub in _facets(lev, spec.grid):
            ax.scatter(sub[axis_column(v)].to_numpy(), sub[m].to_numpy(), s=6, label=title or "levitated")
        ax.set_xlabel(axis_label(v), fontsize=7)
        if c == 0:
            ax.set_ylabel(f"{m}{_unit(m)}", fontsize=7)
        ax.tick_params(labelsize=6)
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"{spec.title}: metrics of the levitated cases against the sampled variables", fontsize=9)
    fig.tight_layout()
    out.append(_save(fig, out_dir / "scatter.png"))
    out.append(held_fractions(spec, df, out_dir))
    return out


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
        for title, sub in _facets(df, spec.grid):
            x = sub[axis_column(v)].to_numpy(dtype=float)
            held = (sub["outcome"] == "levitated").to_numpy()
            k = np.clip(np.digitize(x, edges) - 1, 0, HELD_BINS - 1)
            n = np.bincount(k, minlength=HELD_BINS)
            frac = np.bincount(k, weights=held, minlength=HELD_BINS) / np.maximum(n, 1)
            ax.plot(mid[n > 0], frac[n > 0], "o-", ms=3, lw=1, label=title or "all")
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
            for k, (x, g) in enumerate(groups):
                g = g.sort_values(axis_column(cv))
                if not len(g):
                    continue
                if len(g) > 1:
                    ax.plot(g[mx] * sx, g[my] * sy, "-", color="0.6", lw=0.8, zorder=1)
                if x is not None:
                    ax.annotate(f"{lv.name.split('.')[-1]} {_fmt(x)}", (g[mx].iloc[0] * sx, g[my].iloc[0] * sy),
                                fontsize=6, color="0.3", xytext=(3, 2), textcoords="offset points")
                ax.scatter(g[mx] * sx, g[my] * sy, c=g[axis_column(cv)].to_numpy(dtype=float), cmap=cmap,
                           norm=norm, s=22, zorder=2, edgecolors="k", linewidths=0.3)
            n_bad = int((sub["outcome"] != "levitated").sum())
            ax.set_title((title or spec.name) + (f" ({n_bad} not held, left out)" if n_bad else ""),
                         fontsize=8)
            ax.set_xlabel(mx + ux, fontsize=8)
            ax.set_ylabel(my + uy, fontsize=8)
            ax.grid(True, lw=0.3)
            ax.tick_params(labelsize=7)
    fig.tight_layout(rect=(0, 0, 0.92, 1))
    cax = fig.add_axes((0.935, 0.15, 0.015, 0.7))
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), cax=cax).set_label(axis_label(cv), fontsize=8)
    return _save(fig, Path(out_dir) / "tradeoff.png")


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
