"""Another platform, for real: the native FMUs carry ``binaries/aarch64-linux`` (FMI 3.0's platform
tuple, which FMI 2.0.4 says to use for a platform FMI 2.0 names none for), cross-compiled by
``build_fmu.native`` with Debian's ``aarch64-linux-gnu-gcc``, and the closed loop of that build runs
under ``qemu-aarch64`` in the C host compiled for aarch64 too (``examples/c_host/native_loop.c``),
against the x86_64 run of the same FMUs. (Windows: tests/test_windows.py.)

Tolerances are the twins' (10 nm gap, 10 uA current, 1 mV voltage). The binaries are compiled
with ``-ffp-contract=off`` (``build_fmu.native.CFLAGS``), so no multiply-add is fused on either
machine and the two builds do the same arithmetic; what is left is the C library: glibc's
``hypot`` takes a fused multiply-add path on aarch64 that its x86_64 build does not (exp, log, pow,
sin, cos agree to the bit). A test shows it: with one and the same ``hypot`` preloaded into both
processes, the two runs are equal to the bit.

Needs ``gcc-aarch64-linux-gnu``, ``libc6-dev-arm64-cross`` and ``qemu-user`` (Debian; ``.ci/run``
installs them); skips, saying which is missing, where they are not there.
"""
from __future__ import annotations

import platform
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import supported_platforms
from fmpy.validation import validate_fmu

from build_fmu.c_host import compile_host
from build_fmu.native import CFLAGS, FMI3_SUFFIX, cross_compilers

CROSS_CC = "aarch64-linux-gnu-gcc"
SYSROOT = Path("/usr/aarch64-linux-gnu")
QEMU = "qemu-aarch64"
FMUS = {"plant": "MaglevPlantC", "controller": "MaglevControllerC", "disturbance": "LinearMotorDisturbanceC"}
ZERO_POWER_20N = ["controller.mode=1", "disturbance.F_step=20", "disturbance.t_step=1"]
#: The twins' tolerances: gap (m), current (A), voltage (V).
TOLERANCE = {"gap": 10e-9, "i": 10e-6, "e": 1e-3}
#: hypot as one C expression, compiled for both machines (the only libm call they differ in).
SAME_HYPOT = "#include <math.h>\ndouble hypot(double x, double y) { x = fabs(x); y = fabs(y); return sqrt(x * x + y * y); }\n"


def _missing() -> str | None:
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        return "compares an aarch64 build with the x86_64 one: needs an x86_64 Linux machine"
    if shutil.which("gcc") is None:
        return "no gcc"
    if shutil.which(CROSS_CC) is None:
        return f"no {CROSS_CC} (apt-get install gcc-aarch64-linux-gnu libc6-dev-arm64-cross)"
    if not (SYSROOT / "lib" / "ld-linux-aarch64.so.1").exists():
        return f"no aarch64 C library in {SYSROOT} (apt-get install libc6-dev-arm64-cross)"
    if shutil.which(QEMU) is None:
        return f"no {QEMU} (apt-get install qemu-user)"
    return None


pytestmark = pytest.mark.skipif(_missing() is not None, reason=str(_missing()))


@pytest.fixture(scope="module")
def fmus(native) -> Path:
    """The native FMUs, FMI 2.0 and 3.0, of the session's ``python -m build_fmu``."""
    return native


@pytest.fixture(scope="module")
def extracted(fmus, tmp_path_factory) -> dict[int, list[str]]:
    """{FMI version: [plant, controller, disturbance] extracted folders}."""
    where = tmp_path_factory.mktemp("extracted")
    dirs = {2: [], 3: []}
    for version, suffix in ((2, ""), (3, FMI3_SUFFIX)):
        for name in FMUS.values():
            d = where / f"{name}{suffix}"
            with zipfile.ZipFile(fmus / f"{name}{suffix}.fmu") as z:
                z.extractall(d)
            dirs[version].append(str(d))
    return dirs


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, Path]:
    where = tmp_path_factory.mktemp("hosts")
    return {"x86_64": compile_host("native_loop", where / "native_loop", flags=("-Werror",)),
            "aarch64": compile_host("native_loop", where / "native_loop_aarch64", cc=CROSS_CC,
                                    flags=("-Werror",))}


