"""MaglevSystem.ssp: valid SSP 1.0, the wiring of system/wiring.py, the demo experiment's settings,
and fmpy.ssp.simulate_ssp running it to the result of the project's master.

What fmpy.ssp (0.3.32) honours is checked here, not assumed:

- it ignores the file's parameter bindings and applies only its parameter_set argument;
- start values baked into a copy's modelDescription.xml do nothing (pythonfmu takes them from
  the Python slave), so the parameter set is the only way in;
- it steps Jacobi (the controller's voltages act one sample late: its default delay_steps,
  -1 = auto, finds that, so the file's settings leave it) and its rows are shifted: time = the
  start of the step, values = its end;
- it starts every connector at 0: the controller's first sample is gaps = 0 (the magnet
  touching the track) and currents = 0; the controller takes that for no measurement and
  waits (before it did, that sent the real magnet to the track, where its permanent magnets
  held it). ``build_fmu.ssp.simulate`` primes the connectors from the FMUs
  (what a master's initial exchange does) and then matches cosim.engine.master to the bit.
"""
from __future__ import annotations

import re
import zipfile
from unittest import mock

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.ssp import simulation as fmpy_ssp
from fmpy.ssp.ssd import read_ssd

from build_fmu import ssp
from build_fmu.ssp import SSP_NAME, experiment, split_settings, ssv_resource
from system import scenarios
from maglev.magnet import zero_power_gap
from maglev.parameters import G, MagnetParameters
from maglev.timing import GAUSS_SEIDEL, JACOBI
from build_fmu.native import find_compiler
from system.wiring import CONNECTIONS, NATIVE_SUFFIX, ORDER, FmuSet, fmu_paths
from system_runs import assert_same, master_run
from host_table import check


@pytest.fixture(scope="module", params=["pythonfmu", "native"])
def fmu_set(request, fmu_dir):
    """Each FMU set the build makes an SSP of: the pythonfmu FMUs (MaglevSystem.ssp) and the
    native ones (MaglevSystemC.ssp)."""
    if request.param == "native" and find_compiler() is None:
        pytest.skip("no C compiler: no native FMUs")
    return FmuSet(fmu_dir, request.param)


@pytest.fixture(scope="module")
def ssp_path(fmu_set):
    path = fmu_set / f"{ssp.system_name(fmu_set.native)}.ssp"
    assert path.exists(), f"build_fmu.build() writes {path.name} beside the FMUs"
    return path


def test_ssp_validates_and_holds_the_system(ssp_path, fmu_set):
    """The set's own FMUs under their own names (MaglevPlantC.fmu ... in MaglevSystemC.ssp), made
    from the set, not a copy of the other SSP."""
    ssd = read_ssd(str(ssp_path), validate=True)
    assert ssd.version == "1.0"
    assert ssd.name == ssd.system.name == ssp_path.stem
    comps = [e for e in ssd.system.elements]
    assert [c.name for c in comps] == list(ORDER)
    paths = fmu_paths(fmu_set)
    assert {c.name: c.source for c in comps} == {i: f"resources/{p.name}" for i, p in paths.items()}
    conns = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert conns == set(CONNECTIONS)
    # every connection's connectors exist, with the FMU variable's causality as kind
    with zipfile.ZipFile(ssp_path) as z:
        for c in comps:
            md = read_model_description(z.open(c.source))
            causality = {v.name: v.causality for v in md.modelVariables}
            for conn in c.connectors:
                assert causality[conn.name] == conn.kind, (c.name, conn.name)
            # the FMUs inside are the ones built, unchanged
            assert z.read(c.source) == paths[c.name].read_bytes()
            assert md.coSimulation.modelIdentifier == paths[c.name].stem
            assert md.coSimulation.modelIdentifier.endswith(NATIVE_SUFFIX) == bool(fmu_set.native)
        names = set(z.namelist())
    assert names == {"SystemStructure.ssd", *(ssv_resource(i) for i in ("controller", "disturbance")),
                     *(f"resources/{p.name}" for p in paths.values())}
    # no unconnected input has a connector: fmpy would hold it at 0 (mode 0 = gap-length control)
    connected = {(d, dv) for _, _, d, dv in CONNECTIONS}
    for c in comps:
        for conn in c.connectors:
            if conn.kind == "input":
                assert (c.name, conn.name) in connected


