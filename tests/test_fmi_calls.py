"""Every FMI call answered, in hosts with their default settings (items 3, 4, 5 and 7 of issue 10).

Each case runs in a child process (plain fmpy, nothing of the project imported), so that a crash
of the host shows as the child's exit status. Before the FMI guard (build_fmu.guard) and the
slave changes, the cases here crashed the child (GetString, SetString, GetBoolean of a Real, a
folder ``Modèle``), went through silently (a wrong GUID, a refused step under fmpy's default
loggingOn = false: two rows and no error) or continued differently (a state set into an
instance made with other parameters).
"""
from __future__ import annotations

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

FMPY_VERSION = "0.3.32"


def _child(code: str, tmp_path: Path, python: str = sys.executable, timeout: int = 300):
    script = tmp_path / "child.py"
    script.write_text(PRELUDE + textwrap.dedent(code))
    env = {k: os.environ[k] for k in ("PATH", "HOME", "LANG", "TMPDIR") if k in os.environ}
    proc = subprocess.run([python, "-I", str(script)], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, f"the host process died ({proc.returncode}):\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


PRELUDE = '''
import json, math, os, sys
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

LOG = []
def logger(env, instance, status, category, message):
    LOG.append([status, message.decode("utf-8", "replace")])

def load(path, unzipdir=None, guid=None, logging=False, name="x"):
    md = read_model_description(path)
    d = unzipdir or extract(path)
    f = FMU2Slave(guid=guid or md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    f.instantiate(loggingOn=logging)     # fmpy's default callbacks print; ours below record
    return f, {v.name: v for v in md.modelVariables}

def status(fn, *args):
    try:
        fn(*args)
        return 0
    except FMICallException as e:
        return e.status

def done(result):
    print(json.dumps(result)); sys.stdout.flush(); os._exit(0)
'''


@pytest.mark.parametrize("model", ["MaglevPlant", "MaglevController", "LinearMotorDisturbance"])
def test_no_call_crashes_the_host(fmu_dir, tmp_path, model):
    """GetString/SetString, Boolean calls and a getter of the wrong type or an unknown value
    reference: fmi2Error with a message, the instance goes on stepping (item 4)."""
    out = _child(f'''
    import ctypes
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    f, v = load({str(fmu_dir / f"{model}.fmu")!r})
    real = next(x.valueReference for x in v.values() if x.type == "Real")
    r = {{}}
    r["getString"] = status(f.getString, [real])
    r["setString"] = status(f.setString, [real], ["x"])
    r["getBoolean"] = status(f.getBoolean, [real])
    r["setBoolean"] = status(f.setBoolean, [real], [True])
    r["getInteger of a Real"] = status(f.getInteger, [real])
    r["getReal of vr 100000"] = status(f.getReal, [100000])
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode(); f.exitInitializationMode()
    r["doStep"] = status(f.doStep, 0.0, 1e-3)
    r["getString after"] = status(f.getString, [real])
    r["doStep after"] = status(f.doStep, 1e-3, 1e-3)
    f.terminate(); f.freeInstance()
    done(r)
    ''', tmp_path)
    ERROR = 3
    for call in ("getString", "setString", "getBoolean", "setBoolean", "getInteger of a Real",
                 "getReal of vr 100000", "getString after"):
        assert out[call] == ERROR, (call, out)
    assert out["doStep"] == 0 and out["doStep after"] == 0


def test_errors_reach_a_host_that_turned_logging_off(fmu_dir, tmp_path):
    """fmpy.simulate_fmu with its defaults (loggingOn = false): a refused step raises with the
    reason in the log, not two quiet rows (item 3); the guard forwards errors, not warnings."""
    out = _child(f'''
    from fmpy.fmi2 import fmi2CallbackLoggerTYPE
    r = {{}}
    for label, start in (("nan voltage", {{"e1": float("nan")}}), ("bad parameter", {{"z_start": -1.0}})):
        LOG.clear()
        try:
            res = simulate_fmu({str(fmu_dir / "MaglevPlant.fmu")!r}, stop_time=0.01, step_size=1e-3,
                               start_values=start, logger=logger)
            r[label] = ["returned", len(res)]
        except FMICallException as e:
            r[label] = ["raised", e.status, [m for s, m in LOG]]
    done(r)
    ''', tmp_path)
    kind, status, log = out["nan voltage"]
    assert kind == "raised" and status == 3
    assert any("input e1 = nan is not a finite number" in m for m in log), log
    kind, status, log = out["bad parameter"]
    assert kind == "raised" and status == 3
    assert any("parameter z_start = -1.0 is out of range" in m for m in log), log
    # the warning that goes with the refused NaN (logging off): not forwarded; the errors are
    assert not any(m.startswith("input e1 = nan") and "refused" not in m for m in out["nan voltage"][2])


def test_a_wrong_guid_is_refused_and_a_non_ascii_folder_works(fmu_dir, tmp_path):
    """fmi2Instantiate refuses another FMU's GUID with a message; the FMU unpacked under a folder
    named ``Modèle`` (a percent-encoded resource URI) runs (item 4)."""
    folder = tmp_path / "Modèle"
    out = _child(f'''
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    path = {str(fmu_dir / "MaglevPlant.fmu")!r}
    md = read_model_description(path)
    f = FMU2Slave(guid="{{00000000-0000-0000-0000-000000000000}}", unzipDirectory=extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    cb = fmi2CallbackFunctions(); cb.logger = fmi2CallbackLoggerTYPE(logger)
    try:
        f.instantiate(callbacks=cb, loggingOn=False)
        guid = "accepted"
    except Exception as e:
        guid = "refused"
    d = extract(path, unzipdir={str(folder)!r})
    res = simulate_fmu(d, stop_time=0.02, step_size=1e-3, output=["z"])
    done({{"guid": guid, "log": [m for s, m in LOG], "rows": len(res), "z": float(res["z"][-1]),
           "uri": __import__("pathlib").Path(d).as_uri()}})
    ''', tmp_path)
    assert out["guid"] == "refused"
    assert any("the GUID '{00000000-0000-0000-0000-000000000000}' is not this FMU's" in m for m in out["log"])
    assert "%C3%A8" in out["uri"]                         # what the host hands the FMU
    assert out["rows"] == 21 and out["z"] == pytest.approx(5.49e-3, abs=1e-6)


@pytest.mark.parametrize("model, params", [
    ("MaglevPlant", {"z_start": 6.0e-3, "pm_scale2": 0.9}),
    ("MaglevController", {"tau": 0.06, "fc": 1.0}),
    ("LinearMotorDisturbance", {"F_amp": 3.0, "f_dist": 2.0, "F_step": 5.0, "t_step": 0.004})])
def test_the_state_is_the_whole_state_and_serialises(fmu_dir, tmp_path, model, params):
    """Instance A (parameters ``params``) runs 20 steps; its state goes into B, made with the
    defaults, directly and through bytes (serializeFMUstate, declared in the model description);
    all three then run 20 more steps: B and C give A's outputs to the bit (item 5). Before, the
    parameters were not part of the state, and B went on with its own."""
    out = _child(f'''
    path = {str(fmu_dir / f"{model}.fmu")!r}
    md = read_model_description(path)
    d = extract(path)
    params = {params!r}
    def make(p):
        f, v = load(path, unzipdir=d)
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        for k, x in p.items():
            f.setReal([v[k].valueReference], [x])
        f.exitInitializationMode()
        return f, v
    a, v = make(params)
    b, _ = make({{}})
    c, _ = make({{}})
    outs = [x.valueReference for x in v.values() if x.causality == "output" and x.type == "Real"]
    ins = [x.valueReference for x in v.values() if x.causality == "input" and x.type == "Real"]
    if ins:
        a.setReal(ins[:1], [a.getReal(ins[:1])[0] + 0.5])   # an input that differs from the start
    def run(f, k0):
        rows = []
        for k in range(k0, k0 + 20):
            f.doStep(k * 1e-3, 1e-3)
            rows.append(f.getReal(outs))
        return rows
    run(a, 0)
    s = a.getFMUstate()
    data = a.serializeFMUstate(s)
    b.setFMUstate(s)
    s2 = c.deSerializeFMUstate(data)
    c.setFMUstate(s2)
    ra, rb, rc = run(a, 20), run(b, 20), run(c, 20)
    garbage = status(c.setFMUstate, c.deSerializeFMUstate(b"not a state"))
    done({{"same_b": ra == rb, "same_c": ra == rc, "moved": ra[0] != ra[-1],
           "declared": md.coSimulation.canSerializeFMUstate, "garbage": garbage, "n": len(data)}})
    ''', tmp_path)
    assert out["declared"] is True
    assert out["same_b"] and out["same_c"], out
    assert out["garbage"] == 3                     # bytes that are no state: fmi2Error, no crash


# --- a host without scipy ------------------------------------------------------------------
def _venv_without_scipy(tmp_path) -> Path:
    """A cached venv with fmpy and numpy only (pattern of tests/test_clean_env.py)."""
    import fcntl

    cache = Path(tempfile.gettempdir()) / "maglev-fmu-venvs"
    key = f"py{sys.version_info.major}.{sys.version_info.minor}-fmpy{FMPY_VERSION}-numpy{numpy.__version__}-noscipy"
    venv = cache / key
    cache.mkdir(parents=True, exist_ok=True)
    with open(cache / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        py = venv / "bin" / "python"
        ok = (venv / "maglev-fmu-ok").exists() and subprocess.run(
            [str(py), "-I", "-c", "import fmpy, numpy"], capture_output=True).returncode == 0
        if not ok:
            if venv.exists():
                shutil.rmtree(venv)
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
            pip = subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-input",
                                  f"fmpy=={FMPY_VERSION}", f"numpy=={numpy.__version__}"],
                                 capture_output=True, text=True, timeout=900)
            assert pip.returncode == 0, pip.stderr
            (venv / "maglev-fmu-ok").write_text("fmpy numpy\n")
        fcntl.flock(lock, fcntl.LOCK_UN)
    probe = subprocess.run([str(venv / "bin" / "python"), "-I", "-c", "import scipy"], capture_output=True)
    assert probe.returncode != 0, "the venv must not have scipy"
    return venv


