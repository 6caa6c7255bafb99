"""MaglevClosedLoop.fmu: the closed loop as one container FMU (fmpy.container_fmu), run by
fmpy.simulate_fmu to the result of the project's master.

The container steps its components Jacobi-like (all doStep with the inputs of the last
exchange, then every connection copied); its controller.delay_steps is the controller's
default, -1 (auto), which finds the one-sample delay from the measurements, so the same
defaults serve a Gauss-Seidel host (tests/test_ssp.py runs them in both orders). The
reference is cosim.engine.master in Jacobi order with the same defaults: they agree to the
bit. How far that is from the Gauss-Seidel run (the voltages act without delay) is measured
and bounded too.
"""
from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from build_fmu.container import model_name
from build_fmu.native import find_compiler
from build_fmu.ssp import experiment, split_settings
from system import scenarios
from maglev.magnet import zero_power_gap
from maglev.parameters import G, MagnetParameters
from maglev.timing import GAUSS_SEIDEL, JACOBI
from system.wiring import CONNECTIONS, ORDER, FmuSet, fmu_paths
from system_runs import assert_same, master_run, max_differences
from host_table import check


def fmu_set_name(fmu_set) -> str:
    return model_name(fmu_set.native)


@pytest.fixture(scope="module", params=["pythonfmu", "native"])
def fmu_set(request, fmu_dir):
    """Each FMU set the build makes a container of: the pythonfmu FMUs (MaglevClosedLoop.fmu)
    and the native ones (MaglevClosedLoopC.fmu)."""
    if request.param == "native" and find_compiler() is None:
        pytest.skip("no C compiler: no native FMUs")
    return FmuSet(fmu_dir, request.param)


@pytest.fixture(scope="module")
def container(fmu_set):
    path = fmu_set / f"{model_name(fmu_set.native)}.fmu"
    assert path.exists(), f"build_fmu.build() writes {path.name} beside the FMUs"
    return path


@pytest.fixture(scope="module")
def container_run(container):
    """The container's default experiment, as any fmpy user runs it (doStep of 8 ms = 8 samples)."""
    return simulate_fmu(str(container))


def _aligned(res, ref):
    """Rows of the master's result at the container's output times."""
    h = ref["time"][1] - ref["time"][0]
    idx = np.rint((res["time"] - ref["time"][0]) / h).astype(int)
    assert np.allclose(ref["time"][idx], res["time"], rtol=0, atol=1e-9)
    return ref[idx]


def test_container_model_description(container, fmu_set):
    """Made from the set's own FMUs (MaglevPlantC ... inside MaglevClosedLoopC.fmu), not a copy."""
    md = read_model_description(str(container), validate=True)
    assert md.coSimulation.modelIdentifier == "container_fmu"
    assert md.modelName == container.stem
    variables = {v.name: v for v in md.modelVariables}
    assert md.modelVariables[0].name == "time" and md.modelVariables[0].valueReference == 0
    assert [v.valueReference for v in md.modelVariables] == list(range(len(md.modelVariables)))
    constants, _ = split_settings(experiment())
    connected = {(d, dv) for _, _, d, dv in CONNECTIONS}
    paths = fmu_paths(fmu_set)
    for inst, path in paths.items():
        for v in read_model_description(str(path)).modelVariables:
            full = f"{inst}.{v.name}"
            if v.causality == "input" and (inst, v.name) in connected:
                assert full not in variables
                continue
            cv = variables[full]
            assert (cv.causality, cv.type, cv.unit) == (v.causality, v.type, v.unit), full
            if v.causality == "output":
                assert cv.start is None
            else:
                want = constants.get(full, v.start)
                assert float(cv.start) == float(want), full
    # the demo experiment's settings are the defaults; delay_steps is auto, for any order
    assert variables["controller.mode"].start == str(scenarios.SEMI_ZERO_POWER)
    assert variables["controller.delay_steps"].start == "-1"
    assert "controller.delay_steps" not in constants
    demo = scenarios.DEMO()
    assert float(md.defaultExperiment.stopTime) == demo.stop_time
    assert float(md.defaultExperiment.stepSize) == 1e-3
    with zipfile.ZipFile(container) as z:
        conf = json.loads(z.read("resources/container.json"))
        names = set(z.namelist())
    assert [c["name"] for c in conf["components"]] == list(ORDER)
    assert conf["fixedStepSize"] == 1e-3 and conf["parallelDoStep"] is False
    assert {c["variableType"] for c in conf["connections"]} == {"Float64"}
    assert sum(c["size"] for c in conf["connections"]) == len(CONNECTIONS)
    for c in conf["components"]:
        path = paths[c["name"]]
        assert c["modelIdentifier"] == path.stem and c["path"] == path.stem, c
        with zipfile.ZipFile(container) as z:
            assert (z.read(f"resources/{path.stem}/modelDescription.xml")
                    == zipfile.ZipFile(path).read("modelDescription.xml"))
    assert "binaries/linux64/container_fmu.so" in names


@pytest.mark.slow
def test_container_matches_the_jacobi_master(container_run, fmu_set):
    """To the bit: the master on the same FMU set in the same (Jacobi) order."""
    ref = _aligned(container_run, master_run(fmu_set, JACOBI).data)
    assert len(container_run) > 500
    assert_same(container_run, ref)
    assert np.array_equal(container_run["plant.contact"], ref["plant.contact"])
    assert not container_run["plant.contact"].any()
    P, F = MagnetParameters(), scenarios.DEMO().parameters["disturbance.F_step"]
    assert abs(container_run["plant.z"][-1] - zero_power_gap(P, P.m * G + F)) < 0.02e-3
    check(f"fmpy/{fmu_set_name(fmu_set)}", "levitates", gap=float(container_run["plant.z"][-1]))


@pytest.mark.slow
def test_container_against_the_gauss_seidel_master(container_run, fmu_set, capsys):
    """One sample of computational delay (Jacobi; the auto delay finds it and designs for it)
    against none (Gauss-Seidel): the transient after the 20 N step differs by a fraction of a
    millimetre (measured 0.037 mm; 0.08 to 0.1 mm when the files set delay_steps = 1; a Jacobi
    run with an explicit delay_steps = 0 differs by 0.78 mm),
    the end state not at all."""
    gs = master_run(fmu_set, GAUSS_SEIDEL).data
    ref = _aligned(container_run, gs)
    d = max_differences(container_run, ref, ("plant.z", "plant.i1", "controller.Fd_hat", "controller.e1"))
    with capsys.disabled():
        print("\ncontainer (Jacobi, delay_steps auto) vs Gauss-Seidel master (auto): "
              + ", ".join(f"max |d {n}| = {v:.3g}" for n, (v, _) in d.items()))
    assert 1e-6 < d["plant.z"][0] < 0.25e-3         # differs, by a fraction of a millimetre
    assert d["plant.i1"][0] < 1.0                   # A, during the transient
    peak_c = container_run["plant.z"].max()
    peak_g = ref["plant.z"].max()
    assert abs(peak_c - peak_g) < 0.25e-3           # peak gap after the step
    for name, tol in (("plant.z", 1e-9), ("plant.i1", 1e-6), ("controller.Fd_hat", 1e-6)):
        assert abs(container_run[name][-1] - ref[name][-1]) < tol
