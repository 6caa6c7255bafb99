"""The FMUs in hosts no one here wrote: libcosim (libcosimpy) and fmu-manipulation-toolbox.

- libcosim co-simulates the three FMUs (connected here through its API) and the SSP file (its own
  loader, the parameter bindings per component) and matches cosim.engine.master in the same
  order: libcosim's fixed-step algorithm is Jacobi (every slave steps, then the connections are
  transferred), so the reference is the master's Jacobi run (delay_steps: auto in both).
  Equal to the bit is what is measured (system_runs.REL_TOL is the tolerance).
- ``fmutool -check`` (fmu-manipulation-toolbox) passes every FMU the build writes, the container
  FMU included; its ``fmucontainer`` reads the SSP file and makes an FMU that passes the check too.

libcosim runs in a child process: it loads the FMUs' Python into this interpreter otherwise,
where the project's own modules would shadow the FMUs' copies, and a crash must not take the
session down. Both hosts come from PyPI (the ``test`` extras); without them these tests skip.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fmpy import read_model_description

from build_fmu.container import model_name
from build_fmu.native import FMI3_SUFFIX, find_compiler
from build_fmu.ssp import SYSTEM_FMI3_NAME, SYSTEM_NAME, experiment, split_settings, system_name
from maglev.timing import JACOBI
from system.wiring import COMPONENTS, CONNECTIONS, NATIVE_SUFFIX, FmuSet, fmu_paths
from system_runs import SIGNALS, assert_same, master_run
from maglev.magnet import zero_power_gap
from maglev.parameters import G, MagnetParameters
from host_table import check

ROOT = Path(__file__).resolve().parent.parent
STOP = 1.0          # s: the demo experiment's first second, for the three FMUs wired through the API

pytest.importorskip("libcosimpy", reason="libcosimpy (pip install -e '.[test]')")

LIBCOSIM_CHILD = textwrap.dedent('''
    """Run the closed loop in libcosim; print the recorded signals as JSON."""
    import json, sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from fmpy import read_model_description

    cfg = json.load(open(sys.argv[1]))
    h = cfg["step"]
    if cfg["ssp"]:
        ex = CosimExecution.from_ssp_file(cfg["ssp"], step_size=int(round(h * 1e9)))
    else:
        ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    vr, index = {}, {}
    for inst, path in cfg["fmus"].items():
        md = read_model_description(path)
        vr[inst] = {v.name: v.valueReference for v in md.modelVariables}
        if cfg["ssp"]:
            index[inst] = ex.slave_index_from_instance_name(inst)
        else:
            index[inst] = ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name=inst))
    if not cfg["ssp"]:
        for s, sv, d, dv in cfg["connections"]:
            ex.connect_real_variables(index[s], vr[s][sv], index[d], vr[d][dv])
        for name, (kind, value) in cfg["settings"].items():
            inst, _, var = name.partition(".")
            if kind == "Real":
                ex.real_initial_value(index[inst], vr[inst][var], float(value))
            else:
                ex.integer_initial_value(index[inst], vr[inst][var], int(value))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    rows = []
    names = cfg["signals"]
    def sample(t):
        row = {"time": t}
        for name in names:
            inst, _, var = name.partition(".")
            row[name] = obs.last_real_values(index[inst], [vr[inst][var]])[0]
        row["plant.contact"] = obs.last_integer_values(index["plant"], [vr["plant"]["contact"]])[0]
        rows.append(row)
    n = round(cfg["stop"] / h)
    for k in range(n):
        ex.step()
        sample((k + 1) * h)
    print(json.dumps(rows))
    sys.stdout.flush()
    import os
    os._exit(0)      # pythonfmu 0.7.0 can abort at interpreter exit after the work is done
''')


def _libcosim(fmu_dir, tmp_path, ssp: bool, stop: float = STOP):
    """libcosim's run of the FMUs in ``fmu_dir`` (a folder, or an ``FmuSet``: its SSP is
    ``<system_name>.ssp``, e.g. MaglevSystemC.ssp of the native set)."""
    paths = {inst: str(p) for inst, p in fmu_paths(fmu_dir).items()}
    constants, schedules = split_settings(experiment())
    assert not schedules
    from fmpy import read_model_description
    types = {inst: {v.name: v.type for v in read_model_description(p).modelVariables}
             for inst, p in paths.items()}
    settings = {name: (types[name.split(".")[0]][name.split(".", 1)[1]], value)
                for name, value in constants.items()}
    cfg = {"fmus": paths, "connections": [list(c) for c in CONNECTIONS], "settings": settings,
           "step": 1e-3, "stop": stop, "signals": [s for s in SIGNALS],
           "ssp": str(Path(fmu_dir) / f"{system_name(getattr(fmu_dir, 'native', ()))}.ssp") if ssp else None}
    (tmp_path / "cfg.json").write_text(json.dumps(cfg))
    (tmp_path / "run.py").write_text(LIBCOSIM_CHILD)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-I", str(tmp_path / "run.py"), str(tmp_path / "cfg.json")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"libcosim's process failed ({proc.returncode}):\n{proc.stderr[-3000:]}"
    rows = json.loads(proc.stdout.strip().splitlines()[-1])
    names = ["time", *SIGNALS, "plant.contact"]
    return {n: np.array([r[n] for r in rows]) for n in names}


@pytest.mark.slow
@pytest.mark.parametrize("ssp", [False, True], ids=["three FMUs", "SSP file"])
@pytest.mark.parametrize("kind", ["pythonfmu", "native"])
def test_libcosim_matches_the_master_in_jacobi_order(fmu_dir, tmp_path, ssp, kind):
    """libcosim (Jacobi) and cosim.engine.master (Jacobi), the controller's delay_steps at its
    default (auto) in both: the same run, for the pythonfmu set (MaglevSystem.ssp) and the
    native one (MaglevSystemC.ssp)

    libcosim's row k is the state after step k, the master's row k + 1. From the SSP file the
    settings come from the per-component parameter bindings, which libcosim reads (bound at the
    system, as they were before, libcosim ignored them: the run was gap-length mode, not the
    demo's semi-zero-power, and this comparison failed)."""
    if kind == "native" and find_compiler() is None:
        pytest.skip("no C compiler: no native FMUs")
    fmu_set = FmuSet(fmu_dir, kind)
    stop = experiment().stop_time if ssp else STOP      # the SSP: its whole experiment (6 s)
    got = _libcosim(fmu_set, tmp_path, ssp, stop)
    n = len(got["time"])
    ref = master_run(fmu_set, JACOBI).data[:n + 1]      # the whole demo's run, shared with other tests
    assert n == round(stop / 1e-3) and len(ref) == n + 1
    assert np.allclose(got["time"], ref["time"][1:], rtol=0, atol=1e-12)
    assert_same(got, ref[1:])
    assert np.array_equal(got["plant.contact"], ref["plant.contact"][1:])
    assert not got["plant.contact"].any()
    if ssp:
        P = MagnetParameters()
        z = float(got["plant.z"][-1])
        assert abs(z - zero_power_gap(P, P.m * G + experiment().parameters["disturbance.F_step"])) < 0.02e-3
        check(f"libcosim/{system_name(fmu_set.native)}", "levitates", gap=z)


# --- fmu-manipulation-toolbox ------------------------------------------------------------------
def _fmutool(path: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("fmutool") or str(Path(sys.executable).parent / "fmutool")
    return subprocess.run([exe, "-input", str(path), "-check"], capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def toolbox():
    return pytest.importorskip("fmu_manipulation_toolbox",
                               reason="fmu-manipulation-toolbox (pip install -e '.[test]')")


#: Every FMU the build writes: the pythonfmu ones, the native ones (FMI 2.0 and FMI 3.0) and the
#: container of each set.
BUILT_FMUS = [*COMPONENTS.values(), model_name(),
              *(f"{m}{NATIVE_SUFFIX}" for m in COMPONENTS.values()),
              *(f"{m}{NATIVE_SUFFIX}{FMI3_SUFFIX}" for m in COMPONENTS.values()),
              model_name("native")]


@pytest.mark.parametrize("name", BUILT_FMUS)
def test_fmutool_check_passes_every_fmu_the_build_writes(fmu_dir, toolbox, name):
    """Generic conformity and FMI 2.0 or 3.0 semantic checks, without an error or a warning; the
    container FMU had two errors before (``initial`` on its inputs controller.z_ref and
    controller.mode)."""
    path = fmu_dir / f"{name}.fmu"
    if not path.exists() and NATIVE_SUFFIX in name and find_compiler() is None:
        pytest.skip("no C compiler: no native FMUs")
    version = read_model_description(str(path)).fmiVersion[0]
    proc = _fmutool(path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert f"This FMU seems to be compliant with FMI-{version}.0" in out, out
    assert f"No semantic error against the FMI-{version} standard" in out, out
    assert "ERROR" not in out and "WARNING" not in out, out


#: The SSPs the build writes: (kind of FMU set, file stem).
SSPS = {"pythonfmu": SYSTEM_NAME, "native": system_name("native"), "native3": SYSTEM_FMI3_NAME}


def _ssp_of(fmu_dir, kind) -> Path:
    if kind != "pythonfmu" and find_compiler() is None:
        pytest.skip("no C compiler: no native FMUs")
    return fmu_dir / f"{SSPS[kind]}.ssp"


@pytest.mark.parametrize("kind", list(SSPS))
def test_fmucontainer_reads_each_ssp_into_an_fmu_that_runs(fmu_dir, toolbox, tmp_path, kind):
    """fmucontainer (its SSP reader is 'alpha') makes a container of each SSP's three FMUs and
    connections, the annotations (OMSimulator's, this project's) skipped; that FMU passes
    ``fmutool -check`` and runs in fmpy. The reader takes no parameter binding, exposes no
    parameter or unconnected input of the FMUs (for an SSP it switches auto_input,
    auto_output and auto_parameter off) and ignores ``-sequential`` (always its parallel,
    Jacobi-like mode), so no host can give the container the file's settings: it reports the two
    inputs the bindings set (controller.z_ref, controller.mode) as not connected - the only
    errors it reports - and runs the FMUs' defaults, gap-length control at 5.49 mm with no
    disturbance: the magnet holds its gap. (It would take those inputs from system
    connectors, but a connection from a system connector stops libcosim's SSP loader:
    build_fmu/ssp.py says what each host reads.)"""
    from fmpy import simulate_fmu

    src = _ssp_of(fmu_dir, kind)
    shutil.copy2(src, tmp_path / src.name)
    exe = shutil.which("fmucontainer") or str(Path(sys.executable).parent / "fmucontainer")
    proc = subprocess.run([exe, "-container", f"{src.name}:0.001", "-fmu-directory", str(tmp_path)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    errors = [line for line in out.splitlines() if line.startswith("ERROR")]
    controller = fmu_paths(FmuSet(fmu_dir, "native" if kind != "pythonfmu" else ()))["controller"].stem
    controller += FMI3_SUFFIX if kind == "native3" else ""
    expected = [f"ERROR    | Input 'Port {controller}.fmu/mode' is not connected",
                f"ERROR    | Input 'Port {controller}.fmu/z_ref' is not connected"]
    clocked = kind == "native3"
    if clocked:
        # the FMI 3.0 controller's sample clock is an input no connection drives, and an output
        # clocked by it is exposed only with a local copy of its clock, which fmucontainer makes
        # only for a clock in a connection (container/txt.py, FMUIOList._add; docs/fmi3.md)
        expected += [f"ERROR    | Input 'Port {controller}.fmu/sample' is not connected"]
        expected += [f"ERROR    | Cannot expose clocked output: Port {controller}.fmu/e{k}" for k in range(1, 5)]
    assert sorted(errors) == sorted(expected), out
    built = tmp_path / f"{src.stem}.fmu"
    check_proc = _fmutool(built)
    assert check_proc.returncode == 0 and "No semantic error" in check_proc.stdout + check_proc.stderr, \
        check_proc.stdout
    plant = controller.replace("MaglevController", "MaglevPlant").lower()
    if clocked:
        # the container instantiates the controller with eventModeUsed = true but schedules only
        # countdown clocks (docs/fmi3.md): the controller refuses the step past its first tick
        messages = []
        with pytest.raises(Exception, match="fmi2DoStep failed"):
            simulate_fmu(str(built), stop_time=0.01, output_interval=1e-3,
                         logger=lambda c, i, st, cat, m: messages.append(
                             m.decode() if isinstance(m, bytes) else str(m)))
        assert any("passes the tick of clock sample at t = 0 s, which was not activated" in m
                   for m in messages), messages
        check(f"fmucontainer/{src.stem}", "refused")
        return
    names = [f"{plant}.gap{k}" for k in range(1, 5)] + [f"{controller.lower()}.e{k}" for k in range(1, 5)]
    res = simulate_fmu(str(built), stop_time=0.3, output_interval=1e-3, output=names)
    assert len(res) == 301
    for k in range(1, 5):
        assert np.abs(res[f"{plant}.gap{k}"] - 5.49e-3).max() < 1e-6
        assert np.abs(res[f"{controller.lower()}.e{k}"]).max() < 1e-3
    check(f"fmucontainer/{src.stem}", "runs")


def test_libcosim_and_the_fmi3_ssp(fmu_dir):
    """libcosim (libcosimpy 0.0.6) supports FMI 1.0 and 2.0 only: an FMI 3.0 FMU crashes it with
    a segmentation fault and no message (measured), so MaglevSystemC3.ssp is not run there."""
    _ssp_of(fmu_dir, "native3")
    pytest.skip("libcosim supports FMI 1.0 and 2.0 only (an FMI 3.0 FMU segfaults it): "
                "MaglevSystemC3.ssp is not run in libcosim; docs/hosts.md says so")


def test_fmpy_ssp_reads_the_fmi3_ssp_but_simulates_fmi2_only(fmu_dir):
    """fmpy 0.3.32's ``read_ssd(validate=True)`` accepts MaglevSystemC3.ssp (the annotations are
    valid SSP 1.0), but ``simulate_ssp`` loads every FMU that is not FMI 1.0 as FMI 2.0
    (``fmpy/ssp/simulation.py``: FMU2Slave) and so looks for the FMI 3.0 FMUs' binaries under the
    FMI 2.0 platform name: it refuses the file. Should fmpy learn FMI 3.0 here, this test fails
    and docs/hosts.md's row must say so."""
    from fmpy.ssp.ssd import read_ssd

    from build_fmu import ssp

    path = _ssp_of(fmu_dir, "native3")
    assert read_ssd(str(path), validate=True).system.name == SYSTEM_FMI3_NAME
    with pytest.raises(Exception, match=r"Cannot find shared library .*/binaries/linux64/\w+C3\.so"):
        ssp.simulate(path, stop_time=0.01)
    check(f"fmpy.ssp/{SYSTEM_FMI3_NAME}", "not supported")
