"""The sweep's maps read at a glance: a legend for the outcomes, numerical noise not drawn as a result.

The maps are drawn from a table made here (no co-simulation): a 3 x 2 grid over two facets
(modes), with a steady current that is a real result in one mode and numerical noise
(1e-15 A) in the other, a settled gap that differs by 1e-14 m, and a case that fell.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from cosim.sweep import figures
from cosim.sweep.metrics import RESOLUTION


def _var(name, values):
    return SimpleNamespace(name=name, values=values, relative=False, nominal=None)


@pytest.fixture
def drawn(monkeypatch, tmp_path):
    """The figure ``grid_maps`` draws (kept open instead of saved)."""
    spec = SimpleNamespace(grid=[_var("plant.L", [0.005, 0.006, 0.007]), _var("plant.R", [0.5, 0.6]),
                                 _var("controller.mode", [0, 1])],
                           maps=["i_steady", "settled_gap"], title="A test study")
    rows = []
    for mode in (0, 1):
        for L in spec.grid[0].values:
            for R in spec.grid[1].values:
                fell = mode == 1 and L == 0.005 and R == 0.5
                rows.append({"plant.L": L, "plant.R": R, "controller.mode": mode,
                             "outcome": "fell" if fell else "levitated",
                             # mode 0: a real current that grows with L; mode 1: noise
                             "i_steady": 100 * (L - 0.004) if mode == 0 else 1e-15 * (1 + L),
                             "settled_gap": 5.49e-3 + 1e-14 * R})
    kept = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: kept.append(fig) or path)
    figures.grid_maps(spec, pd.DataFrame(rows), tmp_path)
    fig = kept[0]
    yield fig
    figures.plt.close(fig)


def test_outcome_maps_have_a_legend_and_no_words_in_cells(drawn):
    fig = drawn
    outcome_axes = [ax for ax in fig.axes if ax.get_title().startswith("outcome")]
    assert len(outcome_axes) == 2
    assert all(not ax.texts for ax in outcome_axes)          # nothing written into the cells
    labels = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert any(label.startswith("levitated") for label in labels)
    assert any(label.startswith("fell") for label in labels)


def test_noise_is_drawn_at_zero_and_real_values_on_a_scale(drawn):
    fig = drawn
    titles = {ax.get_title(): ax for ax in fig.axes}
    noise = [t for t in titles if t.startswith("i_steady") and "mode = 1" in t]
    real = [t for t in titles if t.startswith("i_steady") and "mode = 0" in t]
    assert len(noise) == 1 and "all at zero" in noise[0]
    assert len(real) == 1 and "at zero" not in real[0]
    # the noise panel writes a "0" in each levitated cell (5 of 6: one fell) and has no colour bar
    assert sum(t.get_text() == "0" for t in titles[noise[0]].texts) == 5
    colour_bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert colour_bars, "the real current has a colour scale"


def test_a_level_that_varies_by_less_than_its_resolution_is_one_colour(drawn):
    fig = drawn
    gaps = [ax for ax in fig.axes if ax.get_title().startswith("settled_gap")]
    assert len(gaps) == 2
    for ax in gaps:
        assert "all 5.49 mm" in ax.get_title() and "within 0.1 um" in ax.get_title()
        data = ax.get_images()[-1].get_array()
        shown = np.ma.compressed(data)
        assert shown.size and np.ptp(shown) == 0.0            # one colour, not a scale of 1e-14 m


def test_every_metric_has_a_resolution():
    from cosim.sweep.metrics import METRICS
    assert set(RESOLUTION) == set(METRICS)
    assert all(r > 0 for r in RESOLUTION.values())


def test_tradeoff_labels_do_not_overprint(monkeypatch, tmp_path):
    """Lines that start at one point share one label; the colour bar names the coloured variable."""
    spec = SimpleNamespace(grid=[_var("controller.tau", [0.03, 0.05, 0.1]), _var("controller.fc", [0.1, 0.5, 2.0])],
                           maps=[], title="Tuning", name="tuning", tradeoff=[["gap_dev_peak", "i_peak"]])
    rows = [{"controller.tau": tau, "controller.fc": fc, "outcome": "levitated",
             "gap_dev_peak": 1e-3 * tau / 0.03, "i_peak": 4.0 * tau / 0.03}   # fc changes nothing
            for tau in spec.grid[0].values for fc in spec.grid[1].values]
    kept = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: kept.append(fig) or path)
    figures.tradeoff_figure(spec, pd.DataFrame(rows), tmp_path)
    fig = kept[0]
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert texts == ["fc 0.1, 0.5, 2"]
    bar = fig.axes[-1]
    assert bar.get_ylabel() == "controller.tau"
    assert [t.get_text() for t in bar.get_yticklabels()] == ["0.03", "0.05", "0.1"]
    assert "coloured by controller.tau" in fig._suptitle.get_text()
    figures.plt.close(fig)


def test_replot_redraws_a_kept_study_without_running(fmu_dir, tmp_path):
    """``--replot`` on a committed study: figures and report again from its cases.parquet, the
    same verdicts, and no case run."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    study = root / "studies" / "results" / "robustness_payload"
    out = tmp_path / "study"
    shutil.copytree(study, out)
    (out / "maps.png").unlink()
    done = subprocess.run([sys.executable, "-m", "cosim", "sweep", "studies/robustness_payload.toml", "--out",
                           str(out), "--replot", "--fmus", str(fmu_dir)], cwd=root, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (out / "maps.png").is_file() and "dashboard" not in done.stdout
    new, old = (out / "report.md").read_text(), (study / "report.md").read_text()
    assert "0 cases computed in this run" in new

    def verdicts(text):
        return [line for line in text.splitlines() if line.startswith("| ") or line.startswith("- controller")]
    assert verdicts(new) == verdicts(old)
