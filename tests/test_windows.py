"""Windows, for real, under wine: the native FMUs' ``x86_64-windows`` / ``win64`` DLLs, cross-compiled
by ``build_fmu.native`` with Debian's mingw-w64, run in the project's C hosts cross-compiled for
Windows too (``examples/c_host``, ``build_fmu.c_host.compile_host(..., cc="x86_64-w64-mingw32-gcc")``):

- the closed loop of the three native FMUs, FMI 2.0 and FMI 3.0 (``native_loop.exe``), against the
  Linux run of the same FMUs' Linux binaries;
- the C container ``MaglevClosedLoopC.fmu`` (``c_host.exe``: fmpy's ``container_fmu.dll`` loading the
  nested FMUs' win64 DLLs), against its Linux run;
- the pythonfmu controller, whose win64 library is the project's FMI guard: with no Windows Python
  here, fmi2Instantiate fails with the guard's message, and nothing crashes.

The tolerance. Windows and Linux run the same C code compiled by the same GCC (12.2) with the same
flags (``-O2 -ffp-contract=off``, SSE2 on both): the same IEEE operations. What differs is the C
library: the DLLs call msvcrt's ``exp``, ``log``, ``pow``, ``sin``, ``cos``, ``hypot`` (under wine,
Wine's msvcrt, whose maths come from musl), the Linux binaries glibc's. Those round a few arguments
differently in the last bit; the controller's design (the pole placement, the discretisation) turns
that into gains a few ulp apart, and the two loops part from the second sample on, by 4e-12 (gaps)
to 9e-11 (voltages) of each signal's largest magnitude (2.4e-14 m, 1.1e-10 A, 2.2e-10 V over the 3 s
zero-power run). So the runs must agree within 1e-9 of each signal's largest magnitude, the
project's "equal" for two hosts (``tests/system_runs.REL_TOL``), more than a thousand times below
the twins' 10 nm / 10 uA / 1 mV. And bit for bit where the arithmetic is the same: with one implementation of
those functions (``tests/same_math.c``, IEEE operations only) linked into both builds, the Windows
and Linux runs are equal to the last bit (a test below).

Needs ``gcc-mingw-w64-x86-64`` and ``wine`` (Debian 12: wine 8.0; ``.ci/run`` installs them); skips,
saying which is missing, where they are not. The wine prefix is ``build/wine`` (made on the first run,
about 10 s).
"""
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
from fmpy import supported_platforms
from fmpy.validation import validate_fmu

from build_fmu.c_host import compile_host, source_files_of
from build_fmu.native import FMI3_SUFFIX, fmi_function_names

ROOT = Path(__file__).resolve().parent.parent
MINGW = "x86_64-w64-mingw32-gcc"
OBJDUMP = "x86_64-w64-mingw32-objdump"
FMUS = {"plant": "MaglevPlantC", "controller": "MaglevControllerC", "disturbance": "LinearMotorDisturbanceC"}
ZERO_POWER_20N = ["controller.mode=1", "disturbance.F_step=20", "disturbance.t_step=1"]
#: Allowed difference between the Windows and the Linux run, relative to the signal's largest magnitude.
REL_TOL = 1e-9
#: bcryptprimitives.dll for wine 8.0, which has none: fmpy's container_fmu.dll (Rust) imports its
#: ProcessPrng (Windows 10 and later have it). This one takes the bytes from advapi32's RtlGenRandom.
BCRYPTPRIMITIVES = r"""
#include <windows.h>
BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);
__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T size)
{
    while (size > 0) {
        ULONG n = size > 0x40000000u ? 0x40000000u : (ULONG)size;
        if (!SystemFunction036(data, n)) return FALSE;
        data += n;
        size -= n;
    }
    return TRUE;
}
"""


