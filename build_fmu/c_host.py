"""The C hosts of ``examples/c_host`` compiled: ``c_host`` (one FMI 2.0 FMU, e.g. the container
FMU) and ``native_loop`` (the closed loop of the three native FMUs, FMI 2.0 or FMI 3.0).

Both are built from their own file plus the FMU loader they share (``fmu_loader.c``) against the
FMI headers the native FMUs are built with (``native/fmi/vendor``). ``cc`` may be a cross compiler:
``compile_host("native_loop", out, cc="aarch64-linux-gnu-gcc")`` gives a host that loads the
FMUs' ``binaries/aarch64-linux`` (run it with ``qemu-aarch64 -L /usr/aarch64-linux-gnu``).
"""
from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "c_host"
HOSTS = ("c_host", "native_loop")
#: The hosts' flags: C99, warnings on, no contraction into fused multiply-adds (as the FMUs).
FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-ffp-contract=off")


def compile_host(name: str, out: Path, cc: str = "gcc", flags=()) -> Path:
    """Compile the host ``name`` (one of ``HOSTS``) to the program ``out``; returns ``out``.

    Raises ``ValueError`` for an unknown host, ``RuntimeError`` with the compiler's output if
    the compilation fails.
    """
    if name not in HOSTS:
        raise ValueError(f"no C host {name!r}: the hosts are {', '.join(HOSTS)}")
    cmd = [*cc.split(), *FLAGS, *flags, f"-I{ROOT / 'native' / 'fmi' / 'vendor'}", "-o", str(out),
           str(EXAMPLES / f"{name}.c"), str(EXAMPLES / "fmu_loader.c"), "-ldl"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"compiling {name} failed:\n{' '.join(cmd)}\n{r.stdout}{r.stderr}")
    return Path(out)
