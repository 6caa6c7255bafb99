"""The master refuses a bad scenario before anything runs, saying which and what is allowed;
its hooks see every call and every exchange, and a failure mid-run keeps the rows so far.

"Before anything runs" is checked by replacing the master's door to the FMUs
(``cosim.engine.master.CheckedFMU``) with one that fails the test if it is ever
called: the scenario must be refused from the modelDescription.xml alone.
"""
from __future__ import annotations

import numpy as np
import pytest

import cosim.engine.master as master
from system import scenarios
from cosim.engine.fmu import CosimError
from cosim.engine.hooks import MASTER
from cosim.engine.master import simulate
from cosim.engine.validation import ScenarioError, unknown_name, validate_scenario
from system.scenario import Scenario
from system.wiring import CONNECTIONS, ORDER, blocks


@pytest.fixture
def no_fmu(monkeypatch):
    """Fail if the master instantiates any FMU."""
    calls = []

    def forbidden(*args, **kwargs):
        calls.append(args)
        raise AssertionError("an FMU was instantiated before the scenario was validated")

    monkeypatch.setattr(master, "CheckedFMU", forbidden)
    return calls


def refused(scenario, fmu_dir, tmp_path):
    csv = tmp_path / "out.csv"
    with pytest.raises(ScenarioError) as err:
        simulate(scenario, fmu_dir, csv=csv)
    assert not csv.exists(), "nothing may be written for a refused scenario"
    return str(err.value), err.value.problems


def test_unknown_parameter_name_lists_close_matches_and_allowed(fmu_dir, tmp_path, no_fmu):
    msg, problems = refused(Scenario("typo", 1.0, parameters={"controller.e_mx": 3.0}),
                            fmu_dir, tmp_path)
    assert len(problems) == 1
    assert "'controller.e_mx'" in msg and "unknown parameter of controller" in msg
    assert "did you mean 'e_max'" in msg
    assert "allowed: " in msg and "Ts" in msg and "fc" in msg
    assert not no_fmu


def test_unknown_instance_lists_the_instances(fmu_dir, tmp_path, no_fmu):
    msg, _ = refused(Scenario("typo", 1.0, parameters={"plnat.m": 8.0}), fmu_dir, tmp_path)
    assert "unknown instance 'plnat'" in msg and "did you mean 'plant'" in msg
    assert "controller, disturbance, plant" in msg


def test_not_instance_dot_variable(fmu_dir, tmp_path, no_fmu):
    msg, _ = refused(Scenario("bad key", 1.0, parameters={"m": 8.0}), fmu_dir, tmp_path)
    assert "'m' is not 'instance.variable'" in msg


@pytest.mark.parametrize("key, value, needs", [
    ("plant.m", "8", "Real and needs a finite number"),
    ("plant.m", float("nan"), "Real and needs a finite number"),
    ("plant.m", True, "Real and needs a finite number"),
    ("controller.integral", 1.0, "Integer and needs an int"),
    ("controller.delay_steps", "1", "Integer and needs an int"),
])
def test_value_of_the_wrong_type(fmu_dir, tmp_path, no_fmu, key, value, needs):
    msg, _ = refused(Scenario("type", 1.0, parameters={key: value}), fmu_dir, tmp_path)
    assert f"{key} = {value!r}" in msg and "wrong type" in msg and needs in msg


def test_inputs_are_checked_too(fmu_dir, tmp_path, no_fmu):
    msg, problems = refused(Scenario("inputs", 1.0, inputs={
        "controller.mdoe": 2,                                   # misspelt
        "plant.e1": 3.0,                                        # driven by the controller
        "controller.z_ref": [(0.0, 5e-3), (0.5, "7 mm")],       # wrong type in a schedule
        "controller.mode": 1.5,                                 # Integer
    }), fmu_dir, tmp_path)
    assert len(problems) == 4
    assert "unknown input of controller 'mdoe'; did you mean 'mode'?" in msg
    assert "(allowed: mode, z_ref)" in msg
    assert "'plant.e1' is driven by controller.e1" in msg
    assert "controller.z_ref = '7 mm' (str): wrong type" in msg
    assert "controller.mode = 1.5 (float): wrong type" in msg


