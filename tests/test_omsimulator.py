"""OMSimulator (OpenModelica's FMI/SSP master, ``$OMSIMULATOR``) runs the native FMUs and the SSPs.

- The three native FMUs, FMI 2.0 and FMI 3.0, wired by a Lua script in OMSimulator's weakly
  coupled master (``oms_system_wc``): the zero-power 20 N case (fig7) with the controller's
  defaults (delay_steps = -1, auto) levitates, the gap goes to the zero-power gap.
- Each SSP the build writes (``MaglevSystem.ssp``: pythonfmu, in OMSimulator with LD_PRELOAD of
  libpython; ``MaglevSystemC.ssp``; ``MaglevSystemC3.ssp``: FMI 3.0) imports as written
  (``oms_importFile``: it needs the ``org.openmodelica`` annotation the build writes; a copy
  without it is refused), its parameter bindings are applied (semi-zero-power, fc = 0.5 Hz,
  the 20 N step at 1 s) and the magnet levitates.

Against the project's master. The weakly coupled master is Jacobi: every FMU steps with the
outputs of the last communication point. So the reference is ``cosim.engine.master`` in
Jacobi order on the same FMUs (the FMI 3.0 runs: on the FMI 2.0 native FMUs, the same C
code). Measured: equal to about 1e-12 of each signal's range, not to the bit, because
OMSimulator accumulates its time (t += h: t = 1.0010000000000006 at the 1001st step) where the
master computes t = n h, so each step it gives the FMUs differs from 1 ms by a few ulp of t
(1e-15 s, 1e-12 of h) and the plant integrates over that step. ``system_runs.REL_TOL`` (1e-9
of a signal's range) is far above that and far below any difference of order, delay or
settings (Jacobi against Gauss-Seidel: 1e-2 of the gap's range and more); a time accumulated
across t_step = 1 s could shift the 20 N step by one sample, which would fail it (it does not:
OMSimulator's 1000th step lands within 1e-15 of 1 s).

The result file is OMSimulator's MAT file (doubles, ``cosim.hosts.read_oms_mat``), not its CSV
(12 significant digits). Without ``$OMSIMULATOR`` (a user's machine) these tests skip, saying so.
"""
from __future__ import annotations

import dataclasses
import zipfile

import numpy as np
import pytest

from build_fmu.native import FMI3_SUFFIX, find_compiler
from build_fmu.ssp import SYSTEM_FMI3_NAME, experiment, system_name
from cosim import hosts
from cosim.engine.master import simulate
from maglev.magnet import zero_power_gap
from maglev.modes import SEMI_ZERO_POWER, ZERO_POWER
from maglev.parameters import G, MagnetParameters
from maglev.timing import JACOBI
from system import scenarios
from system.wiring import COMPONENTS, CONNECTIONS, NATIVE_SUFFIX, FmuSet
from host_table import check
from conftest import host_tool
from system_runs import SIGNALS, assert_same, master_run

LOOSE_LUA = """
oms_setTempDirectory("./tmp")
oms_newModel("m")
oms_addSystem("m.root", oms_system_wc)
{submodels}
{connections}
oms_setResultFile("m", "{result}")
oms_setStartTime("m", 0.0)
oms_setStopTime("m", {stop!r})
oms_setFixedStepSize("m.root", {step!r})
oms_setLoggingInterval("m", {step!r})
oms_instantiate("m")
{settings}
oms_initialize("m")
oms_simulate("m")
oms_terminate("m")
oms_delete("m")
print("run done")
"""

SSP_LUA = """
oms_setTempDirectory("./tmp")
local model, status = oms_importFile("{ssp}")
if status ~= 0 then error("oms_importFile failed: status " .. status) end
print("imported model " .. model)
oms_setResultFile(model, "{result}")
oms_setLoggingInterval(model, {step!r})
oms_instantiate(model)
oms_initialize(model)
oms_simulate(model)
oms_terminate(model)
oms_delete(model)
print("run done")
"""


@pytest.fixture(scope="module")
def omsimulator():
    return host_tool("OMSIMULATOR")


def _run(omsimulator, script: str, cwd, env=None, exit_crash_allowed=False):
    """Run the Lua script; with ``exit_crash_allowed`` (pythonfmu FMUs), a crash after the script's
    last line is accepted: pythonfmu 0.7.0's library reads freed memory at process exit
    (glibc: "corrupted double-linked list", SIGABRT, or SIGSEGV), after the work is done."""
    (cwd / "run.lua").write_text(script)
    proc = hosts.run([omsimulator, "run.lua"], cwd, env=env, timeout=900)
    out = proc.stdout + proc.stderr
    finished = "run done" in proc.stdout and "error:" not in out
    ok = proc.returncode == 0 or (exit_crash_allowed and hosts.exit_signal(proc.returncode) > 0)
    assert finished and ok, f"OMSimulator failed ({proc.returncode}):\n{out[-3000:]}"
    return out


def _levitates(res, prefix, mode):
    """No contact, the gap at the zero-power gap under m g + 20 N, the coil current gone."""
    P = MagnetParameters()
    z_zp = zero_power_gap(P, P.m * G + 20.0)
    assert not res[prefix + "plant.contact"].any()
    z_end = res[prefix + "plant.z"][-1]
    assert abs(z_end - z_zp) < 0.02e-3, (z_end, z_zp)
    i_tol = 0.05 if mode == SEMI_ZERO_POWER else 1e-3
    assert max(abs(res[prefix + f"plant.i{k}"][-1]) for k in range(1, 5)) < i_tol
    return z_end


