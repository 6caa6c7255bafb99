"""The runner's library (``runner.c``) compiled with the system's C compiler, on first use.

The library is cached under a name made of the source's and the flags' hash, in the first of
``$COSIM_RUNNER_CACHE``, ``<repository>/build/runner`` and ``$XDG_CACHE_HOME/cosim-runner``
(``~/.cache/cosim-runner``) that can be written; a changed source compiles anew. Compiled to a
temporary name and renamed, so two processes compiling at once (a sweep's workers) do not
read a half-written file. ``python -m build_fmu`` does not need to build it: the first run does
(about 0.3 s). ``python -m cosim.runner`` compiles it and prints its path.

The FMI headers come from ``FMI_INCLUDE`` (one line to change when they move).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SOURCE = HERE / "runner.c"
#: The FMI 2.0 and 3.0 headers the runner is compiled against.
FMI_INCLUDE = ROOT / "native" / "fmi" / "vendor" if (ROOT / "native" / "fmi" / "vendor").is_dir() \
    else ROOT / "native" / "fmi"
#: C99, position-independent, no contraction into fused multiply-adds (the noise is added as
#: numpy adds it: a product rounded, then a sum rounded).
FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-ffp-contract=off")


class RunnerUnavailable(RuntimeError):
    """The runner's library cannot be had here (no C compiler, no source, compile error)."""


def compiler() -> str | None:
    """The C compiler: ``$CC``, else ``cc``, else ``gcc``; None if there is none."""
    for cc in (os.environ.get("CC"), "cc", "gcc"):
        if cc and shutil.which(cc.split()[0]):
            return cc
    return None


def _candidates():
    env = os.environ.get("COSIM_RUNNER_CACHE")
    if env:
        yield Path(env)
    yield ROOT / "build" / "runner"
    yield Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "cosim-runner"
    yield Path(tempfile.gettempdir()) / f"cosim-runner-{os.getuid()}"


def tag(source: str | None = None, cc: str | None = None) -> str:
    """The hash naming a build of ``source`` (default: runner.c) with ``cc`` and ``FLAGS``."""
    source = SOURCE.read_text() if source is None else source
    h = hashlib.sha256(source.encode())
    h.update("\0".join((cc or "", *FLAGS)).encode())
    for name in ("fmi2FunctionTypes.h", "fmi3FunctionTypes.h"):
        p = FMI_INCLUDE / name
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def library_path(force: bool = False) -> Path:
    """The compiled library, compiling it if there is none for this source; raises
    ``RunnerUnavailable`` saying why it cannot."""
    if not SOURCE.is_file():
        raise RunnerUnavailable(f"no runner source at {SOURCE}")
    cc = compiler()
    name = f"librunner-{tag(cc=cc)}.so"
    for folder in _candidates():
        p = folder / name
        if p.is_file() and not force:
            return p
    if cc is None:
        raise RunnerUnavailable("no C compiler ($CC, cc, gcc) to build the runner (cosim/runner/runner.c)")
    errors = []
    for folder in _candidates():
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".librunner-", suffix=".so", dir=folder)
            os.close(fd)
        except OSError as err:
            errors.append(f"{folder}: {err}")
            continue
        cmd = [*cc.split(), *FLAGS, f"-I{FMI_INCLUDE}", "-o", tmp, str(SOURCE), "-ldl"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            os.unlink(tmp)
            raise RunnerUnavailable(f"compiling the runner failed:\n{' '.join(cmd)}\n{r.stdout}{r.stderr}")
        os.replace(tmp, folder / name)
        return folder / name
    raise RunnerUnavailable("no folder to write the runner's library in: " + "; ".join(errors))

