"""Figs. 13/14: co-simulated FMUs against the linear closed loop of maglev.analysis.

A handful of frequencies only (about 25 s of simulated time); ``cosim.paper.bode.fig13`` and ``fig14``
measure more.
"""
from __future__ import annotations

import csv

import numpy as np
import pytest

from cosim.paper import bode
from maglev.analysis import closed_loop, db
from maglev.controller import MaglevController
from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER

#: A reduced Fig. 13: a quasi-static point and one near the gap loop's corner for every mode.
FREQS = {GAP_LENGTH: (0.2, 2.0), ZERO_POWER: (0.2, 2.0), SEMI_ZERO_POWER: (0.2, 2.0)}


@pytest.fixture(scope="module")
def small_fig13(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("bode")
    outcome = bode.bode_figure("fig13", bode.FC_FIG13, FREQS, fmu_dir, out)
    points = [bode.measure(fmu_dir, bode.plan(m, f, bode.FC_FIG13)) for m, fs in FREQS.items()
              for f in fs]                    # the runs of the figure, remembered
    return outcome, points, out


def _agree(p: bode.Point):
    assert p.in_cell, "the run left the gain-schedule cell: not small-signal"
    assert np.all(np.abs(p.error_db) <= bode.TOL_DB), (bode.MODES[p.mode], p.f, p.error_db)
    assert np.all(np.abs(p.error_deg) <= bode.TOL_DEG), (bode.MODES[p.mode], p.f, p.error_deg)


def _cell_share(p: bode.Point, loop) -> float:
    """The larger share of the gain-schedule cell's room [-] (gap or current) that the run's
    co-simulated excursion over the fit window used, beyond the start's offset from the cell centre."""
    og, oi = abs(loop.gap0 - loop.g_op), abs(loop.i0 - loop.i_op)
    return max((p.gap_excursion - og) / (p.gap_room - og), (p.current_excursion - oi) / (p.current_room - oi))


@pytest.mark.slow
def test_points_agree_with_linear_loop(small_fig13):
    _, points, _ = small_fig13
    assert len(points) == sum(len(v) for v in FREQS.values())
    for p in points:
        _agree(p)
        # The amplitude is the largest the small-signal condition allows: the plan sizes it on the
        # linear loop so that the whole run (start-up included) uses CELL_MARGIN of the cell's room,
        # rounded to two digits (up to 5 % more). The co-simulated fit window must stay within that
        # (+5 %); and unless F_MAX limits it, must use at least 80 % of it (measured: 91 % to 99 %;
        # the rest is the start-up transient before the window).
        loop = bode.plan(p.mode, p.f, bode.FC_FIG13).loop
        share = _cell_share(p, loop)
        assert share <= 1.05 * bode.CELL_MARGIN, (bode.MODES[p.mode], p.f, share)
        assert p.F_amp == bode.F_MAX or share >= 0.8 * bode.CELL_MARGIN, (bode.MODES[p.mode], p.f, share)


@pytest.mark.slow
def test_outcome_files_and_findings(small_fig13):
    outcome, points, out = small_fig13
    assert outcome.name == "fig13"
    assert [p.name for p in outcome.figures] == ["fig13.png"]
    assert outcome.figures[0].stat().st_size > 10_000
    with open(out / "fig13_curves.csv") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 1 + len(bode.CURVE_F) and len(rows[0]) == 1 + 3 * 4
    with open(out / "fig13_points.csv") as fh:
        assert len(list(csv.reader(fh))) == 1 + len(points)
    bad = [f for f in outcome.findings if not f.ok]
    assert not bad, "\n".join(f"{f.claim}: {f.measured}" for f in bad)
    assert outcome.metrics["max_error_dB"] <= bode.TOL_DB
    assert outcome.metrics["max_error_deg"] <= bode.TOL_DEG


@pytest.mark.slow
def test_measured_ordering_of_the_paper(small_fig13):
    """Measured at 0.2 Hz (below fc = 0.5 Hz): the gap of semi-zero-power control lies between
    gap-length's and zero-power's, and so does its current; at 2 Hz (above fc) its gap approaches
    gap-length's: the share of the zero-power gap it keeps drops."""
    _, points, _ = small_fig13
    by = {(p.mode, p.f): p.measured for p in points}
    for f in (0.2, 2.0):
        g = {m: abs(by[m, f][0]) for m in FREQS}
        assert g[GAP_LENGTH] < g[SEMI_ZERO_POWER] < g[ZERO_POWER]
    i = {m: abs(by[m, 0.2][1]) for m in FREQS}
    assert i[ZERO_POWER] < i[SEMI_ZERO_POWER] < i[GAP_LENGTH]
    share = {f: abs(by[SEMI_ZERO_POWER, f][0]) / abs(by[ZERO_POWER, f][0]) for f in (0.2, 2.0)}
    assert share[2.0] < share[0.2]


@pytest.mark.slow
def test_fig14_slow_filter_point(fmu_dir):
    """fc = 0.1 Hz: the filter's slow start-up (time constant 1.6 s) does not bias the fit."""
    p = bode.measure(fmu_dir, bode.plan(SEMI_ZERO_POWER, 0.5, bode.FC_FIG14))
    _agree(p)
    # and the point is fc's, not Fig. 13's: at 0.5 Hz the two filters give gaps 8 dB apart
    other = closed_loop(SEMI_ZERO_POWER, bode.FC_FIG13).frequency_response([0.5])[:, 0]
    assert abs(db(p.measured[0]) - db(other[0])) > 4.0 * bode.TOL_DB


def test_overrides_reach_scenario_and_model():
    """An override is applied to the scenario and to the linear loop the points are compared with."""
    ov = {"controller.tau": 0.08}
    pl = bode.plan(SEMI_ZERO_POWER, 2.0, 0.5, ov)
    assert pl.scenario.parameters["controller.tau"] == 0.08
    assert pl.scenario.inputs["controller.mode"] == SEMI_ZERO_POWER
    ref = closed_loop(SEMI_ZERO_POWER, controller=MaglevController(tau=0.08, fc=0.5))
    assert np.allclose(pl.loop.frequency_response([2.0]), ref.frequency_response([2.0]), rtol=1e-12)
    # a slower loop settles later
    assert pl.settle > bode.plan(SEMI_ZERO_POWER, 2.0, 0.5).settle
    sc = bode.scenario(GAP_LENGTH, 1.0, 0.5, {"controller.z_ref": 6e-3, "plant.m": 7.0})
    assert sc.inputs["controller.z_ref"] == 6e-3 and sc.parameters["plant.m"] == 7.0


def test_overrides_routed_by_the_experiments_rule():
    """A Bode point routes its overrides by the experiments' one rule (cosim.paper.overrides):
    inputs, run settings and parameters as any experiment does, the same errors for a bad name;
    only the duration, planned from the frequency, cannot be set."""
    from cosim.engine.validation import ScenarioError
    from cosim.paper.overrides import apply_overrides
    ov = {"controller.mode": 1, "controller.z_ref": 6e-3, "plant.m": 7.0, "scenario.order": "jacobi",
          "scenario.step": 1e-3}
    sc = bode.scenario(GAP_LENGTH, 1.0, 0.5, ov)
    ref = apply_overrides(bode.scenario(GAP_LENGTH, 1.0, 0.5), ov, inputs=("controller.z_ref",))
    assert sc == ref
    assert sc.inputs == {"controller.mode": 1, "controller.z_ref": 6e-3}
    assert sc.parameters["plant.m"] == 7.0 and sc.order == "jacobi" and sc.step == 1e-3
    # zero-power has no scheduled gap command: an override of it still goes to the inputs
    assert bode.scenario(ZERO_POWER, 1.0, 0.5, {"controller.z_ref": 6e-3}).inputs["controller.z_ref"] == 6e-3
    with pytest.raises(ScenarioError, match="instance"):
        bode.scenario(GAP_LENGTH, 1.0, 0.5, {"ctrl.fc": 1})
    for key in ("scenario.stop_time", "scenario.stoptime"):
        with pytest.raises(ValueError, match="planned from its frequency"):
            bode.scenario(GAP_LENGTH, 1.0, 0.5, {key: 3.0})


@pytest.mark.slow
def test_override_cosimulated(fmu_dir):
    """With tau = 0.08 s the FMUs follow the loop designed with it, not the default one."""
    pl = bode.plan(GAP_LENGTH, 2.0, 0.5, {"controller.tau": 0.08})
    p = bode.measure(fmu_dir, pl)
    _agree(p)
    default = closed_loop(GAP_LENGTH).frequency_response([2.0])[:, 0]
    assert abs(db(p.measured[0]) - db(default[0])) > 2.0 * bode.TOL_DB


def test_the_points_remembered_are_bounded(monkeypatch):
    """A long-lived process (the tuning page's server) keeps at most CACHE_SIZE points."""
    monkeypatch.setattr(bode, "_CACHE", {})
    monkeypatch.setattr(bode, "CACHE_SIZE", 3)
    for k in range(5):
        bode._remember(("key", k), k)
    assert list(bode._CACHE) == [("key", 2), ("key", 3), ("key", 4)]