def _compare(res, prefix, ref):
    assert len(res[prefix + "plant.z"]) == len(ref)
    assert np.allclose(res["time"], ref["time"], rtol=0, atol=1e-12)
    assert_same({n: res[prefix + n] for n in SIGNALS}, ref)
    assert np.array_equal(res[prefix + "plant.contact"], ref["plant.contact"])


@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
def test_omsimulator_runs_the_three_native_fmus(omsimulator, native, tmp_path, fmi):
    """fig7 (zero-power, 20 N from 1 s, 3 s) with the FMUs' defaults; against the master's Jacobi
    run on the FMI 2.0 native FMUs (for FMI 3.0: the same C code)."""
    suffix = NATIVE_SUFFIX + (FMI3_SUFFIX if fmi == "3.0" else "")
    hosts.copy_fmus([native / f"{m}{suffix}.fmu" for m in COMPONENTS.values()], tmp_path)
    scenario = dataclasses.replace(scenarios.fig7(), order=JACOBI)
    h = 1e-3
    settings = [f'oms_setReal("m.root.{k}", {v!r})' for k, v in scenario.parameters.items()]
    settings += [f'oms_setInteger("m.root.{k}", {int(v)})' for k, v in scenario.inputs.items()]
    script = LOOSE_LUA.format(
        submodels="\n".join(f'oms_addSubModel("m.root.{i}", "{m}{suffix}.fmu")' for i, m in COMPONENTS.items()),
        connections="\n".join(f'oms_addConnection("m.root.{s}.{sv}", "m.root.{d}.{dv}")'
                              for s, sv, d, dv in CONNECTIONS),
        result="res.mat", stop=scenario.stop_time, step=h, settings="\n".join(settings))
    _run(omsimulator, script, tmp_path)
    res = hosts.read_oms_mat(tmp_path / "res.mat")
    prefix = "m.root."
    assert res[prefix + "controller.delay_steps"][-1] == -1          # the default: auto
    z = _levitates(res, prefix, ZERO_POWER)
    _compare(res, prefix, simulate(scenario, FmuSet(native, "native")).data)
    check(f"omsimulator/fmus-C{'3' if fmi == '3.0' else ''}", "levitates", gap=z)


@pytest.mark.parametrize("kind", [pytest.param("pythonfmu", marks=pytest.mark.slow), "native", "native3"])
def test_omsimulator_imports_and_runs_each_ssp(omsimulator, fmu_dir, tmp_path, kind):
    """The file as written: import, its bindings, its experiment (the demo: semi-zero-power,
    20 N from 1 s, 6 s) with the controller's default delay (auto); against the master's Jacobi
    run of the same settings on the same FMUs (MaglevSystemC3.ssp: on the FMI 2.0 native set)."""
    if kind != "pythonfmu" and find_compiler() is None:
        pytest.skip("no C compiler: no native FMUs")
    fmu_set = FmuSet(fmu_dir, "native" if kind != "pythonfmu" else "pythonfmu")
    name = SYSTEM_FMI3_NAME if kind == "native3" else system_name(fmu_set.native)
    hosts.copy_fmus([fmu_dir / f"{name}.ssp"], tmp_path)
    env = None
    if kind == "pythonfmu":
        try:
            env = hosts.python_host_env()
        except hosts.HostMissing as err:
            pytest.skip(str(err))
    out = _run(omsimulator, SSP_LUA.format(ssp=f"{name}.ssp", result="res.mat", step=1e-3), tmp_path, env,
               exit_crash_allowed=kind == "pythonfmu")
    assert f"imported model {name}" in out
    res = hosts.read_oms_mat(tmp_path / "res.mat")
    prefix = f"{name}.{name}."
    # the bindings were applied: the demo's settings, not the FMUs' defaults
    constants = experiment()
    assert res[prefix + "controller.mode"][-1] == SEMI_ZERO_POWER
    for k, v in constants.parameters.items():
        assert res[prefix + k][-1] == v, k
    assert res[prefix + "controller.delay_steps"][-1] == -1
    assert res["time"][-1] == pytest.approx(constants.stop_time, abs=1e-9)
    z = _levitates(res, prefix, SEMI_ZERO_POWER)
    _compare(res, prefix, master_run(fmu_set, JACOBI).data)
    check(f"omsimulator/ssp-{ {'pythonfmu': 'pythonfmu', 'native': 'C', 'native3': 'C3'}[kind]}",
          "levitates", gap=z)


def test_omsimulator_needs_its_annotation(omsimulator, native, tmp_path):
    """Why the SSP carries OMSimulator's annotation: a copy of MaglevSystemC.ssp without it is
    refused ("[NewSystem] internal error"); the file as written imports (above)."""
    name = system_name("native")
    src = native / f"{name}.ssp"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(tmp_path / f"{name}.ssp", "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "SystemStructure.ssd":
                text = data.decode()
                start = text.index('<ssd:Annotations><ssc:Annotation type="org.openmodelica">')
                end = text.index("</ssd:Annotations>", start) + len("</ssd:Annotations>")
                data = (text[:start] + text[end:]).encode()
            zout.writestr(info, data)
    (tmp_path / "run.lua").write_text(f'local m, s = oms_importFile("{name}.ssp")\nprint("status " .. s)\n')
    proc = hosts.run([omsimulator, "run.lua"], tmp_path)
    out = proc.stdout + proc.stderr
    assert "[NewSystem] internal error" in out and "status 3" in out, out
    check("omsimulator/ssp-without-annotation", "refused")