def test_causality_mixups_say_where_it_belongs(fmu_dir, tmp_path, no_fmu):
    msg, _ = refused(Scenario("causality", 1.0, parameters={"controller.mode": 2, "plant.gap1": 1e-3}),
                     fmu_dir, tmp_path)
    assert "'controller.mode' is an input, not a parameter (put it in the scenario's inputs)" in msg
    assert "'plant.gap1' is an output, not a parameter" in msg


def test_times_order_and_step(fmu_dir, tmp_path, no_fmu):
    msg, problems = refused(Scenario("timing", float("inf"), order="gauss", step=6e-3),
                            fmu_dir, tmp_path)
    assert "order 'gauss': allowed 'gauss-seidel' or 'jacobi'" in msg
    assert "stop_time = inf: must be a finite number" in msg
    assert ("step = 0.006 s is not served by the controller: with Ts = 0.001 s it serves steps "
            "from 0.0001 s to 0.005 s") in msg
    msg, _ = refused(Scenario("backwards", 1.0, start_time=2.0), fmu_dir, tmp_path)
    assert "is before start_time" in msg


def test_all_problems_are_reported_at_once(fmu_dir, tmp_path, no_fmu):
    _, problems = refused(Scenario("many", 1.0, parameters={"plant.mm": 1.0, "plant.R": "x",
                                                            "controller.Ts": None}),
                          fmu_dir, tmp_path)
    assert len(problems) == 3


def test_missing_fmus(tmp_path, no_fmu):
    with pytest.raises(ScenarioError, match="no FMU .*MaglevPlant.fmu"):
        validate_scenario(scenarios.fig19a(), tmp_path)


def test_the_papers_scenarios_pass(fmu_dir):
    for sc in (scenarios.fig6(False), scenarios.fig6(True), scenarios.fig7(), scenarios.fig9(False),
               scenarios.fig9(True), scenarios.fig11(), scenarios.fig12(), scenarios.fig19a(),
               scenarios.fig19b(), scenarios.fig20(), scenarios.fig21()):
        validate_scenario(sc, fmu_dir)


def test_unknown_name_lists_close_matches_and_everything_allowed():
    msg = unknown_name("parameter of plant", "m_lod", ["R", "m", "m_load", "x_load"])
    assert msg.startswith("unknown parameter of plant 'm_lod'; did you mean 'm_load'")
    assert msg.endswith("(allowed: R, m, m_load, x_load)")
    assert "did you mean" not in unknown_name("input", "zzz", ["mode", "z_ref"])


def test_the_call_hook_is_told_every_call_in_order(fmu_dir):
    """50 Gauss-Seidel steps: per step doStep, get and the connections' sets in the order of
    system.wiring.ORDER, the scheduled inputs first and the row last, each with a duration."""
    calls = []
    sc = Scenario("hooked", 0.05, inputs={"controller.mode": [(0.0, 0), (0.02, 2)]})
    plain = simulate(sc, fmu_dir)
    r = simulate(sc, fmu_dir, call_hook=lambda *c: calls.append(c))
    for name in plain.data.dtype.names:                 # the hook changes nothing
        assert np.array_equal(plain[name], r[name]), name
    assert all(seconds >= 0.0 for *_, seconds in calls)
    starts = [k for k, c in enumerate(calls) if c[:2] == (MASTER, "initialise")]
    assert len(starts) == 1
    step_calls = calls[starts[0] + 1:]
    ends = [k for k, c in enumerate(step_calls) if c[:2] == (MASTER, "step")]
    assert len(ends) == r.steps == 50
    feeds = {src: [dst for s, dst, _ in blocks() if s == src] for src in ORDER}
    expected = [(MASTER, "inputs")]
    for inst in ORDER:
        expected += [(inst, "fmi2DoStep"), (inst, "fmi2GetReal")] + [(d, "fmi2SetReal") for d in feeds[inst]]
    expected += [("controller", "fmi2GetInteger"), ("plant", "fmi2GetInteger"), (MASTER, "record"), (MASTER, "step")]
    previous = -1
    for k, end in enumerate(ends):
        step = [c[:2] for c in step_calls[previous + 1:end + 1]]
        previous = end
        if k == 20:      # the mode changes at t = 0.02 s: its set, told before the stage around it
            assert step[0] == ("controller", "set")
            del step[0]
        assert step == expected, k
        assert step_calls[end][2] == pytest.approx(k * 1e-3)