#: Calls the FMI guard must refuse before it needs Python: a wrong GUID, Model Exchange, a resource
#: location that is not the FMU's. Prints each logged message; built for Linux and for Windows.
GUARD_PROBE = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2FunctionTypes.h"
#if defined(_WIN32)
#include <windows.h>
#define OPEN(p) ((void *)LoadLibraryA(p))
static void *sym(void *lib, const char *name) { void *p; FARPROC f = GetProcAddress((HMODULE)lib, name); memcpy(&p, &f, sizeof p); return p; }
#else
#include <dlfcn.h>
#define OPEN(p) dlopen(p, RTLD_NOW)
static void *sym(void *lib, const char *name) { return dlsym(lib, name); }
#endif
static void logger(fmi2ComponentEnvironment env, fmi2String inst, fmi2Status status, fmi2String cat,
                   fmi2String message, ...)
{
    (void)env; (void)cat;
    printf("%s %d %s\n", inst, (int)status, message);
}
int main(int argc, char **argv)
{
    /* argv: library, GUID, resources URI */
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2InstantiateTYPE *inst;
    void *lib;
    if (argc != 4 || !(lib = OPEN(argv[1]))) return 2;
    *(void **)&inst = sym(lib, "fmi2Instantiate");
    if (!inst) return 2;
    if (inst("wrong_guid", fmi2CoSimulation, "{not-this-one}", argv[3], &cb, 0, 0)) return 1;
    if (inst("model_exchange", fmi2ModelExchange, argv[2], argv[3], &cb, 0, 0)) return 1;
    if (inst("bad_uri", fmi2CoSimulation, argv[2], "http://example.org/resources", &cb, 0, 0)) return 1;
    return 0;
}
"""


def _wine() -> str | None:
    for cand in ("/usr/lib/wine/wine64", shutil.which("wine64"), shutil.which("wine")):
        if cand and Path(cand).is_file():
            return cand
    return None


def _missing() -> str | None:
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        return "compares the Windows build with the x86_64 Linux one: needs an x86_64 Linux machine"
    if shutil.which("gcc") is None:
        return "no gcc"
    if shutil.which(MINGW) is None or shutil.which(OBJDUMP) is None:
        return f"no {MINGW} (apt-get install gcc-mingw-w64-x86-64)"
    if _wine() is None:
        return "no wine (apt-get install wine64 wine; wine64 alone brings /usr/lib/wine/wine64)"
    return None


pytestmark = pytest.mark.skipif(_missing() is not None, reason=str(_missing()))


@pytest.fixture(scope="module")
def wine_env() -> dict:
    """wine's environment: its own prefix in build/wine, no debug output, no Mono or Gecko prompts."""
    prefix = ROOT / "build" / "wine"
    prefix.parent.mkdir(exist_ok=True)
    return {"WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml=",
            "HOME": os.environ.get("HOME", str(prefix.parent)), "PATH": "/usr/bin:/bin"}


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, Path]:
    """The C hosts for Linux and for Windows, and the bcryptprimitives.dll wine 8.0 lacks beside them."""
    where = tmp_path_factory.mktemp("hosts")
    out = {}
    for name in ("native_loop", "c_host"):
        out[name] = compile_host(name, where / name, flags=("-Werror",))
        out[name + ".exe"] = compile_host(name, where / f"{name}.exe", cc=MINGW, flags=("-Werror",))
    src = where / "bcryptprimitives.c"
    src.write_text(BCRYPTPRIMITIVES)
    subprocess.run([MINGW, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-s", "-static-libgcc",
                    "-o", str(where / "bcryptprimitives.dll"), str(src), "-ladvapi32"], check=True)
    return out


@pytest.fixture(scope="module")
def extracted(native, tmp_path_factory) -> dict[int, list[Path]]:
    """{FMI version: [plant, controller, disturbance] extracted folders} of the session's build."""
    where = tmp_path_factory.mktemp("extracted")
    dirs = {2: [], 3: []}
    for version, suffix in ((2, ""), (3, FMI3_SUFFIX)):
        for name in FMUS.values():
            d = where / f"{name}{suffix}"
            with zipfile.ZipFile(native / f"{name}{suffix}.fmu") as z:
                z.extractall(d)
            dirs[version].append(d)
    return dirs


def _csv(text: str):
    lines = text.strip().splitlines()
    return np.rec.fromarrays(np.loadtxt(lines[1:], delimiter=",", ndmin=2).T, names=lines[0].strip().split(","))


def _run(cmd, env=None, cwd=None, ok=True):
    proc = subprocess.run([str(c) for c in cmd], env=env if env is not None else {}, cwd=cwd,
                          capture_output=True, text=True, timeout=600)
    if ok:
        assert proc.returncode == 0, f"{' '.join(map(str, cmd))}\n{proc.stderr[-3000:]}"
    return proc