def _run(hosts, arch: str, dirs, args=(), preload: Path | None = None, stop: float = 3.0):
    """The closed loop (zero power, 20 N step at 1 s) in the host of ``arch``: (CSV rows, stderr)."""
    loop = [*dirs, str(stop), "0.001", *args, *ZERO_POWER_20N]
    if arch == "x86_64":
        cmd, env = [str(hosts[arch]), *loop], ({"LD_PRELOAD": str(preload)} if preload else {})
    else:
        cmd = [QEMU, "-L", str(SYSROOT), *(["-E", f"LD_PRELOAD={preload}"] if preload else []),
               str(hosts[arch]), *loop]
        env = {}
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stderr[-3000:]}"
    lines = proc.stdout.strip().splitlines()
    res = np.rec.fromarrays(np.loadtxt(lines[1:], delimiter=",", ndmin=2).T, names=lines[0].split(","))
    return res, proc.stderr


def _differences(a, b) -> dict[str, float]:
    """Largest difference of the gaps, currents and voltages of two runs."""
    groups = {"gap": [f"plant.gap{k}" for k in range(1, 5)], "i": [f"plant.i{k}" for k in range(1, 5)],
              "e": [f"controller.e{k}" for k in range(1, 5)]}
    return {g: max(float(np.abs(a[c] - b[c]).max()) for c in cols) for g, cols in groups.items()}


def test_the_build_cross_compiles_the_fmus_for_aarch64(fmus, tmp_path):
    assert "aarch64-linux" in cross_compilers()
    for name in FMUS.values():
        for suffix, own in ((FMI3_SUFFIX, "x86_64-linux"), ("", "linux64")):
            fmu = fmus / f"{name}{suffix}.fmu"
            with zipfile.ZipFile(fmu) as z:
                folders = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/")}
                elf = z.read(f"binaries/aarch64-linux/{name}{suffix}.so")
                mine = z.read(f"binaries/{own}/{name}{suffix}.so")
            assert {"aarch64-linux", own} <= folders
            # ELF, 64-bit, little endian, a shared object (e_type 3) for EM_AARCH64 (183); and x86-64 (62)
            assert elf[:4] == b"\x7fELF" and elf[4] == 2 and elf[5] == 1
            assert int.from_bytes(elf[16:18], "little") == 3 and int.from_bytes(elf[18:20], "little") == 183
            assert int.from_bytes(mine[18:20], "little") == 62
            assert {"c-code", "linux64"} <= set(supported_platforms(str(fmu)))   # fmpy 0.3 names no aarch64
            assert validate_fmu(str(fmu)) == []


def test_fmutool_checks_the_fmus_with_their_three_platforms(fmus):
    pytest.importorskip("fmu_manipulation_toolbox", reason="fmu-manipulation-toolbox (pip install -e '.[test]')")
    import sys
    exe = shutil.which("fmutool") or str(Path(sys.executable).parent / "fmutool")
    for name in FMUS.values():
        for suffix, version in ((FMI3_SUFFIX, 3), ("", 2)):
            proc = subprocess.run([exe, "-input", str(fmus / f"{name}{suffix}.fmu"), "-check"],
                                  capture_output=True, text=True, timeout=300)
            out = proc.stdout + proc.stderr
            assert proc.returncode == 0 and f"No semantic error against the FMI-{version} standard" in out, out
            assert "ERROR" not in out and "WARNING" not in out, out


def test_fmi3_loop_in_c_equals_the_fmi2_loop(hosts, extracted):
    """The same C, the same compiler, the same machine: the FMI 3.0 FMUs give the FMI 2.0 ones' numbers."""
    three, err = _run(hosts, "x86_64", extracted[3])
    two, _ = _run(hosts, "x86_64", extracted[2])
    assert "FMI 3.0, binaries/x86_64-linux" in err
    for col in two.dtype.names:
        assert np.array_equal(three[col], two[col]), col


