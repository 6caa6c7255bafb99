"""The FMUs are self-contained: they run in a fresh virtual environment holding only fmpy, numpy
and scipy (from PyPI), in a process whose working directory is outside the repository and whose
sys.path holds nothing of the project.

The co-simulation there is a standalone fmpy loop written below (it imports nothing of this
project; the wiring is handed to it as data from system.wiring): zero-power control with a 20 N
step force, after which the permanent magnets carry weight and force at zero current, at a gap
of about 4.53 mm.

The virtual environment is cached between runs in the system's temporary folder, under a name
made of the Python, fmpy, numpy and scipy versions (MAGLEV_FRESH_VENV=1 makes a fresh one under
the test's tmp_path instead); a missing or broken cache is rebuilt, so a fresh machine only
needs network access to PyPI.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy
import pytest
import scipy

from maglev.magnet import zero_power_gap
from maglev.parameters import G, MagnetParameters
from system.wiring import CONNECTIONS, ORDER, fmu_paths

ROOT = Path(__file__).resolve().parent.parent
FMPY_VERSION = "0.3.32"
PACKAGES = (f"fmpy=={FMPY_VERSION}", f"numpy=={numpy.__version__}", f"scipy=={scipy.__version__}")
PROJECT_MODULES = ("maglev", "system", "cosim", "fmu_src", "build_fmu")

RUNNER = textwrap.dedent('''
    """Standalone co-simulation of three FMUs with fmpy, Gauss-Seidel, fixed step."""
    import importlib.util
    import json
    import sys

    config = json.load(open(sys.argv[1]))
    # nothing of the project (nor pythonfmu) may be importable before the FMUs bring their own
    visible = [m for m in config["forbidden"] if importlib.util.find_spec(m) is not None]

    import fmpy
    import numpy
    import scipy
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmus, var = {}, {}
    for inst in config["order"]:
        path = config["fmus"][inst]
        md = read_model_description(path)
        var[inst] = {v.name: v for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=inst)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0, stopTime=config["stop"])
        fmu.enterInitializationMode()
        for name, value in config["parameters"].items():
            i, _, n = name.partition(".")
            if i == inst:
                v = var[inst][n]
                if v.type == "Real":
                    fmu.setReal([v.valueReference], [float(value)])
                else:
                    fmu.setInteger([v.valueReference], [int(value)])
        fmus[inst] = fmu
    for inst in config["order"]:
        fmus[inst].exitInitializationMode()

    def send(src):
        for s, sv, d, dv in config["connections"]:
            if s == src:
                x = fmus[s].getReal([var[s][sv].valueReference])
                fmus[d].setReal([var[d][dv].valueReference], x)

    for inst in config["order"]:          # initial exchange
        send(inst)
    h, n = config["step"], round(config["stop"] / config["step"])
    plant, pv = fmus["plant"], var["plant"]
    names = ["z"] + [f"gap{k}" for k in range(1, 5)] + [f"i{k}" for k in range(1, 5)]
    contact = 0
    for k in range(n):
        for inst in config["order"]:      # Gauss-Seidel: disturbance, controller, plant
            fmus[inst].doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            send(inst)
        contact = max(contact, plant.getInteger([pv["contact"].valueReference])[0])
    final = dict(zip(names, plant.getReal([pv[x].valueReference for x in names])))
    for fmu in fmus.values():
        fmu.terminate()
        fmu.freeInstance()
    print(json.dumps({
        "final": final, "contact": contact, "visible_before": visible,
        "pythonfmu": sys.modules["pythonfmu"].__file__ if "pythonfmu" in sys.modules else None,
        "project_modules_loaded": sorted(m for m in sys.modules if m.split(".")[0] in config["project"]),
        "prefix": sys.prefix, "fmpy": fmpy.__version__, "numpy": numpy.__version__, "scipy": scipy.__version__,
        "sys_path": sys.path,
    }))
    # pythonfmu 0.7.0's library may crash the process at its exit, after all the work is done
    # ("corrupted double-linked list": cosim.engine.fmu.exit_process says why, measured 1 of 60
    # processes; seen here once in CI): the runner leaves as the project's own tools do
    import os
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
''')


def _key() -> str:
    return (f"py{sys.version_info.major}.{sys.version_info.minor}-fmpy{FMPY_VERSION}"
            f"-numpy{numpy.__version__}-scipy{scipy.__version__}")


def _healthy(venv: Path) -> bool:
    py = venv / "bin" / "python"
    if not (venv / "maglev-fmu-ok").exists() or not py.exists():
        return False
    probe = subprocess.run([str(py), "-I", "-c", "import fmpy, numpy, scipy; print(fmpy.__version__)"],
                           capture_output=True, text=True, cwd=tempfile.gettempdir())
    return probe.returncode == 0 and probe.stdout.strip() == FMPY_VERSION


def _create(venv: Path) -> None:
    if venv.exists():
        shutil.rmtree(venv)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    pip = subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-input", *PACKAGES],
                         capture_output=True, text=True, timeout=900, cwd=tempfile.gettempdir())
    assert pip.returncode == 0, f"pip install {' '.join(PACKAGES)} failed:\n{pip.stdout}\n{pip.stderr}"
    freeze = subprocess.run([str(py), "-m", "pip", "freeze"], capture_output=True, text=True, check=True)
    (venv / "maglev-fmu-ok").write_text(freeze.stdout)


@contextlib.contextmanager
def _locked(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def clean_venv(tmp_path: Path) -> Path:
    """A venv with only fmpy, numpy and scipy (and their dependencies): cached, or made now."""
    if os.environ.get("MAGLEV_FRESH_VENV") == "1":
        venv = tmp_path / "venv"
        _create(venv)
        return venv
    cache = Path(tempfile.gettempdir()) / "maglev-fmu-venvs"
    venv = cache / _key()
    with _locked(cache / f"{_key()}.lock"):
        if not _healthy(venv):
            _create(venv)
    return venv


@pytest.mark.slow
def test_fmus_run_in_a_clean_environment(fmu_dir, tmp_path):
    venv = clean_venv(tmp_path)
    work = tmp_path / "elsewhere"
    work.mkdir()
    assert ROOT not in work.resolve().parents
    # the FMUs copied out of the build folder, next to nothing else
    fmus = {}
    for inst, path in fmu_paths(fmu_dir).items():
        fmus[inst] = str(shutil.copy2(path, work / path.name))
    config = {
        "fmus": fmus, "order": list(ORDER), "connections": [list(c) for c in CONNECTIONS],
        "parameters": {"controller.mode": 1, "disturbance.F_step": 20.0, "disturbance.t_step": 0.1},
        "stop": 1.0, "step": 1e-3, "project": list(PROJECT_MODULES),
        "forbidden": [*PROJECT_MODULES, "pythonfmu"],
    }
    (work / "config.json").write_text(json.dumps(config))
    (work / "run_fmus.py").write_text(RUNNER)
    env = {k: os.environ[k] for k in ("PATH", "HOME", "LANG", "TMPDIR") if k in os.environ}
    proc = subprocess.run([str(venv / "bin" / "python"), "-I", "run_fmus.py", "config.json"],
                          cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    # the environment: the venv's own fmpy, numpy, scipy; nothing of the project on sys.path
    assert Path(out["prefix"]).resolve() == venv.resolve()
    assert (out["fmpy"], out["numpy"], out["scipy"]) == (FMPY_VERSION, numpy.__version__, scipy.__version__)
    assert out["visible_before"] == []
    assert not any(str(ROOT) in p for p in out["sys_path"] if p)
    # the models came out of the FMUs: pythonfmu from an FMU's resources, no top-level project module
    assert out["pythonfmu"] and "resources" in out["pythonfmu"] and str(ROOT) not in out["pythonfmu"]
    assert out["project_modules_loaded"] == []
    # and the magnet levitates: zero power, 20 N carried by the permanent magnets
    final = out["final"]
    assert out["contact"] == 0
    P = MagnetParameters()
    z_pm = zero_power_gap(P, P.m * G + config["parameters"]["disturbance.F_step"])   # 4.53 mm
    assert abs(final["z"] - z_pm) < 0.02e-3, final
    assert max(abs(final[f"gap{k}"] - final["z"]) for k in range(1, 5)) < 1e-6
    assert max(abs(final[f"i{k}"]) for k in range(1, 5)) < 0.01, final
