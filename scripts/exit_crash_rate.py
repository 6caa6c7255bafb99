"""How often a host that is not a Python process crashes at exit after running a pythonfmu FMU.

``python scripts/exit_crash_rate.py [--runs N] [--stop S] [FMU]``: runs fmusim (``$FMUSIM``, or
``../shared/tools/fmusim/fmusim``) N times on the FMU (default: ``build/fmus/MaglevClosedLoop.fmu``,
the pythonfmu container) with LD_PRELOAD of this Python's libpython, PYTHONHOME and PYTHONPATH
set as docs/hosts.md says, and prints per run the exit status and whether the result file is
complete, then the count of runs that finished their work (a complete result) but exited with a
signal (pythonfmu 0.7.0 reads freed memory at process exit).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def python_env() -> dict:
    """The environment a non-Python host needs for a pythonfmu FMU: LD_PRELOAD, PYTHONHOME, PYTHONPATH."""
    import numpy
    import scipy

    lib = Path(sysconfig.get_config_var("LIBDIR") or "", sysconfig.get_config_var("INSTSONAME") or "")
    if not lib.name.startswith("libpython") or not lib.exists():
        raise SystemExit(f"this Python has no shared libpython ({lib}): it cannot serve a non-Python host")
    path = os.pathsep.join(sorted({str(Path(m.__file__).parent.parent) for m in (numpy, scipy)}))
    return {"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(lib), "PYTHONHOME": sys.base_prefix,
            "PYTHONPATH": path}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fmu", nargs="?", default=str(ROOT / "build" / "fmus" / "MaglevClosedLoop.fmu"))
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--stop", type=float, default=0.1, help="stop time [s]")
    args = ap.parse_args(argv)
    fmusim = os.environ.get("FMUSIM") or str(ROOT.parent / "shared" / "tools" / "fmusim" / "fmusim")
    if not Path(fmusim).exists():
        raise SystemExit(f"no fmusim at {fmusim} (set FMUSIM)")
    env = python_env()
    n_rows = round(args.stop / 1e-3) + 1
    crashed = done = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            out = Path(tmp) / f"run{k}.csv"
            proc = subprocess.run([fmusim, "--interface-type", "cs", "--stop-time", str(args.stop),
                                   "--output-interval", "0.001", "--output-variable", "plant.z",
                                   "--output-file", str(out), args.fmu],
                                  env=env, cwd=tmp, capture_output=True, text=True, timeout=600)
            rows = len(out.read_text().splitlines()) - 1 if out.exists() else 0
            complete = rows >= n_rows
            sig = -proc.returncode if proc.returncode < 0 else (proc.returncode - 128 if proc.returncode > 128 else 0)
            name = signal.Signals(sig).name if sig else "-"
            done += complete
            crashed += complete and proc.returncode != 0
            print(f"run {k + 1:2d}: exit {proc.returncode:4d} ({name}), {rows} result rows"
                  + ("" if complete else " INCOMPLETE"), flush=True)
    print(f"{crashed} of {done} runs that finished their work crashed at exit "
          f"({args.runs} runs, fmusim, LD_PRELOAD of {env['LD_PRELOAD']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
