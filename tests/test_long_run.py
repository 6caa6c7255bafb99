"""A long run, shortened for CI: semi-zero-power levitation under the linear motor's ripple.

``python -m cosim.longrun --hours 1`` runs the full hour (about 40 to 70
minutes of wall time); this test runs the same code (``cosim.longrun.run``)
for ``MAGLEV_LONGRUN_SECONDS`` (default 60) simulated seconds and checks

- no drift of the equilibrium between the second 12 s window and the last
  (whole periods of both ripples);
- memory that does not grow: the resident set of this process (the FMUs run
  in it) at the end against that at the middle of the run;
- results written as the run goes: the CSV file grew while the master was
  still stepping, and the master kept nothing in memory (keep=False).
"""
from __future__ import annotations

import os

import pytest

from cosim.longrun import run

SECONDS = float(os.environ.get("MAGLEV_LONGRUN_SECONDS", "60"))
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def report(fmu_dir, tmp_path_factory):
    csv = tmp_path_factory.mktemp("longrun") / "longrun.csv"
    rep = run(SECONDS, fmu_dir, csv, window=12.0, sample_every=0.5)
    print("\n" + rep.text())
    return rep


def test_it_levitates_throughout(report):
    assert report.rows == round(SECONDS / 1e-3) + 1
    assert report.contact_max == 0


def test_no_drift_of_the_equilibrium(report):
    assert len(report.windows) >= 3
    assert abs(report.drift("plant.z")) < 0.05e-6       # measured: a few nm
    for w in report.windows[1:]:
        assert abs(w.mean["plant.z"] - report.first.mean["plant.z"]) < 0.05e-6
    assert abs(report.drift("plant.theta")) < 1e-6
    assert abs(report.drift("plant.phi")) < 1e-6
    # semi-zero-power: the steady (mean) current is zero, the ripple is carried by currents
    for k in range(1, 5):
        assert abs(report.last.mean[f"plant.i{k}"]) < 1e-3
    assert report.last.i_rms == pytest.approx(report.first.i_rms, rel=0.01)
    assert report.last.z_pp == pytest.approx(report.first.z_pp, rel=0.01)


def test_memory_does_not_grow(report):
    assert report.memory, "no memory samples"
    assert report.rss_growth < 2 * 2**20     # bytes over the second half; measured ~0


def test_results_are_written_as_it_goes(report):
    assert report.csv_growing
    assert report.csv_bytes > 100 * report.rows
