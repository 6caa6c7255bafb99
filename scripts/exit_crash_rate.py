"""How often a process crashes at exit after running a pythonfmu FMU (pythonfmu 0.7.0's library
reads freed memory at process exit, after the work is done).

``python scripts/exit_crash_rate.py [--host fmusim|python] [--runs N] [--stop S] [FMU]`` runs the
FMU (default: ``build/fmus/MaglevClosedLoop.fmu``, the pythonfmu container) N times for S
seconds of simulated time, each in a fresh process:

- ``fmusim`` (default): fmusim (``$FMUSIM``), a host that is not a Python process, with
  LD_PRELOAD of this Python's libpython, PYTHONHOME and PYTHONPATH (``cosim.hosts.python_host_env``);
- ``python``: this Python running fmpy's ``simulate_fmu`` and leaving normally (not through
  ``os._exit``, which the project's own tools use to avoid the crash).

It prints each run's exit status and whether its result is complete, then how many of the
runs that finished their work crashed at exit.
"""
from __future__ import annotations

import argparse
import signal
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim import hosts  # noqa: E402

PYTHON_RUN = ("import sys; from fmpy import simulate_fmu; "
              "r = simulate_fmu(sys.argv[1], stop_time=float(sys.argv[2]), output_interval=1e-3, "
              "output=['plant.z']); open(sys.argv[3], 'w').write('\\n'.join(map(str, r['plant.z'])) + '\\n')")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fmu", nargs="?", default=str(ROOT / "build" / "fmus" / "MaglevClosedLoop.fmu"))
    ap.add_argument("--host", choices=("fmusim", "python"), default="fmusim")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--stop", type=float, default=0.1, help="stop time [s]")
    args = ap.parse_args(argv)
    if args.host == "fmusim":
        exe = hosts.find_tool("FMUSIM")
        env = hosts.python_host_env()
        setting = f"LD_PRELOAD of {env['LD_PRELOAD']}"
    else:
        env, setting = None, f"{sys.executable}, a normal interpreter exit"
    n_rows = round(args.stop / 1e-3) + 1
    crashed = done = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            out = Path(tmp) / f"run{k}.csv"
            if args.host == "fmusim":
                cmd = [exe, "--interface-type", "cs", "--stop-time", repr(args.stop), "--output-interval",
                       "0.001", "--output-variable", "plant.z", "--output-file", out, args.fmu]
                header = 1
            else:
                cmd = [sys.executable, "-c", PYTHON_RUN, args.fmu, repr(args.stop), out]
                header = 0
            proc = hosts.run(cmd, tmp, env=env)
            rows = len(out.read_text().splitlines()) - header if out.exists() else 0
            complete = rows >= n_rows
            sig = hosts.exit_signal(proc.returncode)
            done += complete
            crashed += complete and proc.returncode != 0
            print(f"run {k + 1:2d}: exit {proc.returncode:4d} ({signal.Signals(sig).name if sig else '-'}), "
                  f"{rows} result rows" + ("" if complete else " INCOMPLETE"), flush=True)
    print(f"{crashed} of {done} runs that finished their work crashed at exit "
          f"({args.runs} runs, {args.host}, {setting})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
