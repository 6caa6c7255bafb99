"""Build the replay images of the controller: Cortex-M7 (mps2-an500, FPv5 double precision) and
Cortex-M4F (mps2-an386, doubles in software), with arm-none-eabi-gcc and newlib-nano, and the same
harness for the host (the reference of the bit-for-bit comparison).

    python -m native.embedded.build [--out build/embedded] [--node-cache N]

Each target goes to OUT/<target>/: harness.elf, harness.map, and obj/ with every object's
-fstack-usage (.su) and -fcallgraph-info=su (.ci) files, which native.embedded.budgets reads. The
host harness is OUT/host/harness. Where arm-none-eabi-gcc or newlib-nano is missing the build says
what it skipped and how to get it, and builds the host harness alone.

The controller's sources are built unchanged (native/controller, native/common) with
-std=c99 -ffp-contract=off, as the FMUs are; MGL_NODE_CACHE (the node design cache,
supervisor.h) is set to NODE_CACHE, 4 by default: the four nodes an interpolated design needs at
once, all a host with a fixed period uses (the FMUs keep 24 for hosts whose step varies).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
NATIVE = HERE.parent
ROOT = NATIVE.parent
OUT = ROOT / "build" / "embedded"
#: The law's sources, as the FMUs and native.controller_ctypes build them (bench_controller.c is a
#: host program, not part of the law).
LAW_SOURCES = tuple(sorted((NATIVE / "common").glob("*.c"))) + tuple(
    p for p in sorted((NATIVE / "controller").glob("*.c")) if p.name != "bench_controller.c")
#: The harness, and the one sin, cos and hypot the host and the images link (portable_math.c).
HARNESS = (HERE / "harness.c", HERE / "portable_math.c")
COMMON_FLAGS = ("-std=c99", "-ffp-contract=off", "-Wall", "-Wextra")
#: The node design cache of the embedded builds (MGL_NODE_CACHE).
NODE_CACHE = 4
#: How to get the cross toolchain and QEMU on Debian or Ubuntu.
INSTALL_HINT = ("sudo apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm "
                "(Debian/Ubuntu; elsewhere Arm GNU Toolchain from developer.arm.com, and QEMU)")


@dataclass(frozen=True)
class Target:
    name: str
    machine: str          #: qemu-system-arm -M
    cpu_flags: tuple
    linker_script: str
    fpu: str              #: what the doubles run on


TARGETS = {
    "m7": Target("m7", "mps2-an500", ("-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard"),
                 "mps2-an500.ld", "FPv5 double precision"),
    "m4f": Target("m4f", "mps2-an386", ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"),
                  "mps2-an386.ld", "doubles in software (libgcc), single-precision FPU"),
}
#: Optimisation of the images (code size first, as firmware is built) and of the host harness (the
#: FMUs' and native.controller_ctypes's -O2): the comparison holds across them.
TARGET_OPT = "-Os"
HOST_OPT = "-O2"


def cross_compiler() -> str | None:
    return shutil.which("arm-none-eabi-gcc")


def missing_toolchain() -> str | None:
    """Why the images cannot be built here, or None."""
    cc = cross_compiler()
    if cc is None:
        return "arm-none-eabi-gcc not found"
    r = subprocess.run([cc, "--specs=nano.specs", "-print-file-name=libc_nano.a"],
                       capture_output=True, text=True)
    if r.returncode != 0 or not Path(r.stdout.strip()).is_file():
        return "newlib-nano (libc_nano.a) not found"
    return None


def host_compiler() -> str | None:
    from native.controller_ctypes import compiler
    return compiler()


def _run(cmd, cwd=None):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed:\n{r.stderr}")
    return r.stderr


def includes():
    return (f"-I{NATIVE / 'controller'}", f"-I{NATIVE / 'common'}", f"-I{HERE}")


def build_target(t: Target, out: Path = OUT, node_cache: int = NODE_CACHE) -> Path:
    """Compile and link the image of ``t``; returns the ELF."""
    cc = cross_compiler()
    d = out / t.name
    obj = d / "obj"
    if obj.exists():
        shutil.rmtree(obj)
    obj.mkdir(parents=True)
    flags = (*COMMON_FLAGS, TARGET_OPT, *t.cpu_flags, "-mthumb", "--specs=nano.specs",
             "-ffunction-sections", "-fdata-sections", "-fstack-usage", "-fcallgraph-info=su",
             f"-DMGL_NODE_CACHE={node_cache}", *includes())
    objects = []
    for src in (*LAW_SOURCES, *HARNESS, HERE / "board_qemu.c", HERE / "startup.S"):
        o = obj / (src.stem + ".o")
        _run([cc, *flags, "-c", src, "-o", o])
        objects.append(o)
    elf = d / "harness.elf"
    _run([cc, *t.cpu_flags, "-mthumb", "--specs=nano.specs", "-nostartfiles", "-Wl,--gc-sections",
          f"-Wl,-Map={d / 'harness.map'}", f"-L{HERE}", f"-T{HERE / t.linker_script}", *objects,
          "-lm", "-o", elf])
    return elf


def build_host(out: Path = OUT, node_cache: int = NODE_CACHE, portable_math: bool = True) -> Path:
    """The same harness for the host (the bit-for-bit reference): with portable_math.c's sin, cos
    and hypot as the images have them, or (``portable_math=False``, ``harness-libm``) with the
    host's libm throughout, as the FMUs and native.controller_ctypes are built."""
    cc = host_compiler()
    if cc is None:
        raise RuntimeError("no host C compiler (set CC, or install gcc)")
    d = out / "host"
    d.mkdir(parents=True, exist_ok=True)
    exe = d / ("harness" if portable_math else "harness-libm")
    harness = HARNESS if portable_math else tuple(p for p in HARNESS if p.name != "portable_math.c")
    _run([cc, *COMMON_FLAGS, HOST_OPT, f"-DMGL_NODE_CACHE={node_cache}", *includes(),
          *LAW_SOURCES, *harness, HERE / "board_host.c", "-o", exe, "-lm"])
    return exe


def build_all(out: Path = OUT, node_cache: int = NODE_CACHE, quiet: bool = False) -> dict:
    """Build every target that can be built here; returns {name: path}; says what it skipped."""
    built = {"host": build_host(out, node_cache)}
    why = missing_toolchain()
    if why:
        print(f"embedded: skipped the m7 and m4f images: {why}; install: {INSTALL_HINT}",
              file=sys.stderr)
        return built
    for t in TARGETS.values():
        built[t.name] = build_target(t, out, node_cache)
    if not quiet:
        for name, p in built.items():
            print(f"built {name}: {p}")
    return built


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--node-cache", type=int, default=NODE_CACHE)
    a = ap.parse_args(argv)
    build_all(a.out, a.node_cache)
    return 0


if __name__ == "__main__":
    sys.exit(main())