def test_parameter_bindings_are_the_demo_experiment(ssp_path):
    """The settings are bound per component (libcosim reads no system-level binding), each
    component's from its own .ssv, named by the variable alone."""
    demo = scenarios.DEMO()
    ssd = read_ssd(str(ssp_path), validate=True)
    assert ssd.system.parameterBindings == []
    values = {}
    for element in ssd.system.elements:
        for binding in element.parameterBindings:
            assert binding.source == ssv_resource(element.name)
            (pset,) = binding.parameterValues
            values.update({f"{element.name}.{p.name}": (p.type, p.value) for p in pset.parameters})
    expected, schedules = split_settings(experiment())
    assert not schedules
    # the demo's own settings and nothing else: delay_steps stays the controller's default (auto)
    assert set(expected) == set(demo.parameters) | set(demo.inputs)
    for name, value in expected.items():
        typ, text = values[name]
        assert (float(text) if typ == "Real" else int(text)) == value, name
    de = ssp.default_experiment(ssp_path)
    assert de == {"startTime": demo.start_time, "stopTime": demo.stop_time, "stepSize": 1e-3, "order": JACOBI}


def test_simulate_ssp_honours_only_its_parameter_set_argument(ssp_path):
    """fmpy.ssp ignores the bindings in the file: without parameter_set nothing but connectors is set."""
    calls = []
    real_set_value = fmpy_ssp.set_value

    def spy(component, name, value):
        calls.append((component.name, name))
        return real_set_value(component, name, value)

    connector_inputs = {(c.name, k.name) for c in read_ssd(str(ssp_path)).system.elements
                        for k in c.connectors if k.kind == "input"}
    with mock.patch.object(fmpy_ssp, "set_value", spy):
        fmpy_ssp.simulate_ssp(str(ssp_path), stop_time=0.0015, step_size=1e-3)
    assert set(calls) == connector_inputs               # the bindings were not applied
    calls.clear()
    with mock.patch.object(fmpy_ssp, "set_value", spy):
        fmpy_ssp.simulate_ssp(str(ssp_path), stop_time=0.0015, step_size=1e-3,
                              parameter_set=ssp.parameter_set(ssp_path))
    expected = {tuple(n.split(".", 1)) for n in split_settings(experiment())[0]}
    assert set(calls) - connector_inputs == expected    # the parameter set was


def test_start_values_baked_into_model_description_do_nothing(fmu_dir, tmp_path):
    """The other conceivable workaround: pythonfmu slaves take their start values from Python."""
    src = fmu_dir / "MaglevController.fmu"
    baked = tmp_path / "MaglevController.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(baked, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                text = re.sub(r'(name="mode" [^>]*>\s*<Integer start=")0"', r'\g<1>2"', text)
                text = re.sub(r'(name="fc" [^>]*>\s*<Real start=")[^"]*"', r'\g<1>0.25"', text)
                data = text.encode()
            zout.writestr(info, data)
    md = read_model_description(str(baked))
    v = {x.name: x for x in md.modelVariables}
    assert (v["mode"].start, v["fc"].start) == ("2", "0.25")
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(baked)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="baked")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        assert fmu.getInteger([v["mode"].valueReference]) == [0]
        assert fmu.getReal([v["fc"].valueReference]) == [0.5]
        fmu.terminate()
    finally:
        fmu.freeInstance()


@pytest.mark.slow
def test_simulate_ssp_matches_the_master(ssp_path, fmu_set):
    """The whole demo experiment: fmpy.ssp (parameter set, step and stop time from the file,
    connectors primed) against cosim.engine.master on the same FMU set in Jacobi order, the
    controller's delay_steps at its default (auto) in both."""
    res = ssp.simulate(ssp_path)
    ref = master_run(fmu_set, JACOBI).data
    h = ssp.default_experiment(ssp_path)["stepSize"]
    # fmpy's row k holds the values at the end of step k: the master's row k + 1
    assert len(res) == len(ref) - 1
    assert np.allclose(res["time"] + h, ref["time"][1:], rtol=0, atol=1e-9)
    assert_same(res, ref[1:])
    assert np.array_equal(res["plant.contact"], ref["plant.contact"][1:])
    # and the experiment's outcome: levitating, the 20 N carried by the permanent magnets
    assert not res["plant.contact"].any()
    P, F = MagnetParameters(), scenarios.DEMO().parameters["disturbance.F_step"]
    assert abs(res["plant.z"][-1] - zero_power_gap(P, P.m * G + F)) < 0.02e-3
    assert max(abs(res[f"plant.i{k}"][-1]) for k in range(1, 5)) < 0.05
    check(f"fmpy.ssp/{ssp_path.stem}", "levitates", gap=float(res["plant.z"][-1]))


