"""The pythonfmu FMUs in the project's master with no timing setting (issue 10, items 1 and 2).

Through FMI (``cosim.engine.master.simulate``): the paper's Fig. 19 experiment (a 5 -> 7 mm
command step, a 1 kg payload) under a Jacobi master with the controller's defaults
(delay_steps auto) and at a communication step of 2 ms, judged by the experiment's own findings
(overshoot under 10 %, steady errors under 1 um, the current the force law needs); a step beyond
the served range refused by the controller FMU with the message naming Ts and the steps served;
an explicit delay_steps = 1 under Gauss-Seidel logged as a warning before the magnet touches.

Before issue 10: under Jacobi the default delay_steps = 0 kept the magnet with a larger overshoot
(and 20.6 % in zero-power), a 2 ms step ran two samples with the inputs held and the magnet fell,
and a mismatch was never logged.
"""
from __future__ import annotations

import dataclasses
from unittest import mock

import numpy as np
import pytest

from cosim.engine.fmu import CosimError
from cosim.engine.master import simulate
from cosim.engine.validation import ScenarioError
from cosim.paper import experiments
from maglev.timing import GAUSS_SEIDEL, JACOBI
from system import scenarios

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("changes", [{"scenario.order": JACOBI}, {"scenario.step": 2e-3},
                                     {"scenario.order": JACOBI, "scenario.step": 2e-3}],
                         ids=["jacobi", "h=2ms", "jacobi-h=2ms"])
def test_fig19_claims_hold_with_no_delay_setting(fmu_dir, tmp_path, changes):
    """The experiment's findings all hold; under Jacobi the run is the matched design's
    (delay_steps = 1) once the controller has found the delay (in the start's first samples):
    the overshoot equal to 1e-4 (the old default, delay 0, gave 3.0 % against 6.8 %)."""
    out = experiments.fig19(fmu_dir, tmp_path / "auto", changes)
    failed = [f"{f.claim}: {f.measured}" for f in out.findings if not f.ok]
    assert not failed, failed
    assert out.metrics["overshoot"] < experiments.MAX_OVERSHOOT
    if changes.get("scenario.order") == JACOBI:
        matched = experiments.fig19(fmu_dir, tmp_path / "matched",
                                    {**changes, "controller.delay_steps": 1})
        assert abs(out.metrics["overshoot"] - matched.metrics["overshoot"]) < 1e-4


def test_a_step_beyond_the_served_range_is_refused_with_the_reason(fmu_dir):
    """The master's check refuses the scenario before it runs; past that check (a host of its
    own), the controller FMU refuses its first doStep with the message."""
    sc = dataclasses.replace(scenarios.fig19a(), stop_time=0.1, step=6e-3)
    with pytest.raises(ScenarioError, match="step = 0.006 s is not served by the controller"):
        simulate(sc, fmu_dir, keep=False)
    with mock.patch("cosim.engine.master.validate_scenario"), pytest.raises(CosimError) as err:
        simulate(sc, fmu_dir, keep=False)
    e = err.value
    assert e.fmu == "controller" and e.time == pytest.approx(0.0)
    assert any("step size 0.006 s is not served" in line and "Ts = 0.001 s" in line
               and "from 0.0001 s to 0.005 s" in line for line in e.log), e.log


def test_a_contradicted_delay_setting_is_logged_before_contact(fmu_dir):
    sc = dataclasses.replace(scenarios.fig19b(), stop_time=0.3, order=GAUSS_SEIDEL)
    sc.parameters["controller.delay_steps"] = 1
    res = simulate(sc, fmu_dir)
    contact = res["plant.contact"]
    assert contact.max() > 0, "delay_steps = 1 under Gauss-Seidel loses the magnet (the premise)"
    t_contact = float(res["time"][np.argmax(contact > 0)])
    warnings = [line for line in res.logs["controller"] if "timing:" in line]
    assert warnings, res.logs["controller"][-5:]
    t_warn = float(warnings[0].split("t = ")[1].split(" s:")[0])
    assert t_warn < t_contact - 0.01 and "delay_steps = 1;" in warnings[0]
