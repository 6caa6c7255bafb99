"""The report section of a sweep (markdown), written to ``DIR/report.md``.

It says what was run (base scenario, fixed overrides, varied variables, the
FMU set), what came out (outcomes, per facet), where the envelope holds (for
each grid variable, the values at which every case levitated), the figures
and the metrics' definitions.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .figures import _facets, _fmt, axis_column, axis_label
from .metrics import METRICS
from .runner import OUTCOMES


def envelope_lines(spec, df) -> list:
    """Per facet (the grid's third and later variables) and grid variable: levitated cases per value."""
    lines = []
    first = spec.grid[:2] if len(spec.grid) >= 2 else spec.grid
    for title, sub in _facets(df, spec.grid[2:] if len(spec.grid) >= 2 else []):
        for v in first:
            col = axis_column(v)
            parts = []
            for x in v.values:
                s = sub[np.isclose(sub[col].to_numpy(dtype=float), float(x))] if col != "scenario.order" \
                    else sub[sub[col] == x]
                if len(s):
                    held = int((s["outcome"] == "levitated").sum())
                    parts.append(f"{_fmt(x)}: {held}/{len(s)}{'' if held == len(s) else ' !'}")
            lines.append(f"- {title + '; ' if title else ''}{axis_label(v)} (value: cases levitated/cases): "
                         + ", ".join(parts))
    return lines


def write_report(spec, summary, df, figures, out_dir) -> Path:
    """Write ``out_dir/report.md`` for a finished sweep; returns its path."""
    out_dir = Path(out_dir)
    md = [f"## Sweep: {spec.title}", ""]
    if spec.description:
        md += [spec.description, ""]
    md += [f"Spec `{spec.path.name if spec.path else spec.name}`: base scenario `{spec.base}`, "
           f"{len(spec.cases)} cases, time limit {spec.time_limit:g} s each, steady state = the last "
           f"{spec.steady_window:g} s.", ""]
    if spec.fixed:
        md += ["Fixed overrides (as `--set`): " + ", ".join(f"`{k}={v}`" for k, v in spec.fixed.items()), ""]
    if spec.grid:
        md += ["Grid (full factorial):", ""]
        md += [f"- `{v.name}`{' (x nominal ' + _fmt(v.nominal) + ')' if v.relative else ''}: "
               f"{', '.join(_fmt(x) for x in v.values)}" for v in spec.grid]
        md += [""]
    if spec.monte_carlo:
        md += [f"Monte-Carlo: {spec.samples} samples, seed {spec.seed}:", ""]
        for v in spec.monte_carlo:
            d = ", ".join(f"{k} = {_fmt(x)}" for k, x in v.dist.items() if k != "dist")
            md.append(f"- `{v.name}`{' (x nominal ' + _fmt(v.nominal) + ')' if v.relative else ''}: "
                      f"{v.dist['dist']} ({d})")
        md += [""]
    md += ["| outcome | cases |", "|---|---|"]
    md += [f"| {o} | {summary.counts.get(o, 0)} |" for o in OUTCOMES if summary.counts.get(o, 0)]
    md += ["", f"FMU set `{df['fmu_set'].iloc[0][:12] if len(df) else '-'}`; {summary.computed} cases "
           f"computed in this run ({summary.wall_time:.1f} s on {summary.workers} workers), the others "
           f"taken from the table.", ""]
    if spec.grid:
        md += ["Envelope:", ""] + envelope_lines(spec, df) + [""]
    if spec.monte_carlo and len(df):
        lev = df[df["outcome"] == "levitated"]
        md += [f"{len(lev)} of {len(df)} samples levitated.", ""]
        bad = df[df["outcome"] != "levitated"]
        for v in spec.monte_carlo:
            if len(bad):
                x = bad[axis_column(v)].to_numpy(dtype=float)
                md.append(f"- {axis_label(v)} of the cases that did not levitate: {np.min(x):.4g} .. "
                          f"{np.max(x):.4g}")
        md += [""]
    for f in figures:
        md += [f"![{Path(f).stem}]({os.path.relpath(f, out_dir)})", ""]
    md += ["Metrics (the table `cases.parquet` has one row per case):", ""]
    md += [f"- `{m}` [{u}]: {what}" for m, (u, what) in METRICS.items()]
    path = out_dir / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