def test_fmpy_zero_start_is_waited_out_by_the_controller(ssp_path):
    """Plain simulate_ssp: every connector starts at 0, so the controller's first sample is a gap
    of 0 at every pole and no current. It takes that for no measurement (unconnected inputs),
    holds zero voltage and starts its observers at the first real sample; it levitates as with
    primed connectors (the master's initial exchange). Before the controller waited, it started
    its observers at the track, read the next sample's 5.49 mm as a fall at 5 m/s and drove the
    magnet onto the track within 25 ms."""
    stop = 0.3
    bad = ssp.simulate(ssp_path, stop_time=stop, prime_connectors=False)
    good = ssp.simulate(ssp_path, stop_time=stop)
    # after its first (zero) sample the controller has not started: zero voltage
    assert max(abs(bad[f"controller.e{k}"][0]) for k in range(1, 5)) == 0.0
    assert abs(good["controller.z_hat"][0] - 5.49e-3) < 0.01e-3
    assert abs(bad["controller.z_hat"][1] - 5.49e-3) < 0.01e-3
    for run in (bad, good):
        assert not run["plant.contact"].any()
        assert np.abs(run["plant.z"] - 5.49e-3).max() < 0.05e-3


def test_time_varying_inputs_become_system_input_connectors(fmu_dir, tmp_path):
    """A schedule (fig19a's z_ref step) cannot be a parameter: it is a system input connector."""
    scenario = experiment(scenarios.fig19a())
    path = ssp.write_ssp(fmu_dir, tmp_path / "fig19a.ssp", scenario)
    ssd = read_ssd(str(path), validate=True)
    assert [(c.name, c.kind) for c in ssd.system.connectors] == [("controller_z_ref", "input")]
    assert ("controller", "z_ref") in {(e.name, c.name) for e in ssd.system.elements for c in e.connectors}
    inputs = ssp.scheduled_inputs(scenario)
    assert inputs["controller_z_ref"](0.0) == 5e-3 and inputs["controller_z_ref"](1.0) == 7e-3
    res = ssp.simulate(path, stop_time=0.005, input=inputs)
    assert np.allclose(res["controller_z_ref"], 5e-3) and np.allclose(res["controller.z_ref"], 5e-3)
    assert not res["plant.contact"].any()


def _levitates(data):
    """No contact; at the end the gap at the zero-power gap for m g + 20 N, the current gone."""
    P, F = MagnetParameters(), scenarios.DEMO().parameters["disturbance.F_step"]
    assert not data["plant.contact"].any()
    assert abs(data["plant.z"][-1] - zero_power_gap(P, P.m * G + F)) < 0.02e-3
    assert max(abs(data[f"plant.i{k}"][-1]) for k in range(1, 5)) < 0.05
    return float(data["plant.z"][-1])


@pytest.mark.slow
@pytest.mark.parametrize("order", [GAUSS_SEIDEL, JACOBI])
def test_the_files_settings_levitate_under_either_master_order(ssp_path, fmu_set, order):
    """The SSP's settings (and the container's: tests/test_container.py checks they are the
    same) in the master stepping Gauss-Seidel and Jacobi: both levitate, because they leave
    delay_steps at the controller's default, auto. fmpy.ssp, fmpy's container, libcosim and
    OMSimulator step Jacobi; the master and fmucontainer's -sequential container step
    Gauss-Seidel."""
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp_path), validate=True)
    settings = {f"{e.name}.{p.name}": float(p.value) for e in ssd.system.elements
                for b in e.parameterBindings for ps in b.parameterValues for p in ps.parameters}
    assert "controller.delay_steps" not in settings
    assert settings == {k: float(v) for k, v in split_settings(experiment())[0].items()}
    z = _levitates(master_run(fmu_set, order).data)
    check(f"master/{ssp_path.stem}-{order}", "levitates", gap=z)


@pytest.mark.parametrize("order", [GAUSS_SEIDEL, JACOBI])
def test_the_old_setting_delay_steps_1_loses_the_magnet_under_gauss_seidel(fmu_set, order):
    """What the files shipped before: delay_steps = 1 is a design for Jacobi only; under
    Gauss-Seidel the magnet is lost within 0.1 s (it hits the track or the current runs away),
    under Jacobi it levitates."""
    import dataclasses

    from cosim.engine.master import simulate

    sc = experiment(order=order)
    sc = dataclasses.replace(sc, stop_time=0.3, parameters={**sc.parameters, "controller.delay_steps": 1})
    data = simulate(sc, fmu_set).data
    lost = data["plant.contact"].any() or np.abs(data["plant.z"] - 5.49e-3).max() > 0.5e-3
    if order == GAUSS_SEIDEL:
        first = np.argmax((data["plant.contact"] > 0) | (np.abs(data["plant.z"] - 5.49e-3) > 0.5e-3))
        assert lost and data["time"][first] < 0.1, "delay_steps = 1 under Gauss-Seidel held the magnet"
    else:
        assert not lost
