"""Source FMUs that build into any program (docs/native-platforms.md, "Source FMUs").

A tool that imports source FMUs (a real-time target, dSPACE, a Modelica tool) compiles their
``sources/`` into its own executable, several FMUs together. So each native FMU's ``sources/`` and
its lists of them (modelDescription.xml's ``SourceFiles``, ``sources/buildDescription.xml``) hold
exactly what its library needs, with no ``main``; the FMI functions carry the importer's
``FMI2_FUNCTION_PREFIX`` / ``FMI3_FUNCTION_PREFIX``; every other external symbol carries the FMU's
own prefix (its model identifier, through the generated ``<id>_symbols.h``). Checked here with
``nm``, and by linking the three source FMUs of a set and a C host into one static executable, each
FMU with its own prefix, with gcc and with clang at ``-std=c99 -Wall -Wextra -pedantic -Werror``.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from build_fmu.c_host import STATIC_PREFIXES, compile_host, compile_sources, link_static, source_files_of
from build_fmu.native import FMI3_SUFFIX, fmi_function_names, symbols_header_name

FMUS = {"plant": "MaglevPlantC", "controller": "MaglevControllerC", "disturbance": "LinearMotorDisturbanceC"}
ZERO_POWER_20N = ["controller.mode=1", "disturbance.F_step=20", "disturbance.t_step=1"]
COMPILERS = [c for c in ("gcc", "clang")]


def _has_static_libc(cc: str) -> bool:
    r = subprocess.run([cc, "-print-file-name=libc.a"], capture_output=True, text=True)
    return r.returncode == 0 and Path(r.stdout.strip()).is_file()


@pytest.fixture(scope="module")
def extracted(native, tmp_path_factory) -> dict[int, dict[str, Path]]:
    """{FMI version: {instance: extracted folder}} of the session's native FMUs."""
    where = tmp_path_factory.mktemp("source_fmus")
    dirs = {2: {}, 3: {}}
    for version, suffix in ((2, ""), (3, FMI3_SUFFIX)):
        for inst, name in FMUS.items():
            d = where / f"{name}{suffix}"
            with zipfile.ZipFile(native / f"{name}{suffix}.fmu") as z:
                z.extractall(d)
            dirs[version][inst] = d
    return dirs


def _all(extracted):
    return [(v, inst, d) for v, ds in extracted.items() for inst, d in ds.items()]


def _defined_externals(objects) -> dict[str, set[str]]:
    out = subprocess.run(["nm", "-A", "-g", "--defined-only", "-P", *map(str, objects)], capture_output=True,
                         text=True, check=True).stdout
    found = {}
    for line in out.splitlines():
        where, _, rest = line.rpartition(": ")
        name, kind = rest.split()[:2]
        found.setdefault(Path(where).name, set()).add(name)
    return found


def test_sources_hold_exactly_what_the_library_needs_and_no_main(extracted):
    for version, inst, d in _all(extracted):
        listed = source_files_of(d)
        on_disk = sorted(p.name for p in (d / "sources").glob("*.c"))
        assert sorted(p.name for p in listed) == on_disk, (d.name, on_disk)
        assert "bench_controller.c" not in on_disk
        for src in listed:
            assert not re.search(r"^\s*int\s+main\s*\(", src.read_text(), re.M), src
            # each .c file includes the FMU's symbol header first
            assert src.read_text().startswith(f'#include "{symbols_header_name(d.name)}"'), src
        assert (d / "sources" / symbols_header_name(d.name)).is_file()
        # every header the sources include is in sources/ (flat: no include folder needed)
        for f in (d / "sources").iterdir():
            for h in re.findall(r'^\s*#\s*include\s+"([^"]+)"', f.read_text(), re.M):
                assert (d / "sources" / h).is_file(), (f.name, h)


def test_the_benchmark_keeps_its_main_outside_the_fmus():
    from build_fmu.native import NATIVE, is_program, source_files
    bench = NATIVE / "controller" / "bench_controller.c"
    assert bench.is_file() and is_program(bench)
    assert bench not in source_files("controller", 2) and bench not in source_files("controller", 3)


@pytest.mark.parametrize("prefixed", [False, True], ids=["no prefix", "FMI prefix"])
def test_every_external_symbol_is_an_fmi_function_or_carries_the_fmus_prefix(extracted, tmp_path, prefixed):
    """nm on each FMU's sources compiled as a tool compiles them: without FMI2_FUNCTION_PREFIX the
    FMI functions keep their names, with it they carry it; everything else starts with <id>_."""
    for version, inst, d in _all(extracted):
        prefix = "tool_" if prefixed else ""
        objects = compile_sources(d, prefix, tmp_path / f"{d.name}-{prefixed}", optimise="-O0")
        symbols = set().union(*_defined_externals(objects).values())
        fmi = fmi_function_names(version)
        own = {s for s in symbols if s.startswith(d.name + "_")}
        api = symbols - own
        assert api <= {prefix + f for f in fmi}, (d.name, sorted(api - {prefix + f for f in fmi}))
        assert {prefix + f"fmi{version}{f}" for f in ("DoStep", "FreeInstance", "GetFloat64" if version == 3
                                                         else "GetReal")} <= api, d.name
        assert "main" not in symbols and own, d.name


