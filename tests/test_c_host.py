"""A host that is not a Python process: examples/c_host/c_host.c, compiled with gcc, dlopens an
FMU's binary and calls fmi2Instantiate / fmi2DoStep / fmi2GetReal itself.

pythonfmu's library calls into libpython without linking it, so the host runs with
LD_PRELOAD = libpython, PYTHONHOME = the Python installation (its embedded interpreter would
otherwise look for the standard library next to the C program) and PYTHONPATH = where numpy
and scipy are. With that, the container FMU runs the whole closed loop in the C process, to the
bit of what fmpy's simulate_fmu gives; without PYTHONHOME, or without libpython, it does not.
"""
from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy
import numpy as np
import pytest
import scipy
from fmpy import simulate_fmu

from build_fmu.c_host import compile_host
from build_fmu.container import CONTAINER_NAME
from system_runs import assert_same


pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None or platform.system() != "Linux" or platform.machine() != "x86_64",
    reason="needs gcc on x86_64 Linux (the FMUs carry binaries/linux64)")


def _libpython():
    name, libdir = sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LIBDIR")
    path = Path(libdir or "", name or "")
    if not name or not name.startswith("libpython") or not path.exists():
        pytest.skip("this Python has no shared libpython to preload")
    return path


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    return compile_host("c_host", tmp_path_factory.mktemp("c_host") / "c_host", flags=("-Werror",))


def _extract(fmu: Path, where: Path) -> Path:
    where.mkdir()
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return where


def _env(pythonhome=True, preload=True):
    env = {"PATH": "/usr/bin:/bin"}
    if preload:
        env["LD_PRELOAD"] = str(_libpython())
    if pythonhome:
        env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(sorted({str(Path(m.__file__).parent.parent) for m in (numpy, scipy)}))
    return env


def _run(c_host, fmu_dir, args, env, cwd):
    return subprocess.run([str(c_host), str(fmu_dir), *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def _csv(text):
    lines = text.strip().splitlines()
    names = lines[0].split(",")
    return np.rec.fromarrays(np.loadtxt(lines[1:], delimiter=",", ndmin=2).T, names=names)


def test_c_host_runs_the_closed_loop_container(c_host, fmu_dir, tmp_path):
    unzipped = _extract(fmu_dir / CONTAINER_NAME, tmp_path / "container")
    names = ["plant.z", "plant.i1", "plant.gap2", "controller.Fd_hat", "controller.e1"]
    stop, h = 1.5, 1e-3
    proc = _run(c_host, unzipped, [str(stop), str(h), *names], _env(), tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = _csv(proc.stdout)
    assert len(res) == round(stop / h) + 1
    ref = simulate_fmu(str(fmu_dir / CONTAINER_NAME), stop_time=stop, output_interval=h, output=names)
    assert np.allclose(res["time"], ref["time"], rtol=0, atol=1e-12)
    assert_same(res, ref, names)
    # levitating, and the 20 N step at t = 1 s moved the magnet up towards 4.53 mm
    assert abs(res["plant.z"][round(0.9 / h)] - 5.49e-3) < 0.01e-3
    assert res["plant.z"][-1] < 4.9e-3 and res["plant.z"].min() > 4.0e-3


def test_c_host_runs_a_single_fmu(c_host, fmu_dir, tmp_path):
    unzipped = _extract(fmu_dir / "MaglevPlant.fmu", tmp_path / "plant")
    proc = _run(c_host, unzipped, ["0.01", "0.001", "z", "i1", "F_mag"], _env(), tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = _csv(proc.stdout)
    # no voltage, no disturbance: the permanent magnets alone hold the magnet at z0
    assert np.allclose(res["z"], 5.49e-3, atol=1e-9)
    assert np.allclose(res["F_mag"], 6.7 * 9.81, rtol=1e-3)


def test_c_host_needs_libpython_and_pythonhome(c_host, fmu_dir, tmp_path):
    unzipped = _extract(fmu_dir / "MaglevPlant.fmu", tmp_path / "plant")
    no_preload = _run(c_host, unzipped, ["0.002", "0.001", "z"], _env(preload=False), tmp_path)
    assert no_preload.returncode != 0          # dlopen: undefined symbol Py...
    assert "undefined symbol" in no_preload.stderr
    no_home = _run(c_host, unzipped, ["0.002", "0.001", "z"], _env(pythonhome=False), tmp_path)
    assert no_home.returncode != 0             # the embedded interpreter finds no standard library
