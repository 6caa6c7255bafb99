"""Put the FMI guard (``build_fmu/guard/fmi2_guard.c``) in front of pythonfmu's binary in an FMU.

Why. pythonfmu 0.7.0's export library (the C++ layer every pythonfmu FMU
ships as ``binaries/<platform>/<model>.so``) is where six of the host-facing
faults live, measured here:

- its logger drops every message, errors included, when the host
  instantiates with loggingOn = false (the first thing ``PyLogger::log``
  tests is its debug flag);
- a Python slave can answer fmi2OK or fmi2Discard only: an exception gives
  fmi2Fatal, and its handler releases the slave's Python objects, which the
  instance releases again when freed (a crash at a later garbage
  collection); so there is no fmi2Error;
- ``fmi2GetString``/``fmi2SetString`` and a getter or setter given a value
  reference of another type reach Python code that raises (same crash; a
  GetString also hands a NULL string on);
- the GUID and the FMU type given to ``fmi2Instantiate`` are not checked;
- the resource URI is used as written after ``file://``: percent-encoded
  (a folder ``Modèle``), it names no folder, and the library crashes;
- in a host that is not a Python process and has not preloaded libpython it cannot
  even be loaded (undefined Python symbols).

How. The sdist of pythonfmu 0.7.0 on PyPI carries only the built libraries
(``pip download --no-binary :all: pythonfmu==0.7.0``: no C++ source), so the
library cannot be rebuilt patched from the package. Instead this project
compiles its own small FMI 2.0 front (``fmi2_guard.c``, written from the
standard's C API, no pythonfmu code) with the system C compiler and ships it
as the FMU's library; pythonfmu's library goes beside it as
``<model>_pythonfmu.so`` and gets every call the guard lets through. The
guard always instantiates it with logging on and forwards errors whatever
the host's setting; turns a call during which the slave logged an error
into fmi2Error; when pythonfmu's library cannot be loaded (no libpython),
fails fmi2Instantiate with the loader's message, logged and printed on
stderr (fmpy's container FMU aborts the host before it passes a logged
message on: docs/hosts.md); refuses wrong value references and types, a wrong GUID and
a bad resource location with fmi2Error and a message; decodes the resource
URI. The slave's Python code decides what is an error (``fmu_src/fmi_slave``);
the guard only carries its status to the host.

Windows. The win64 library is the same guard, cross-compiled with mingw-w64
(``x86_64-w64-mingw32-gcc``, ``WINDOWS_CC``; LoadLibrary for dlopen), in front of
pythonfmu's win64 library (``<model>_pythonfmu.dll``), so its refusals and
messages are those of Linux. pythonfmu's win64 library imports ``python3.dll``;
a host without it gets fmi2Instantiate failing with the guard's message (which
Python it needs; that the native FMUs need none), not a loader error.

Where it is not built. If a compiler is missing or fails, that platform's
binary stays pythonfmu's own and the build warns (``GuardNotBuilt``; without
mingw-w64: the win64 one, naming the package).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import warnings
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from . import model_description
from .c_host import is_windows
from .native import FMI_HEADERS

SOURCE = Path(__file__).resolve().parent / "guard" / "fmi2_guard.c"
# FMI_HEADERS (build_fmu.native): the FMI 2.0 headers of the standard the guard includes, those the
# native FMUs are built with.
#: The compiler of the win64 guard (Debian: gcc-mingw-w64-x86-64); ``$CC_x86_64_windows`` names another.
WINDOWS_CC = "x86_64-w64-mingw32-gcc"
#: The guard's platforms: FMI 2.0 folder -> library suffix.
PLATFORMS = {"linux64": ".so", "win64": ".dll"}
#: The value-reference type letters of the guard's table.
TYPE_LETTERS = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S", "Enumeration": "I"}


class GuardNotBuilt(UserWarning):
    """The guard could not be compiled: the FMU keeps pythonfmu's stock binary."""


