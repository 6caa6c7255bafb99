"""fmusim (the Modelica Association's reference importer, C, ``$FMUSIM``) runs each native FMU alone
and the containers.

- Each native FMU alone, FMI 2.0 and FMI 3.0 (``--interface-type cs``, its inputs and
  parameters by ``--start-value``): equal to fmpy's ``simulate_fmu`` of the same FMU with the same
  inputs (the FMI layer under the project's master), to the 16 significant digits fmusim
  writes (a relative 1e-15). A closed loop does not run in fmusim but as one FMU:
- the native container ``MaglevClosedLoopC.fmu``, its defaults (the demo, 6 s): it levitates,
  and equals the master's Jacobi run on the native FMUs (the container steps Jacobi);
- the pythonfmu container ``MaglevClosedLoop.fmu``: without LD_PRELOAD of libpython, fmpy's
  container runtime aborts the process (a Rust ``todo!()`` on a component that fails to
  instantiate: ``panicked at container-fmu/src/lib.rs:310:29: not yet implemented``, SIGABRT),
  and the FMI guard's message saying why (no libpython; the native FMUs need none) is on
  stderr before it: the guard prints it there as well as to the logger, because the container
  never passes the logged message on before it aborts. With LD_PRELOAD, PYTHONHOME and
  PYTHONPATH it runs and equals the master; the process may then crash at exit (pythonfmu
  0.7.0: measured 13 of 40 runs, ``scripts/exit_crash_rate.py``), after its result is written.

Without ``$FMUSIM`` (or its runtime libraries, Debian's libminizip1 and libsundials-cvode6)
these tests skip, saying which.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

from build_fmu.container import model_name
from build_fmu.native import FMI3_SUFFIX
from cosim import hosts
from maglev.magnet import zero_power_gap
from maglev.parameters import G, MagnetParameters
from maglev.timing import JACOBI
from system.wiring import NATIVE_SUFFIX, FmuSet
from host_table import check
from conftest import host_tool
from system_runs import SIGNALS, assert_same, master_run

STOP, H = 0.05, 1e-3
#: One FMU alone: its inputs (constant), its parameters, the outputs compared.
ALONE = {
    "MaglevPlant": ({"e1": 2.0, "e2": 1.0, "e3": -1.0, "e4": 0.5, "F_z": 5.0}, {},
                    ["z", "theta", "phi", "gap1", "gap3", "i1", "i2", "i3", "i4", "F_mag"]),
    "MaglevController": ({"gap1": 5.3e-3, "gap2": 5.4e-3, "gap3": 5.5e-3, "gap4": 5.6e-3,
                          "i1": 0.1, "i2": 0.0, "i3": -0.1, "i4": 0.2, "mode": 1}, {"fc": 0.25},
                         ["e1", "e2", "e3", "e4", "z_hat", "Fd_hat"]),
    "LinearMotorDisturbance": ({}, {"F_step": 20.0, "t_step": 0.02, "F_amp": 3.0, "f_dist": 20.0,
                                    "load_mass": 1.0, "t_load": 0.01}, ["F_z", "m_load"]),
}


@pytest.fixture(scope="module")
def fmusim():
    return host_tool("FMUSIM")


def _fmusim(fmusim, fmu, cwd, outputs, stop=None, start=None, env=None, exit_crash_allowed=False):
    """fmusim's run of ``fmu`` (co-simulation, 1 ms); returns (result, completed process)."""
    cmd = [fmusim, "--interface-type", "cs", "--output-interval", repr(H), "--output-file", "out.csv"]
    if stop is not None:
        cmd += ["--stop-time", repr(stop)]
    for name, value in (start or {}).items():
        cmd += ["--start-value", name, repr(value)]
    for name in outputs:
        cmd += ["--output-variable", name]
    proc = hosts.run([*cmd, fmu], cwd, env=env)
    crashed_at_exit = exit_crash_allowed and hosts.exit_signal(proc.returncode) > 0
    assert proc.returncode == 0 or crashed_at_exit, f"fmusim failed ({proc.returncode}):\n{proc.stderr[-3000:]}"
    return hosts.read_csv(cwd / "out.csv"), proc