def test_the_exchange_hook_changes_what_the_destination_gets_only(fmu_dir):
    """A constant +1 mm on every gap the controller is sent: the plant's recorded gaps stay its own,
    the controller regulates the gaps it sees, so the magnet settles 1 mm closer to the track."""
    seen = set()

    def offset(t, src, dst, names, values):
        seen.add((src, dst, names))
        if (src, dst) == ("plant", "controller"):
            values[:4] += 1e-3

    r = simulate(Scenario("offset", 1.5), fmu_dir, exchange_hook=offset)
    assert seen == {(s, d, tuple(p[1] for p in pairs)) for s, d, pairs in blocks()}
    assert len(CONNECTIONS) == sum(len(n) for *_, n in seen)
    z0 = 5.49e-3
    assert r["plant.z"][-1] == pytest.approx(z0 - 1e-3, abs=2e-6)
    for k in range(1, 5):
        assert r[f"plant.gap{k}"][-1] == pytest.approx(r["plant.z"][-1], abs=2e-6)


def test_a_failure_mid_run_keeps_the_rows_so_far(fmu_dir, tmp_path):
    """NaN gaps from t = 10.5 ms on: the controller discards its step at 11 ms; the CosimError names
    it and carries the partial Result, whose rows (also in the CSV) end at the last good step."""
    def nan_gaps(t, src, dst, names, values):
        if src == "plant" and t >= 0.0105:
            values[:] = float("nan")

    csv = tmp_path / "nan.csv"
    with pytest.raises(CosimError) as err:
        simulate(Scenario("nan", 0.05), fmu_dir, csv=csv, exchange_hook=nan_gaps)
    e = err.value
    assert (e.fmu, e.call) == ("controller", "fmi2DoStep") and e.time == pytest.approx(0.011)
    assert e.result.steps == 11 and len(e.result.data) == 12
    assert e.result.data["time"][-1] == pytest.approx(0.011)
    assert len(csv.read_text().splitlines()) == 1 + 12


def test_gap_noise_and_its_seed_are_checked(fmu_dir, tmp_path, no_fmu):
    for kw, needs in (({"gap_noise": -1e-6}, "gap_noise"), ({"gap_noise": float("nan")}, "gap_noise"),
                      ({"noise_seed": -1}, "noise_seed"), ({"noise_seed": 1.5}, "noise_seed")):
        msg, _ = refused(Scenario("x", 0.01, **kw), fmu_dir, tmp_path)
        assert needs in msg


def test_the_scenarios_gap_noise_reaches_the_controller_only_and_is_seeded(fmu_dir):
    """Scenario.gap_noise: the master adds seeded white noise to the gaps the plant sends the
    controller (as cosim.engine.hooks.GapNoise); the same seed gives the same run, another seed
    another; the recorded gaps are the plant's own, and an exchange hook given besides sees the
    noisy values."""
    import dataclasses
    sc = dataclasses.replace(scenarios.fig11(), stop_time=0.2)
    seen = []

    def hook(t, src, dst, names, values):
        if (src, dst) == ("plant", "controller"):
            seen.append(np.array(values[:4]))

    noisy = dataclasses.replace(sc, gap_noise=30e-6, noise_seed=3)
    a = simulate(noisy, fmu_dir, exchange_hook=hook)
    sent = np.array(seen)
    b = simulate(noisy, fmu_dir)
    c = simulate(dataclasses.replace(noisy, noise_seed=4), fmu_dir)
    gaps = [f"plant.gap{k}" for k in range(1, 5)]
    recorded = np.stack([a[g] for g in gaps], axis=1)
    assert all(np.array_equal(a[g], b[g]) for g in gaps)
    assert not np.array_equal(a["plant.gap1"], c["plant.gap1"])
    # what the controller got is the plant's recorded gap plus noise of about 30 um rms
    n = min(len(sent), len(recorded))
    dev = sent[:n] - recorded[:n]
    assert 20e-6 < dev.std() < 40e-6 and abs(dev.mean()) < 5e-6