@pytest.mark.parametrize("cc", COMPILERS)
@pytest.mark.parametrize("version", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
def test_three_source_fmus_and_a_host_link_into_one_static_program(extracted, native, tmp_path, cc, version):
    if shutil.which(cc) is None:
        pytest.skip(f"no {cc} (apt-get install {cc})")
    if not _has_static_libc(cc):
        pytest.skip("no static C library (libc.a: apt-get install libc6-dev)")
    dirs = extracted[version]
    program = link_static(dirs, tmp_path / f"native_loop_static_{cc}")
    assert "statically linked" in subprocess.run(["file", str(program)], capture_output=True, text=True).stdout
    # one copy of each FMU: the FMI functions with the instance's prefix, the rest with the FMU's own
    symbols = subprocess.run(["nm", "-g", "--defined-only", "-P", str(program)], capture_output=True, text=True,
                             check=True).stdout
    names = {line.split()[0] for line in symbols.splitlines()}
    for inst, d in dirs.items():
        p = STATIC_PREFIXES[inst]
        assert {p + f"fmi{version}{f}" for f in ("Instantiate" if version == 2 else "InstantiateCoSimulation",
                                                 "DoStep", "FreeInstance")} <= names
        assert any(n.startswith(d.name + "_") for n in names)
    fmi = {f for f in names if re.match(r"fmi[23][A-Z]", f)}
    assert not fmi, f"FMI functions without a prefix in the program: {sorted(fmi)[:5]}"
    order = [str(dirs[i]) for i in ("plant", "controller", "disturbance")]
    run = subprocess.run([str(program), *order, "3", "0.001", *ZERO_POWER_20N], env={}, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    # the same numbers as the FMUs' own binaries loaded by the same host
    host = compile_host("native_loop", tmp_path / "native_loop", flags=("-Werror",))
    ref = subprocess.run([str(host), *order, "3", "0.001", *ZERO_POWER_20N], env={}, capture_output=True,
                         text=True, timeout=300)
    assert ref.returncode == 0, ref.stderr[-3000:]
    lines = run.stdout.strip().splitlines()
    res = np.rec.fromarrays(np.loadtxt(lines[1:], delimiter=",", ndmin=2).T, names=lines[0].split(","))
    z = sum(res[f"plant.gap{k}"] for k in range(1, 5)) / 4
    assert abs(z[900] - 5.49e-3) < 1e-8 and abs(z[-1] - 4.533e-3) < 1e-5 and z.min() > 4e-3
    if cc == "gcc":     # the same compiler and flags as the FMUs' binaries: the same bits
        assert run.stdout == ref.stdout
    else:               # clang: another compiler's code, the twins' tolerances
        ref_lines = ref.stdout.strip().splitlines()
        other = np.loadtxt(ref_lines[1:], delimiter=",", ndmin=2)
        mine = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
        d = np.abs(mine - other)
        assert d[:, 1:5].max() < 10e-9 and d[:, 5:9].max() < 10e-6 and d[:, 9:13].max() < 1e-3


def test_fmpys_source_build_works_on_each_fmu(extracted, tmp_path):
    """fmpy.build.build_platform_binary (fmpy 0.3.32: CMake, the files the FMU lists) rebuilds each
    FMU's binary for this machine, warning-free, and the binary gives the shipped one's numbers to the
    bit (CMake's -O3 against the build's -O2: no fused multiply-add either way on x86_64)."""
    if shutil.which("cmake") is None:
        pytest.skip("no cmake: fmpy's source build needs it")
    from fmpy import simulate_fmu
    from fmpy.build import build_platform_binary
    for version, inst, d in _all(extracted):
        copy = tmp_path / d.name
        shutil.copytree(d, copy)
        folder = "linux64" if version == 2 else "x86_64-linux"
        built = copy / "binaries" / folder / f"{d.name}.so"
        built.unlink()
        (tmp_path / f"build-{d.name}").mkdir()
        build_platform_binary(copy, build_dir=tmp_path / f"build-{d.name}", all_warnings=True,
                              cmake_options={"CMAKE_COMPILE_WARNING_AS_ERROR:BOOL": "ON",
                                             "CMAKE_SHARED_LINKER_FLAGS": "-lm"})
        assert built.is_file()
        params = {"F_step": 3.0} if inst == "disturbance" else {"e1": 0.1} if inst == "plant" else \
            {"gap1": 5.6e-3, "gap2": 5.6e-3, "gap3": 5.6e-3, "gap4": 5.6e-3}
        res = simulate_fmu(str(copy), stop_time=0.01, output_interval=1e-3, start_values=params)
        ref = simulate_fmu(str(d), stop_time=0.01, output_interval=1e-3, start_values=params)
        for col in ref.dtype.names:
            assert np.array_equal(res[col], ref[col]), (d.name, col)


def test_a_missing_cross_compiler_is_said_with_what_to_install(tmp_path):
    """The build names each platform it skips and how to get its compiler (here: a Windows compiler
    that does not exist)."""
    import sys
    env = {"PATH": "/usr/bin:/bin", "CC_x86_64_windows": "no-such-mingw-gcc", "HOME": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-c", "from build_fmu.native import cross_compilers; "
                           "print(sorted(cross_compilers()))"], cwd=Path(__file__).resolve().parent.parent,
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "x86_64-windows" not in proc.stdout
    assert ("no no-such-mingw-gcc: the native FMUs carry no binaries/x86_64-windows (FMI 3.0) and binaries/win64 "
            "(FMI 2.0) (on Debian: apt-get install gcc-mingw-w64-x86-64; elsewhere set CC_x86_64_windows") in proc.stderr