@pytest.mark.parametrize("fmi", ["2.0", "3.0"])
@pytest.mark.parametrize("model", list(ALONE))
def test_fmusim_runs_each_native_fmu_alone(fmusim, native, tmp_path, model, fmi):
    suffix = NATIVE_SUFFIX + (FMI3_SUFFIX if fmi == "3.0" else "")
    (fmu,) = hosts.copy_fmus([native / f"{model}{suffix}.fmu"], tmp_path)
    inputs, params, outputs = ALONE[model]
    # the inputs are held by start values: an input file would be interpolated, which fmusim
    # does as (1 - w) v0 + w v1, not v0 for v0 = v1 (a relative 4e-14 on the controller's output)
    start = {**inputs, **params}
    res, _ = _fmusim(fmusim, fmu, tmp_path, outputs, stop=STOP, start=start)
    ref = simulate_fmu(str(fmu), stop_time=STOP, output_interval=H, start_values=start,
                       output=outputs, fmi_type="CoSimulation")
    assert len(res) == len(ref) == round(STOP / H) + 1
    assert np.allclose(res["time"], ref["time"], rtol=0, atol=1e-12)
    for name in outputs:
        a, b = res[name], ref[name]
        assert np.allclose(a, b, rtol=1e-15, atol=1e-300), name
        assert np.ptp(b) > 0, f"{name} never moved: the run tests nothing"
    check(f"fmusim/{model}{suffix}", "runs")


def test_fmusim_runs_the_native_container(fmusim, native, tmp_path):
    """Its defaults: the demo experiment (6 s, 1 ms); equal to the master's Jacobi run on the
    native FMUs, and it levitates."""
    name = model_name("native")
    (fmu,) = hosts.copy_fmus([native / f"{name}.fmu"], tmp_path)
    res, _ = _fmusim(fmusim, fmu, tmp_path, [*SIGNALS, "plant.contact"])
    ref = master_run(FmuSet(native, "native"), JACOBI).data
    assert len(res) == len(ref)
    assert np.allclose(res["time"], ref["time"], rtol=0, atol=1e-9)
    assert_same(res, ref)
    assert not res["plant.contact"].any()
    P = MagnetParameters()
    z = res["plant.z"][-1]
    assert abs(z - zero_power_gap(P, P.m * G + 20.0)) < 0.02e-3
    check(f"fmusim/{name}", "levitates", gap=z)


def test_fmusim_pythonfmu_container_without_libpython_says_why_then_aborts(fmusim, fmu_dir, tmp_path):
    (fmu,) = hosts.copy_fmus([fmu_dir / f"{model_name()}.fmu"], tmp_path)
    proc = hosts.run([fmusim, "--interface-type", "cs", "--stop-time", "0.01", "--output-file",
                      "out.csv", fmu], tmp_path)
    assert hosts.exit_signal(proc.returncode) == 6, (proc.returncode, proc.stderr[-2000:])   # SIGABRT
    err = proc.stderr
    said = err.find("fmi2Instantiate failed: cannot load pythonfmu's library")
    panic = err.find("panicked at container-fmu/src/lib.rs")
    assert said >= 0, err[-2000:]
    assert "undefined symbol" in err[said:] and "LD_PRELOAD" in err[said:]
    assert "MaglevClosedLoopC.fmu" in err[said:]         # and names the answer
    assert panic < 0 or said < panic, err[-2000:]        # before fmpy's container aborts
    check(f"fmusim/{model_name()}-no-libpython", "aborts")


@pytest.mark.slow
def test_fmusim_runs_the_pythonfmu_container_with_libpython(fmusim, fmu_dir, tmp_path):
    """LD_PRELOAD, PYTHONHOME, PYTHONPATH: it runs (1.2 s: the 20 N step at 1 s included) and
    equals the master's Jacobi run on the pythonfmu FMUs; a crash at exit, after the result is
    written, is pythonfmu 0.7.0's (counted by scripts/exit_crash_rate.py, not here)."""
    try:
        env = hosts.python_host_env()
    except hosts.HostMissing as err:
        pytest.skip(str(err))
    (fmu,) = hosts.copy_fmus([fmu_dir / f"{model_name()}.fmu"], tmp_path)
    stop = 1.2
    res, _ = _fmusim(fmusim, fmu, tmp_path, [*SIGNALS, "plant.contact"], stop=stop, env=env,
                     exit_crash_allowed=True)
    ref = master_run(fmu_dir, JACOBI).data[:len(res)]
    assert len(res) == round(stop / H) + 1
    assert np.allclose(res["time"], ref["time"], rtol=0, atol=1e-9)
    assert_same(res, ref)
    assert not res["plant.contact"].any()
    check(f"fmusim/{model_name()}-libpython", "runs")