@pytest.mark.slow
def test_a_host_without_scipy_gets_an_fmi_error_naming_it(fmu_dir, tmp_path):
    """The controller needs scipy; in a Python without it, instantiation succeeds and every
    call after is fmi2Error with a message naming scipy - no crash (item 7). The plant and the
    disturbance need numpy only, and run."""
    venv = _venv_without_scipy(tmp_path)
    out = _child(f'''
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    r = {{}}
    for model in ("MaglevController", "MaglevPlant"):
        path = {str(fmu_dir)!r} + "/" + model + ".fmu"
        md = read_model_description(path)
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=model)
        cb = fmi2CallbackFunctions(); cb.logger = fmi2CallbackLoggerTYPE(logger)
        LOG.clear()
        f.instantiate(callbacks=cb, loggingOn=False)
        r[model] = {{"setup": status(f.setupExperiment, None, 0.0),
                     "enter": status(f.enterInitializationMode),
                     "exit": status(f.exitInitializationMode),
                     "step": status(f.doStep, 0.0, 1e-3),
                     "log": [m for s, m in LOG]}}
    done(r)
    ''', tmp_path, python=str(venv / "bin" / "python"))
    c = out["MaglevController"]
    assert c["setup"] == c["exit"] == c["step"] == 3, c
    assert any("needs the package 'scipy'" in m and "pip install scipy" in m for m in c["log"]), c
    p = out["MaglevPlant"]
    assert p["setup"] == p["exit"] == p["step"] == 0, p
