"""The report section of a sweep (markdown), written to ``DIR/report.md``.

It says what was run (base scenario, fixed overrides, varied variables, the
FMU set), what came out (outcomes, per facet), where the envelope holds (for
each grid variable, the values at which every case levitated; for a grid of
two or more variables a table of every case against the target of issue 12:
held, and in zero-power and semi-zero-power the current back to zero), the
figures and the metrics' definitions.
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


#: A steady current below this counts as "back to zero" [A] (``i_steady``: the largest of the four
#: coils' mean currents over the steady-state window). Semi-zero-power control leaves about 2 mA
#: after the paper's 20 N step at the nominal plant.
I_ZERO = 0.01
#: A steady peak-to-peak gap above this is a residual oscillation: held, but not the target [m].
PP_OSCILLATING = 10e-6
#: Modes whose target is the current back to zero (``maglev.modes``: zero-power, semi-zero-power).
ZERO_CURRENT_MODES = (1, 2)


def case_mode(spec, row) -> int | None:
    """The controller mode of a case: its grid/sample value, else the base scenario's constant input."""
    if "controller.mode" in row and row["controller.mode"] == row["controller.mode"]:
        return int(row["controller.mode"])
    m = spec.base_scenario.inputs.get("controller.mode", spec.base_scenario.parameters.get("controller.mode"))
    return int(m) if isinstance(m, (int, np.integer)) else None


def verdict(spec, row) -> tuple[bool, str]:
    """(meets the target, a short cell text) of one case: held, current to zero where the mode needs it."""
    if row["outcome"] == "fell":
        return False, f"falls {row['t_fall']:.2f} s"
    if row["outcome"] != "levitated":
        return False, row["outcome"]
    mode = case_mode(spec, row)
    notes, ok = [], True
    if row["gap_pp_end"] > PP_OSCILLATING:
        ok = False
        notes.append(f"{row['gap_pp_end'] * 1e6:.0f} um p-p")
    if mode in ZERO_CURRENT_MODES:
        if row["i_steady"] < I_ZERO:
            notes.append("i to 0")
        else:
            ok = False
            notes.append(f"i {row['i_steady']:.2g} A")
    return ok, "holds" + (", " + ", ".join(notes) if notes else "")


def target_tables(spec, df) -> list:
    """Markdown: per facet (third and later grid variables), cases over the first two; see ``verdict``."""
    if len(spec.grid) < 2 or not len(df):
        return []
    xv, yv = spec.grid[0], spec.grid[1]
    xc, yc = axis_column(xv), axis_column(yv)
    md = [f"Every case against the target (held; in modes {', '.join(map(str, ZERO_CURRENT_MODES))} "
          f"the steady current below {I_ZERO * 1e3:g} mA; the gap at rest, less than "
          f"{PP_OSCILLATING * 1e6:g} um p-p over the steady-state window; **bold**: target met):", ""]
    for title, sub in _facets(df, spec.grid[2:]):
        md += [f"{title or spec.name}:", "",
               f"| {axis_label(xv)} \\ {axis_label(yv)} | " + " | ".join(_fmt(y) for y in yv.values) + " |",
               "|---" * (1 + len(yv.values)) + "|"]
        for x in xv.values:
            cells = []
            for y in yv.values:
                s = sub[np.isclose(sub[xc].to_numpy(dtype=float), float(x))
                        & np.isclose(sub[yc].to_numpy(dtype=float), float(y))]
                if not len(s):
                    cells.append("-")
                    continue
                ok, text = verdict(spec, s.iloc[0])
                cells.append(f"**{text}**" if ok else text)
            md.append(f"| {_fmt(x)} | " + " | ".join(cells) + " |")
        md.append("")
    return md


def mc_target_lines(spec, df) -> list:
    """Markdown: per facet of the grid, how many samples met the target (``verdict``)."""
    lines = []
    for title, sub in _facets(df, spec.grid):
        res = [verdict(spec, r) for _, r in sub.iterrows()]
        held = int((sub["outcome"] == "levitated").sum())
        met = sum(ok for ok, _ in res)
        lines.append(f"- {title + ': ' if title else ''}{held} of {len(sub)} held, {met} met the target "
                     f"(held, at rest within {PP_OSCILLATING * 1e6:g} um p-p, current below {I_ZERO * 1e3:g} mA "
                     f"where the mode needs it)")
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
    if spec.grid and not spec.monte_carlo:
        md += ["Envelope:", ""] + envelope_lines(spec, df) + [""]
        md += target_tables(spec, df)
    if spec.monte_carlo and len(df):
        lev = df[df["outcome"] == "levitated"]
        md += [f"{len(lev)} of {len(df)} samples levitated.", ""] + mc_target_lines(spec, df) + [""]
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
