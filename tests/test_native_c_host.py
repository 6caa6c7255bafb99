"""The native FMUs with no Python at run time: examples/c_host/native_loop.c closes the loop of
the three FMI 2.0 native FMUs in a C process started with no environment at all, and checks
/proc/self/maps for libpython; the same loop built with AddressSanitizer and
UndefinedBehaviorSanitizer (host and the FMUs' sources), with calls a host must not make and a
state moved through bytes into fresh instances; and the resident memory over a long run."""
from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from build_fmu.c_host import compile_host
from build_fmu.native import CFLAGS, FMI3_SUFFIX, source_files, MODELS
from cosim.engine.master import simulate
from system import scenarios
from system.wiring import FmuSet

FMUS = {"plant": "MaglevPlantC", "controller": "MaglevControllerC", "disturbance": "LinearMotorDisturbanceC"}
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-fno-omit-frame-pointer", "-g"]

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None or platform.system() != "Linux" or platform.machine() != "x86_64",
    reason="needs gcc on x86_64 Linux")


def _host(out: Path, flags=()) -> Path:
    return compile_host("native_loop", out, flags=("-Werror", *flags))


def _extract(fmu_dir: Path, where: Path, suffix: str = "") -> list[str]:
    """The three FMUs extracted (suffix FMI3_SUFFIX: the FMI 3.0 ones)."""
    dirs = []
    for inst, name in FMUS.items():
        d = where / f"{name}{suffix}"
        with zipfile.ZipFile(fmu_dir / f"{name}{suffix}.fmu") as z:
            z.extractall(d)
        dirs.append(str(d))
    return dirs


def _csv(text: str):
    lines = text.strip().splitlines()
    return np.rec.fromarrays(np.loadtxt(lines[1:], delimiter=",", ndmin=2).T, names=lines[0].split(","))


ZERO_POWER_20N = ["controller.mode=1", "disturbance.F_step=20", "disturbance.t_step=1"]


def test_closed_loop_in_c_without_python(fmu_dir, tmp_path):
    host = _host(tmp_path / "native_loop")
    dirs = _extract(fmu_dir, tmp_path)
    proc = subprocess.run([str(host), *dirs, "3", "0.001", *ZERO_POWER_20N], env={}, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "libpython mapped: no" in proc.stderr
    res = _csv(proc.stdout)
    # the native controller levitates the magnet: zero power, the 20 N step lifts it to 4.53 mm
    z = (res["plant.gap1"] + res["plant.gap2"] + res["plant.gap3"] + res["plant.gap4"]) / 4
    assert abs(z[900] - 5.49e-3) < 1e-8 and abs(z[-1] - 4.533e-3) < 1e-5 and z.min() > 4e-3
    assert np.abs(res["plant.i1"][-500:]).max() < 1e-3
    # the same numbers as the project's master with the native set (same Gauss-Seidel order)
    ref = simulate(scenarios.fig7(), FmuSet(fmu_dir, "native"))
    for col in res.dtype.names[1:]:
        assert np.array_equal(res[col], ref[col]), col


@pytest.mark.parametrize("version", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
def test_under_address_and_undefined_behaviour_sanitizers(fmu_dir, tmp_path, version):
    host = _host(tmp_path / "native_loop_asan", SANITIZE)
    suffix, folder = ("", "linux64") if version == 2 else (FMI3_SUFFIX, "x86_64-linux")
    dirs = _extract(fmu_dir, tmp_path, suffix)
    for inst, name in FMUS.items():      # the FMUs' binaries rebuilt from their sources, sanitized
        model = MODELS[name][0]
        lib = tmp_path / f"{name}{suffix}" / "binaries" / folder / f"{name}{suffix}.so"
        files = [str(f) for f in source_files(model, version) if f.suffix == ".c"]
        incl = sorted({f"-I{f.parent}" for f in source_files(model, version)})
        subprocess.run(["gcc", *CFLAGS, "-Werror", *SANITIZE, *incl, "-o", str(lib), *files, "-lm"], check=True)
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    proc = subprocess.run([str(host), *dirs, "2", "0.001", "--every", "100", "--bad-calls", "--state",
                           *ZERO_POWER_20N], env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-5000:]
    assert "bad calls: all refused" in proc.stderr
    assert "runtime error" not in proc.stderr and "AddressSanitizer" not in proc.stderr
    z = _csv(proc.stdout)["plant.gap1"]
    assert abs(z[-1] - 4.533e-3) < 2e-5


@pytest.mark.parametrize("seconds", [pytest.param(300, id="5min"),
                                     pytest.param(3600, id="1h", marks=pytest.mark.slow)])
def test_no_memory_growth(fmu_dir, tmp_path, seconds):
    host = _host(tmp_path / "native_loop")
    dirs = _extract(fmu_dir, tmp_path)
    proc = subprocess.run([str(host), *dirs, str(seconds), "0.001", "--every", "0", *ZERO_POWER_20N],
                          env={}, cwd=tmp_path, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    early, end = (int(x) for x in re.search(r"rss_kb after 10%: (\d+), at end: (\d+)", proc.stderr).groups())
    line = f"resident memory after 10 %: {early} kB, at the end: {end} kB"
    assert end - early <= 64, line      # kB: nothing allocated per step