@pytest.mark.parametrize("version", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
def test_aarch64_closed_loop_under_qemu_matches_x86_64(hosts, extracted, version):
    arm, err = _run(hosts, "aarch64", extracted[version])
    assert f"FMI {version}.0, binaries/aarch64-linux" in err and "libpython mapped: no" in err
    x86, _ = _run(hosts, "x86_64", extracted[version])
    assert np.array_equal(arm["time"], x86["time"])
    # the aarch64 build levitates the magnet: 5.49 mm before, the 20 N step lifts it to 4.533 mm
    # (the operating point of zero power under 20 N), its currents back to zero
    z = sum(arm[f"plant.gap{k}"] for k in range(1, 5)) / 4
    assert abs(z[900] - 5.49e-3) < 1e-8 and abs(z[-1] - 4.533e-3) < 1e-5 and z.min() > 4e-3
    assert np.abs(arm["plant.i1"][-500:]).max() < 1e-3
    diff = _differences(arm, x86)
    assert all(diff[g] <= TOLERANCE[g] for g in TOLERANCE), f"aarch64 - x86_64: {diff}, tolerances {TOLERANCE}"


def test_aarch64_does_x86_64s_arithmetic_to_the_bit_given_the_same_hypot(hosts, extracted, tmp_path):
    """-ffp-contract=off leaves one difference between the two builds: glibc's hypot (aarch64's
    fuses a multiply-add). With one hypot in both processes, the runs agree to the bit; a fused
    multiply-add anywhere in the FMUs' code (e.g. built with -ffp-contract=fast) would part them."""
    assert "-ffp-contract=off" in CFLAGS
    src = tmp_path / "hypot.c"
    src.write_text(SAME_HYPOT)
    libs = {}
    for arch, cc in (("x86_64", "gcc"), ("aarch64", CROSS_CC)):
        libs[arch] = tmp_path / f"hypot_{arch}.so"
        subprocess.run([cc, "-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-o", str(libs[arch]),
                        str(src), "-lm"], check=True)
    x86, _ = _run(hosts, "x86_64", extracted[3], preload=libs["x86_64"])
    arm, _ = _run(hosts, "aarch64", extracted[3], preload=libs["aarch64"])
    diff = _differences(arm, x86)
    assert diff == {"gap": 0.0, "i": 0.0, "e": 0.0}, f"aarch64 - x86_64 with the same hypot: {diff}"


def test_aarch64_build_refuses_bad_calls_and_moves_its_state(hosts, extracted):
    """Under qemu, the aarch64 FMUs refuse every call a host must not make, with an error status,
    and a state serialised halfway and restored into fresh instances changes nothing."""
    moved, err = _run(hosts, "aarch64", extracted[3], ["--every", "100", "--bad-calls", "--state"], stop=2.0)
    assert "bad calls: all refused" in err
    plain, _ = _run(hosts, "aarch64", extracted[3], ["--every", "100"], stop=2.0)
    for col in plain.dtype.names:
        assert np.array_equal(moved[col], plain[col]), col


def test_a_host_for_aarch64_names_the_binary_an_fmu_lacks(hosts, extracted, tmp_path):
    """An FMU without binaries/aarch64-linux: the aarch64 host refuses it, naming what is missing."""
    dirs = []
    for d in extracted[2]:
        copy = tmp_path / Path(d).name
        shutil.copytree(d, copy)
        shutil.rmtree(copy / "binaries" / "aarch64-linux")
        dirs.append(str(copy))
    proc = subprocess.run([QEMU, "-L", str(SYSROOT), str(hosts["aarch64"]), *dirs, "0.01", "0.001"],
                          env={}, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and proc.stdout == ""
    assert "binaries/aarch64-linux/MaglevPlantC.so" in proc.stderr and "no binary for aarch64-linux" in proc.stderr
