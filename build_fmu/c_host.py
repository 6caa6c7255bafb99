"""The C hosts of ``examples/c_host`` compiled: ``c_host`` (one FMI 2.0 FMU, e.g. the container
FMU) and ``native_loop`` (the closed loop of the three native FMUs, FMI 2.0 or FMI 3.0).

Both are built from their own file plus the FMU loader they share (``fmu_loader.c``) against the
FMI headers the native FMUs are built with (``FMI_INCLUDE``). ``cc`` may be a cross compiler:
``compile_host("native_loop", out, cc="aarch64-linux-gnu-gcc")`` gives a host that loads the
FMUs' ``binaries/aarch64-linux`` (run it with ``qemu-aarch64 -L /usr/aarch64-linux-gnu``);
``cc="x86_64-w64-mingw32-gcc"`` a Windows program (``out`` then ends in ``.exe``) that loads
``binaries/win64`` or ``binaries/x86_64-windows`` (run it with wine).

``link_static`` links ``native_loop`` with the sources of three native FMUs into one statically
linked program, each FMU's FMI functions with its own prefix (``plant_``, ``controller_``,
``disturbance_``): what a tool that imports source FMUs into one executable does.
"""
from __future__ import annotations

import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from xml.etree import ElementTree

from .native import FMI_HEADERS

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "c_host"
#: The FMI headers the hosts include (those the native FMUs are built with).
FMI_INCLUDE = FMI_HEADERS
HOSTS = ("c_host", "native_loop")
#: The hosts' flags: C99, warnings on, no contraction into fused multiply-adds (as the FMUs).
FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-ffp-contract=off")
#: The strict flags of a program that links source FMUs (``link_static``).
STRICT = ("-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror")
#: The prefix of each instance's FMI functions in the statically linked program.
STATIC_PREFIXES = {"plant": "plant_", "controller": "controller_", "disturbance": "disturbance_"}


def is_windows(cc: str) -> bool:
    """Whether ``cc`` compiles for Windows (mingw-w64)."""
    return "mingw" in Path(cc.split()[0]).name


def _run(cmd, what: str, cwd=None) -> None:
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        raise RuntimeError(f"compiling {what} failed:\n{' '.join(map(str, cmd))}\n{r.stdout}{r.stderr}")


def compile_host(name: str, out: Path, cc: str = "gcc", flags=()) -> Path:
    """Compile the host ``name`` (one of ``HOSTS``) to the program ``out``; returns ``out``.

    Raises ``ValueError`` for an unknown host, ``RuntimeError`` with the compiler's output if
    the compilation fails.
    """
    if name not in HOSTS:
        raise ValueError(f"no C host {name!r}: the hosts are {', '.join(HOSTS)}")
    # Windows: mingw's C99 printf (%.17g, %zu) and libgcc linked in; LoadLibrary instead of -ldl
    target = ("-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc") if is_windows(cc) else ()
    libs = () if is_windows(cc) else ("-ldl",)
    cmd = [*cc.split(), *FLAGS, *target, *flags, f"-I{FMI_INCLUDE}", "-o", str(out),
           str(EXAMPLES / f"{name}.c"), str(EXAMPLES / "fmu_loader.c"), *libs]
    _run(cmd, name)
    return Path(out)


def _fmi_version(fmu_dir: Path) -> int:
    root = ElementTree.parse(Path(fmu_dir) / "modelDescription.xml").getroot()
    return int(root.get("fmiVersion", "0").split(".")[0])


def source_files_of(fmu_dir: Path) -> list[Path]:
    """The C files an extracted source FMU lists: modelDescription.xml's ``SourceFiles`` (FMI 2.0)
    or ``sources/buildDescription.xml`` (FMI 3.0)."""
    fmu_dir = Path(fmu_dir)
    if _fmi_version(fmu_dir) == 2:
        root = ElementTree.parse(fmu_dir / "modelDescription.xml").getroot()
        names = [f.get("name") for f in root.iter("File")]
    else:
        root = ElementTree.parse(fmu_dir / "sources" / "buildDescription.xml").getroot()
        names = [f.get("name") for f in root.iter("SourceFile")]
    if not names:
        raise ValueError(f"{fmu_dir}: lists no source files (not a source FMU)")
    return [fmu_dir / "sources" / n for n in names]


def compile_sources(fmu_dir: Path, prefix: str, where: Path, cc: str = "gcc", flags=STRICT,
                    optimise: str = "-O2") -> list[Path]:
    """Compile the sources of the extracted FMU ``fmu_dir`` to objects in ``where``, its FMI
    functions prefixed with ``prefix`` (FMI2_FUNCTION_PREFIX or FMI3_FUNCTION_PREFIX; "": none) and
    nothing else given: sources/ is the only include folder. Returns the objects."""
    version = _fmi_version(fmu_dir)
    where = Path(where)
    where.mkdir(parents=True, exist_ok=True)
    sources = source_files_of(fmu_dir)
    _run([*cc.split(), *flags, optimise, "-ffp-contract=off",
          *([f"-DFMI{version}_FUNCTION_PREFIX={prefix}"] if prefix else []),
          f"-I{Path(fmu_dir) / 'sources'}", "-c", *map(str, sources)], f"the sources of {fmu_dir}", cwd=where)
    return [where / (src.stem + ".o") for src in sources]


def link_static(fmu_dirs: dict, out: Path, cc: str = "gcc", flags=STRICT) -> Path:
    """One statically linked ``native_loop`` with the sources of the three extracted FMUs
    ``fmu_dirs`` ({"plant": dir, "controller": dir, "disturbance": dir}, all FMI 2.0 or all 3.0)
    compiled in, each FMU's FMI functions with its prefix of ``STATIC_PREFIXES``; returns ``out``.
    Run it as ``native_loop`` with the same folders (it reads their model descriptions)."""
    if set(fmu_dirs) != set(STATIC_PREFIXES):
        raise ValueError(f"link_static needs the FMUs of {sorted(STATIC_PREFIXES)}, got {sorted(fmu_dirs)}")
    versions = {_fmi_version(d) for d in fmu_dirs.values()}
    if len(versions) != 1:
        raise ValueError(f"link_static links FMUs of one FMI version, got {sorted(versions)}")
    version = versions.pop()
    with tempfile.TemporaryDirectory(prefix="static_loop_") as tmp:
        with ThreadPoolExecutor(max_workers=3) as pool:    # the three FMUs' sources side by side
            done = pool.map(lambda item: compile_sources(item[1], STATIC_PREFIXES[item[0]], Path(tmp) / item[0],
                                                         cc, flags), fmu_dirs.items())
            objects = [o for objs in done for o in objs]
        _run([*cc.split(), *flags, "-O2", "-ffp-contract=off", f"-DNATIVE_LOOP_STATIC={version}",
              "-DFMU_LOADER_STATIC", f"-I{FMI_INCLUDE}", "-static", "-o", str(out),
              str(EXAMPLES / "native_loop.c"), str(EXAMPLES / "fmu_loader.c"), *map(str, objects), "-lm"],
             f"the static native_loop (FMI {version}.0)")
    return Path(out)