def stock_name(model_identifier: str, suffix: str = ".so") -> str:
    """File name of pythonfmu's library beside the guard (``suffix``: ".so", ".dll")."""
    return f"{model_identifier}_pythonfmu{suffix}"


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def config_header(xml: bytes, suffix: str = ".so") -> str:
    """The guard's configuration (GUID, stock library, value-reference types) for a model description."""
    root = ElementTree.fromstring(xml)
    ident = root.find("CoSimulation").get("modelIdentifier")
    types = {}
    for sv in root.find("ModelVariables"):
        types[int(sv.get("valueReference"))] = TYPE_LETTERS[sv[0].tag]
    table = "".join(types.get(vr, "-") for vr in range(max(types) + 1)) if types else ""
    return (f"#define GUARD_GUID {_c_string(root.get('guid'))}\n"
            f"#define GUARD_STOCK {_c_string(stock_name(ident, suffix))}\n"
            f"#define GUARD_TYPES {_c_string(table)}\n")


def compile_guard(xml: bytes, out: Path, cc: str = "cc") -> None:
    """Compile the guard for one model description into the shared library ``out``.

    Raises ``RuntimeError`` with the compiler's message if it fails.
    """
    windows = is_windows(cc)
    with tempfile.TemporaryDirectory(prefix="fmi2_guard_") as tmp:
        header = Path(tmp) / "guard_config.h"
        header.write_text(config_header(xml, ".dll" if windows else ".so"))
        # Windows: mingw's C99 printf (%zu), libgcc linked in, no -ldl
        target = ["-static-libgcc", "-s", "-D__USE_MINGW_ANSI_STDIO=1", "-Wno-format"] if windows else ["-fPIC"]
        cmd = [*cc.split(), "-shared", "-O2", "-std=c99", "-Wall", "-Wextra", "-Wno-format-truncation", *target,
               "-fvisibility=hidden", f"-I{FMI_HEADERS}", f"-DGUARD_CONFIG=\"{header}\"", str(SOURCE), "-o", str(out),
               *([] if windows else ["-ldl"])]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as err:
            raise RuntimeError(f"{cc} could not run: {err}") from None
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stderr}")


def windows_compiler() -> str | None:
    """The mingw-w64 compiler of the win64 guard, None if it is not installed."""
    cc = os.environ.get("CC_x86_64_windows", WINDOWS_CC)
    return cc if shutil.which(cc.split()[0]) else None


def install(fmu: Path) -> bool:
    """Put the guard in front of pythonfmu's linux64 and win64 libraries in ``fmu`` (in place).

    Returns True if it was installed in front of the linux64 one; False, with a ``GuardNotBuilt``
    warning, if it could not be compiled (the FMU keeps the stock binary). The win64 guard is
    installed where mingw-w64 is (else the win64 binary stays pythonfmu's, with a warning).
    """
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as z:
        xml = z.read("modelDescription.xml")
        ident = ElementTree.fromstring(xml).find("CoSimulation").get("modelIdentifier")
        names = z.namelist()
    compilers = {"linux64": shutil.which("cc") or shutil.which("gcc") or "cc", "win64": windows_compiler()}
    installed = {}
    for folder, suffix in PLATFORMS.items():
        member = f"binaries/{folder}/{ident}{suffix}"
        if member not in names:
            continue
        cc = compilers[folder]
        if cc is None:
            warnings.warn(f"{fmu.name}: no {WINDOWS_CC}: binaries/win64 keeps pythonfmu's stock library, without "
                          f"the FMI guard (on Debian: apt-get install gcc-mingw-w64-x86-64)", GuardNotBuilt,
                          stacklevel=2)
            continue
        with zipfile.ZipFile(fmu) as z:
            stock = z.read(member)
        with tempfile.TemporaryDirectory(prefix="fmi2_guard_") as tmp:
            lib = Path(tmp) / f"{ident}{suffix}"
            try:
                compile_guard(xml, lib, cc=cc)
            except RuntimeError as err:
                warnings.warn(f"{fmu.name}: the FMI guard was not built for {folder}, the FMU keeps pythonfmu's "
                              f"stock binary there (errors with loggingOn = false are lost, a wrong type "
                              f"or GUID is not refused): {err}", GuardNotBuilt, stacklevel=2)
                continue
            model_description.replace_member(fmu, member, lib.read_bytes())
        with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
            z.writestr(f"binaries/{folder}/{stock_name(ident, suffix)}", stock)
        installed[folder] = True
    return installed.get("linux64", False)
