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

Where it is not built. Only linux64 here (the machine has no Windows
compiler): the win64 binary stays pythonfmu's own. If the compiler is missing
or fails, the FMU keeps pythonfmu's stock binary and the build warns
(``GuardNotBuilt``).
"""
from __future__ import annotations

import shutil
import subprocess
import tempfile
import warnings
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from . import model_description

SOURCE = Path(__file__).resolve().parent / "guard" / "fmi2_guard.c"
#: The FMI 2.0 headers of the standard the guard includes (those the native FMUs are built with).
FMI_HEADERS = Path(__file__).resolve().parent.parent / "native" / "fmi" / "vendor"
#: The value-reference type letters of the guard's table.
TYPE_LETTERS = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S", "Enumeration": "I"}


class GuardNotBuilt(UserWarning):
    """The guard could not be compiled: the FMU keeps pythonfmu's stock binary."""


def stock_name(model_identifier: str) -> str:
    """File name of pythonfmu's library beside the guard."""
    return f"{model_identifier}_pythonfmu.so"


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def config_header(xml: bytes) -> str:
    """The guard's configuration (GUID, stock library, value-reference types) for a model description."""
    root = ElementTree.fromstring(xml)
    ident = root.find("CoSimulation").get("modelIdentifier")
    types = {}
    for sv in root.find("ModelVariables"):
        types[int(sv.get("valueReference"))] = TYPE_LETTERS[sv[0].tag]
    table = "".join(types.get(vr, "-") for vr in range(max(types) + 1)) if types else ""
    return (f"#define GUARD_GUID {_c_string(root.get('guid'))}\n"
            f"#define GUARD_STOCK {_c_string(stock_name(ident))}\n"
            f"#define GUARD_TYPES {_c_string(table)}\n")


def compile_guard(xml: bytes, out: Path, cc: str = "cc") -> None:
    """Compile the guard for one model description into the shared library ``out``.

    Raises ``RuntimeError`` with the compiler's message if it fails.
    """
    with tempfile.TemporaryDirectory(prefix="fmi2_guard_") as tmp:
        header = Path(tmp) / "guard_config.h"
        header.write_text(config_header(xml))
        cmd = [cc, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-Wno-format-truncation",
               "-fvisibility=hidden", f"-I{FMI_HEADERS}", f"-DGUARD_CONFIG=\"{header}\"", str(SOURCE), "-o", str(out),
               "-ldl"]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as err:
            raise RuntimeError(f"{cc} could not run: {err}") from None
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stderr}")


def install(fmu: Path) -> bool:
    """Put the guard in front of pythonfmu's linux64 library in ``fmu`` (in place).

    Returns True if it was installed; False, with a ``GuardNotBuilt`` warning,
    if it could not be compiled (the FMU keeps the stock binary).
    """
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as z:
        xml = z.read("modelDescription.xml")
        ident = ElementTree.fromstring(xml).find("CoSimulation").get("modelIdentifier")
        member = f"binaries/linux64/{ident}.so"
        if member not in z.namelist():
            return False
        stock = z.read(member)
    with tempfile.TemporaryDirectory(prefix="fmi2_guard_") as tmp:
        lib = Path(tmp) / f"{ident}.so"
        try:
            compile_guard(xml, lib, cc=shutil.which("cc") or shutil.which("gcc") or "cc")
        except RuntimeError as err:
            warnings.warn(f"{fmu.name}: the FMI guard was not built, the FMU keeps pythonfmu's "
                          f"stock binary (errors with loggingOn = false are lost, a wrong type "
                          f"or GUID is not refused): {err}", GuardNotBuilt, stacklevel=2)
            return False
        model_description.replace_member(fmu, member, lib.read_bytes())
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr(f"binaries/linux64/{stock_name(ident)}", stock)
    return True
