"""The envelope of ``studies/montecarlo_10k.toml`` from its table: what holds where.

    python studies/montecarlo_envelope.py [--table studies/results/montecarlo_10k/cases.parquet]

Writes ``envelope.md`` beside the table: per mode and coil adaptation the fraction of cases that
levitated; per parameter the fraction held in each fifth of its range (what the falls depend
on); and the envelope proper: the largest box, centred on the nominal point and shrunk alike in
every parameter's range, inside which every case held (scanned in 5 % steps of the range).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
TABLE = ROOT / "studies" / "results" / "montecarlo_10k" / "cases.parquet"
MODES = {0: "gap-length", 1: "zero-power", 2: "semi-zero-power"}
#: The sampled parameters: column (the factor for a relative one), label, the sampled range, the
#: nominal point the envelope's box is centred on.
PARAMS = [("plant.L/nom", "L / nominal", 0.6, 1.5, 1.0), ("plant.R/nom", "R / nominal", 0.7, 1.3, 1.0),
          ("plant.leakage", "leakage", 0.0, 0.6, 0.0), ("plant.m/nom", "mass / nominal", 0.8, 1.5, 1.0),
          ("plant.pm_scale1", "magnet 1", 0.8, 1.2, 1.0), ("plant.pm_scale2", "magnet 2", 0.8, 1.2, 1.0),
          ("plant.pm_scale3", "magnet 3", 0.8, 1.2, 1.0), ("plant.pm_scale4", "magnet 4", 0.8, 1.2, 1.0),
          ("disturbance.load_mass", "payload [kg]", 0.0, 1.5, 0.0),
          ("disturbance.load_x", "payload x [m]", -0.075, 0.075, 0.0),
          ("disturbance.load_y", "payload y [m]", -0.075, 0.075, 0.0)]


def inside(df, s: float) -> np.ndarray:
    """Cases whose every parameter lies within fraction ``s`` of the way from the nominal point
    to each end of its sampled range."""
    ok = np.ones(len(df), bool)
    for col, _, lo, hi, nom in PARAMS:
        v = df[col].to_numpy()
        ok &= (v >= nom - s * (nom - lo) - 1e-12) & (v <= nom + s * (hi - nom) + 1e-12)
    return ok


def envelope(df) -> tuple[float, int]:
    """(largest s at which every case inside held, cases inside it)."""
    best, n = 0.0, 0
    for s in np.arange(0.05, 1.0001, 0.05):
        m = inside(df, s)
        if m.sum() and (df["outcome"][m] == "levitated").all():
            best, n = float(s), int(m.sum())
        elif m.sum():
            break
    return best, n


def box(s: float) -> str:
    parts = []
    for _, label, lo, hi, nom in PARAMS:
        a, b = nom - s * (nom - lo), nom + s * (hi - nom)
        parts.append(f"{label} {a:.3g} .. {b:.3g}")
    return ", ".join(parts)


def held_map(df, path: Path) -> Path:
    """A map per mode (columns) and coil adaptation (rows) of the fraction held over L x leakage
    (9 x 6 cells, every other tolerance over its whole range)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    l_edges, k_edges = np.linspace(0.6, 1.5, 10), np.linspace(0.0, 0.6, 7)
    fig, axes = plt.subplots(2, 3, figsize=(12, 7), sharex=True, sharey=True, constrained_layout=True)
    for (mode, adapt), g in df.groupby(["controller.mode", "controller.adapt_coil"]):
        ax = axes[int(adapt)][int(mode)]
        held = (g["outcome"] == "levitated").to_numpy()
        L, k = g["plant.L/nom"].to_numpy(), g["plant.leakage"].to_numpy()
        frac = np.full((9, 6), np.nan)
        for i in range(9):
            for j in range(6):
                m = (L >= l_edges[i]) & (L <= l_edges[i + 1]) & (k >= k_edges[j]) & (k <= k_edges[j + 1])
                if m.any():
                    frac[i, j] = held[m].mean()
        im = ax.pcolormesh(k_edges, l_edges, frac, vmin=0.0, vmax=1.0, cmap="RdYlGn")
        for i in range(9):
            for j in range(6):
                if not np.isnan(frac[i, j]):
                    ax.text(0.5 * (k_edges[j] + k_edges[j + 1]), 0.5 * (l_edges[i] + l_edges[i + 1]),
                            f"{100 * frac[i, j]:.0f}", ha="center", va="center", fontsize=7)
        ax.set_title(f"{MODES.get(int(mode), mode)}, adapt_coil = {int(adapt)}: {held.mean():.0%} held",
                     fontsize=9)
        if int(adapt) == 1:
            ax.set_xlabel("plant leakage")
        if int(mode) == 0:
            ax.set_ylabel("plant L / nominal")
    fig.colorbar(im, ax=axes, shrink=0.6, label="fraction held (R, mass, magnets, payload drawn over their ranges)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", type=Path, default=TABLE)
    args = ap.parse_args(argv)
    df = pd.read_parquet(args.table)
    out = [f"# Envelope of the 10,002-case Monte-Carlo (`studies/montecarlo_10k.toml`)", "",
           f"From `{args.table.relative_to(ROOT) if args.table.is_relative_to(ROOT) else args.table}` "
           f"({len(df)} cases; written by `python studies/montecarlo_envelope.py`). A case holds when "
           f"it levitated to the end (`outcome` levitated); it falls when a pole touched the track "
           f"or the magnet dropped onto its stops.", "",
           "## Held, by mode and coil adaptation", "",
           "| mode | adapt_coil | cases | levitated | fell | other | held | all-parameter box (all held within) |",
           "|---|---|---|---|---|---|---|---|"]
    cells = {}
    for (mode, adapt), g in df.groupby(["controller.mode", "controller.adapt_coil"]):
        s, n = envelope(g)
        cells[(mode, adapt)] = s
        lev, fell = int((g["outcome"] == "levitated").sum()), int((g["outcome"] == "fell").sum())
        out.append(f"| {MODES.get(int(mode), mode)} | {int(adapt)} | {len(g)} | {lev} | {fell} | "
                   f"{len(g) - lev - fell} | {lev / len(g):.1%} | {s:.0%} of the ranges ({n} cases) |")
    out += ["", "The box column: the largest box around the nominal point (Table 1's coil, mass "
            "and magnets, no leakage, no payload), shrunk alike towards it in every parameter, inside "
            "which every sampled case held; in 5 % steps of the sampled ranges. So 40 % means: "
            "held wherever every parameter is within " + box(0.4) + ". With eleven parameters such a "
            "box holds few samples (a box of half the ranges is 1/2048 of the volume): it says where "
            "no fall was seen, not where none can be; the tables below say more.", ""]
    out += ["## Held over L x leakage, the two that matter most", "",
            "Each cell: the fraction held among the cases whose L and leakage fall in it, every other "
            "tolerance (R, mass, the four magnets, the payload's mass and place) drawn over its whole "
            "range; about 30 cases a cell. Rows: L / nominal; columns: leakage.", "",
            "![held over L x leakage, each mode and coil adaptation](held_L_leakage.png)", ""]
    l_edges, k_edges = np.linspace(0.6, 1.5, 10), np.linspace(0.0, 0.6, 7)
    for (mode, adapt), g in df.groupby(["controller.mode", "controller.adapt_coil"]):
        held = (g["outcome"] == "levitated").to_numpy()
        L, k = g["plant.L/nom"].to_numpy(), g["plant.leakage"].to_numpy()
        out += [f"### {MODES.get(int(mode), mode)}, adapt_coil = {int(adapt)}", "",
                "| L \\ leakage | " + " | ".join(f"{k_edges[j]:.1f}-{k_edges[j + 1]:.1f}" for j in range(6)) + " |",
                "|---" * 7 + "|"]
        for i in range(9):
            cells_ = []
            for j in range(6):
                m = (L >= l_edges[i]) & (L <= l_edges[i + 1]) & (k >= k_edges[j]) & (k <= k_edges[j + 1])
                cells_.append(f"{held[m].mean():.0%}" if m.any() else "-")
            out.append(f"| {l_edges[i]:.1f}-{l_edges[i + 1]:.1f} | " + " | ".join(cells_) + " |")
        out.append("")
    out += ["## Held, by parameter (fifths of its range)", "",
            "Each cell: the fraction held among the cases whose parameter lies in that fifth of its "
            "range (all the other parameters drawn over their whole ranges).", ""]
    for (mode, adapt), g in df.groupby(["controller.mode", "controller.adapt_coil"]):
        out += [f"### {MODES.get(int(mode), mode)}, adapt_coil = {int(adapt)}", "",
                "| parameter | range | 1st fifth | 2nd | 3rd | 4th | 5th | spread |", "|---|---|---|---|---|---|---|---|"]
        rows = []
        held = (g["outcome"] == "levitated").to_numpy()
        for col, label, lo, hi, _ in PARAMS:
            v = g[col].to_numpy()
            edges = np.linspace(lo, hi, 6)
            fr = []
            for k in range(5):
                m = (v >= edges[k]) & ((v < edges[k + 1]) if k < 4 else (v <= edges[k + 1] + 1e-12))
                fr.append(held[m].mean() if m.any() else np.nan)
            rows.append((np.nanmax(fr) - np.nanmin(fr), label, lo, hi, fr))
        for spread, label, lo, hi, fr in sorted(rows, key=lambda r: -r[0]):
            out.append(f"| {label} | {lo:g} .. {hi:g} | " + " | ".join(f"{x:.0%}" for x in fr) +
                       f" | {spread:.0%} |")
        out.append("")
    held_map(df, args.table.parent / "held_L_leakage.png")
    path = args.table.parent / "envelope.md"
    path.write_text("\n".join(out) + "\n")
    print("\n".join(out[:16]))
    print(f"envelope: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