def _loop(hosts, wine_env, dirs, windows: bool, args=(), stop: float = 3.0):
    """The zero-power closed loop (20 N from 1 s) of the FMUs ``dirs``: (CSV rows, stderr)."""
    loop = [*dirs, str(stop), "0.001", *args, *ZERO_POWER_20N]
    if windows:
        proc = _run([_wine(), hosts["native_loop.exe"], *loop], wine_env, cwd=hosts["native_loop.exe"].parent)
    else:
        proc = _run([hosts["native_loop"], *loop])
    return _csv(proc.stdout), proc.stderr


def _assert_equal_within(win, lin, names, rel=REL_TOL) -> dict:
    assert np.array_equal(win["time"], lin["time"])
    diff = {}
    for n in names:
        scale = float(np.abs(lin[n]).max())
        diff[n] = float(np.abs(win[n] - lin[n]).max())
        assert diff[n] <= rel * scale, f"{n}: Windows - Linux = {diff[n]:.3g}, allowed {rel} x {scale:.3g}"
    return diff


def _dll_imports_and_exports(dll: Path) -> tuple[set, set]:
    out = subprocess.run([OBJDUMP, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    imports = set(re.findall(r"DLL Name: (\S+)", out))
    table = out.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0] if "[Ordinal/Name Pointer]" in out else ""
    exports = set(re.findall(r"\]\s+(\w+)", table))
    return imports, exports


SIGNALS = [f"plant.gap{k}" for k in range(1, 5)] + [f"plant.i{k}" for k in range(1, 5)] + \
          [f"controller.e{k}" for k in range(1, 5)]


def test_every_native_fmu_and_the_containers_nested_ones_carry_three_platforms(native, tmp_path):
    for version, suffix in ((2, ""), (3, FMI3_SUFFIX)):
        folders = ("linux64", "aarch64-linux", "win64") if version == 2 else \
            ("x86_64-linux", "aarch64-linux", "x86_64-windows")
        for name in FMUS.values():
            ident = name + suffix
            fmu = native / f"{ident}.fmu"
            with zipfile.ZipFile(fmu) as z:
                binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
                dll = z.read(f"binaries/{folders[2]}/{ident}.dll")
            assert binaries == sorted(f"binaries/{f}/{ident}{'.dll' if 'win' in f else '.so'}" for f in folders)
            # PE32+ for x86-64 (machine 0x8664), importing only the system's KERNEL32 and msvcrt,
            # exporting the FMI functions and nothing else
            pe = int.from_bytes(dll[0x3C:0x40], "little")
            assert dll[:2] == b"MZ" and dll[pe:pe + 4] == b"PE\0\0"
            assert int.from_bytes(dll[pe + 4:pe + 6], "little") == 0x8664
            (tmp_path / f"{ident}.dll").write_bytes(dll)
            imports, exports = _dll_imports_and_exports(tmp_path / f"{ident}.dll")
            assert {i.lower() for i in imports} == {"kernel32.dll", "msvcrt.dll"}, (ident, imports)
            assert exports and exports <= fmi_function_names(version), (ident, exports - fmi_function_names(version))
            assert {"c-code", "linux64", "win64"} <= set(supported_platforms(str(fmu)))
            assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(native / "MaglevClosedLoopC.fmu") as z:
        nested = {n for n in z.namelist() if n.startswith("resources/") and "/binaries/" in n and not n.endswith("/")}
    assert nested == {f"resources/{name}/binaries/{f}/{name}{'.dll' if f == 'win64' else '.so'}"
                      for name in FMUS.values() for f in ("linux64", "aarch64-linux", "win64")}


@pytest.mark.parametrize("version", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
def test_closed_loop_under_wine_matches_linux(hosts, wine_env, extracted, version):
    win, err = _loop(hosts, wine_env, extracted[version], windows=True)
    folder = "win64" if version == 2 else "x86_64-windows"
    assert f"FMI {version}.0, binaries/{folder}" in err and "libpython mapped: no" in err
    lin, lerr = _loop(hosts, wine_env, extracted[version], windows=False)
    assert f"FMI {version}.0, binaries/{'linux64' if version == 2 else 'x86_64-linux'}" in lerr
    # the Windows build levitates the magnet: 5.49 mm before, the 20 N step lifts it to the zero-power
    # gap for m g + 20 N (4.533 mm), the currents back to zero
    z = sum(win[f"plant.gap{k}"] for k in range(1, 5)) / 4
    assert abs(z[900] - 5.49e-3) < 1e-8 and abs(z[-1] - 4.533e-3) < 1e-5 and z.min() > 4e-3
    assert np.abs(win["plant.i1"][-500:]).max() < 1e-3
    diff = _assert_equal_within(win, lin, SIGNALS)
    print(f"FMI {version}.0 Windows - Linux: gap {max(diff[n] for n in SIGNALS[:4]):.3g} m, "
          f"current {max(diff[n] for n in SIGNALS[4:8]):.3g} A, voltage {max(diff[n] for n in SIGNALS[8:]):.3g} V")


def test_windows_and_linux_do_the_same_arithmetic_given_the_same_maths(hosts, wine_env, extracted, tmp_path):
    """With one implementation of exp, log, pow, sin, cos, hypot (tests/same_math.c) linked into the
    Windows and the Linux binaries of the same sources, the two loops are equal to the bit: the
    difference the test above allows is the C libraries', nothing of the FMUs' own code. (-O1 for a
    quicker build: any level gives the same IEEE operations on both, as long as it is the same.)"""
    math_src = Path(__file__).with_name("same_math.c")
    objects = {}
    for target, cc in (("linux", "gcc"), ("windows", MINGW)):
        objects[target] = tmp_path / f"same_math_{target}.o"
        subprocess.run([cc, "-std=c99", "-O2", "-fno-builtin", "-ffp-contract=off", *(["-fPIC"] if target == "linux" else []),
                        "-c", "-o", str(objects[target]), str(math_src)], check=True)
    dirs, builds = [], []
    for d in extracted[2]:
        copy = tmp_path / d.name
        shutil.copytree(d, copy)
        sources = [str(s) for s in source_files_of(copy)]
        ident = d.name
        builds.append(["gcc", "-std=c99", "-O1", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off",
                       "-o", str(copy / "binaries" / "linux64" / f"{ident}.so"), *sources, str(objects["linux"]), "-lm"])
        builds.append([MINGW, "-std=c99", "-O1", "-shared", "-ffp-contract=off", "-static-libgcc",
                       "-D__USE_MINGW_ANSI_STDIO=1", "-Wno-format", "-o", str(copy / "binaries" / "win64" / f"{ident}.dll"),
                       *sources, str(objects["windows"]), "-lm"])
        dirs.append(copy)
    procs = [subprocess.Popen(cmd) for cmd in builds]       # the six libraries side by side
    assert all(p.wait() == 0 for p in procs)
    for copy in dirs:
        imports = subprocess.run([OBJDUMP, "-p", str(copy / "binaries" / "win64" / f"{copy.name}.dll")],
                                 capture_output=True, text=True, check=True).stdout
        # the DLL takes none of those functions from msvcrt
        assert not re.search(r"\b(exp|log|pow|sin|cos|_hypot|hypot)\b", imports.split("DLL Name: msvcrt.dll", 1)[1])
    win, _ = _loop(hosts, wine_env, dirs, windows=True)
    lin, _ = _loop(hosts, wine_env, dirs, windows=False)
    for n in SIGNALS:
        assert np.array_equal(win[n], lin[n]), f"{n}: Windows and Linux part with the same maths"


def test_windows_build_refuses_bad_calls_and_moves_its_state(hosts, wine_env, extracted):
    moved, err = _loop(hosts, wine_env, extracted[3], windows=True, args=["--every", "100", "--bad-calls", "--state"],
                       stop=2.0)
    assert "bad calls: all refused" in err
    plain, _ = _loop(hosts, wine_env, extracted[3], windows=True, args=["--every", "100"], stop=2.0)
    for col in plain.dtype.names:
        assert np.array_equal(moved[col], plain[col]), col


def test_c_container_under_wine_matches_linux(native, hosts, wine_env, tmp_path):
    loop = tmp_path / "MaglevClosedLoopC"
    with zipfile.ZipFile(native / "MaglevClosedLoopC.fmu") as z:
        z.extractall(loop)
    names = ["plant.z", *SIGNALS]
    args = [loop, "6", "0.001", *names]      # the container's default experiment: fig11, 6 s
    win = _csv(_run([_wine(), hosts["c_host.exe"], *args], wine_env, cwd=hosts["c_host.exe"].parent).stdout)
    lin = _csv(_run([hosts["c_host"], *args]).stdout)
    # the demo's semi-zero-power run: the 20 N from 1 s lifts the magnet to 4.5335 mm, currents back to zero
    assert abs(win["plant.z"][-1] - 4.5335e-3) < 2e-5 and win["plant.z"].min() > 4e-3
    assert max(abs(win[f"plant.i{k}"][-1]) for k in range(1, 5)) < 1e-4
    _assert_equal_within(win, lin, names)


def test_pythonfmu_controller_under_wine_fails_with_the_guards_message(native, hosts, wine_env, tmp_path):
    """No Windows Python here: the guard (the FMU's win64 library) cannot load pythonfmu's DLL, which
    imports python3.dll, and fmi2Instantiate fails with its message; the host exits normally."""
    unzip = tmp_path / "MaglevController"
    with zipfile.ZipFile(native / "MaglevController.fmu") as z:
        z.extractall(unzip)
    dll = unzip / "binaries" / "win64" / "MaglevController.dll"
    imports, exports = _dll_imports_and_exports(dll)
    assert {i.lower() for i in imports} == {"kernel32.dll", "msvcrt.dll"} and "fmi2Instantiate" in exports
    stock_imports, _ = _dll_imports_and_exports(unzip / "binaries" / "win64" / "MaglevController_pythonfmu.dll")
    assert "python3.dll" in stock_imports
    proc = _run([_wine(), hosts["c_host.exe"], unzip, "0.01", "0.001", "e1"], wine_env,
                cwd=hosts["c_host.exe"].parent, ok=False)
    assert proc.returncode == 3, proc.stderr[-2000:]       # the host's "fmi2Instantiate failed", no crash
    assert "fmi2Instantiate failed: cannot load pythonfmu's library" in proc.stderr
    assert "no python3.dll found" in proc.stderr and "64-bit Python 3 with numpy and scipy" in proc.stderr
    assert "native FMUs, *C.fmu and the container MaglevClosedLoopC.fmu, need no Python" in proc.stderr
    assert "Unhandled exception" not in proc.stderr and "page fault" not in proc.stderr


def test_the_win64_guard_refuses_as_the_linux64_one(native, wine_env, tmp_path):
    """The guard's refusals before any Python is needed, Windows under wine and Linux: the same
    messages, word for word."""
    from xml.etree import ElementTree
    from build_fmu.c_host import FMI_INCLUDE
    unzip = tmp_path / "MaglevController"
    with zipfile.ZipFile(native / "MaglevController.fmu") as z:
        z.extractall(unzip)
    guid = ElementTree.parse(unzip / "modelDescription.xml").getroot().get("guid")
    src = tmp_path / "guard_probe.c"
    src.write_text(GUARD_PROBE)
    flags = ["-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", f"-I{FMI_INCLUDE}"]
    subprocess.run(["gcc", *flags, "-o", str(tmp_path / "probe"), str(src), "-ldl"], check=True)
    subprocess.run([MINGW, *flags, "-o", str(tmp_path / "probe.exe"), str(src)], check=True)
    lin = _run([tmp_path / "probe", unzip / "binaries" / "linux64" / "MaglevController.so", guid,
                (unzip / "resources").as_uri()])
    win_uri = "file:///Z:" + (unzip / "resources").as_posix()
    win = _run([_wine(), tmp_path / "probe.exe", unzip / "binaries" / "win64" / "MaglevController.dll", guid, win_uri],
               wine_env, cwd=tmp_path)
    lines = {"linux": lin.stdout.strip().splitlines(), "windows": win.stdout.strip().splitlines()}
    assert len(lines["linux"]) == 3 and all(" 3 fmi2Instantiate refused: " in x for x in lines["linux"]), lin.stdout
    assert "the GUID '{not-this-one}' is not this FMU's" in lines["linux"][0]
    assert "co-simulation only" in lines["linux"][1] and "not a file URI" in lines["linux"][2]
    assert lines["windows"] == lines["linux"]
