"""Benchmark of the sweep: ``python -m cosim.sweep.bench [--cases N] [--stop T] [--big N]``.

Prints, for cases alike (semi-zero-power, a 20 N step, ``--stop`` s each, tau
varied so that no two are the same, and no two phases share a tau: the
controller's designs are cached per process, and each phase starts without
the designs of the others, as a sweep's case does):

1. plain loops in this process, no Dask, the same metrics: ``cosim.engine.master.simulate``
   with fresh FMUs per case (as ``cosim run`` does), and with one set of FMUs lent to it
   for every case (``simulate(fmus=...)`` through ``FMUPool``, as a sweep's worker does);
2. the sweep on a LocalCluster of 1 worker and of 2 workers: cases per second
   from the first task submitted to the last row written (cluster start-up
   printed apart), and the speed-up;
3. the engine's cost per case: (sweep with 1 worker) / (plain loop on reused FMUs) - 1,
   what Dask, the task's transport, the table and a new process's first case add to the
   same work, and the same for the median case (the steady state);
4. a sweep of ``--big`` cases (default 1000) end to end, start-up included.

The machine's load average is printed with the figures: this machine's two
cores are shared, and a busy neighbour shows in every number.

The benchmark runs with one BLAS/OpenMP thread per process (``THREAD_ENV``; it
restarts itself with them set), as Dask's nanny starts its workers: with
OpenBLAS's default of a thread per core, the controller's design of a new
operating point (``scipy.signal.place_poles``) ran 3 to 4 times slower in a
plain loop here than in a worker, on a loaded machine.
"""
from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from system.wiring import DEFAULT_FMU_DIR, given_path


def _spec_text(n: int, stop: float, phase: int = 0) -> str:
    # every phase its own tau values: the controller keeps its designs in a per-process cache
    # (maglev.controller.cell_designs), and a phase must not run on the designs another one made
    lo, hi = 0.045 + phase * 1e-6, 0.055 + phase * 1e-6
    return f"""
[study]
name = "bench"
base = "fig11"
time_limit = 600
steady_window = 0.1
[set]
"scenario.stop_time" = {stop!r}
"disturbance.t_step" = {stop / 3!r}
[grid]
"controller.tau" = {{ start = {lo!r}, stop = {hi!r}, num = {n} }}
"""


def _spec(n, stop, fmu_dir, folder, phase: int = 0):
    from .spec import load_spec
    path = Path(folder) / f"bench_{n}_{phase}.toml"
    path.write_text(_spec_text(n, stop, phase))
    return load_spec(path, fmu_dir)


def plain_loop(spec, fmu_dir) -> float:
    """Seconds to run every case of ``spec`` with master.simulate and analyse it, in this process."""
    from cosim.engine.master import simulate
    from .metrics import analyse
    t0 = time.perf_counter()
    for c in spec.cases:
        sc = spec.scenario(c)
        analyse(simulate(sc, fmu_dir, keep=True).data, sc, spec.steady_window)
    return time.perf_counter() - t0


def pooled_loop(spec, fmu_dir) -> tuple[float, float]:
    """(seconds in all, median seconds per case) to run every case of ``spec`` on one FMUPool
    (reused FMUs) and analyse it, in this process."""
    import statistics
    from .metrics import analyse
    from .pool import FMUPool
    t0 = time.perf_counter()
    pool = FMUPool(fmu_dir)
    each = []
    try:
        for c in spec.cases:
            t1 = time.perf_counter()
            sc = spec.scenario(c)
            analyse(pool.simulate(sc, time_limit=spec.time_limit).data, sc, spec.steady_window)
            each.append(time.perf_counter() - t1)
    finally:
        pool.close()
    return time.perf_counter() - t0, statistics.median(each)


def sweep(spec, fmu_dir, workers, folder):
    from .runner import run_sweep
    out = Path(folder) / f"out_{len(spec.cases)}_{workers}"
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    s = run_sweep(spec, out, fmu_dir, workers=workers, progress=False, log=lambda *a: None)
    return s, time.perf_counter() - t0


#: The environment Dask's nanny gives its workers (``distributed.nanny.pre-spawn-environ``).
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def main(argv=None) -> int:
    import sys
    if any(os.environ.get(k) != v for k, v in THREAD_ENV.items()):
        sys.stdout.flush()
        os.execve(sys.executable, [sys.executable, "-m", "cosim.sweep.bench", *(sys.argv[1:] if argv is None
                                                                                 else argv)],
                  {**os.environ, **THREAD_ENV})
    ap = argparse.ArgumentParser(prog="python -m cosim.sweep.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=24, help="cases of the 1- and 2-worker runs (default 24)")
    ap.add_argument("--stop", type=float, default=1.0, help="simulated seconds per case (default 1)")
    ap.add_argument("--big", type=int, default=1000, help="cases of the end-to-end sweep (0: skip)")
    ap.add_argument("--big-stop", type=float, default=0.3, help="simulated seconds per big-sweep case")
    ap.add_argument("--fmus", type=given_path, default=DEFAULT_FMU_DIR,
                    help="folder of the built FMUs")
    ap.add_argument("--markdown", type=given_path, default=None, metavar="FILE",
                    help="also write the printout, with date, machine and load, to this Markdown file "
                         "(default: docs/results/bench-sweep.md)")
    ap.add_argument("--no-markdown", action="store_true", help="write no Markdown result file")
    args = ap.parse_args(argv)
    from cosim.bench.result import RESULTS, recorded
    md = None if args.no_markdown else (args.markdown or RESULTS / "bench-sweep.md")
    with recorded(md, "Benchmark: sweeps on Dask", argv), tempfile.TemporaryDirectory() as tmp:
        spec = _spec(args.cases, args.stop, args.fmus, tmp)
        phases = iter(range(1, 100))
        print(f"{args.cases} cases of {args.stop:g} s simulated (semi-zero-power, 20 N step); "
              f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        t_fresh = plain_loop(_spec(args.cases, args.stop, args.fmus, tmp, next(phases)), args.fmus)
        print(f"plain loop (master.simulate per case, fresh FMUs): {t_fresh:.2f} s, "
              f"{args.cases / t_fresh:.2f} cases/s, {t_fresh / args.cases * 1e3:.0f} ms/case")
        t_loop, med_loop = pooled_loop(_spec(args.cases, args.stop, args.fmus, tmp, next(phases)), args.fmus)
        print(f"plain loop (master.simulate per case, reused FMUs): {t_loop:.2f} s, "
              f"{args.cases / t_loop:.2f} cases/s, {t_loop / args.cases * 1e3:.0f} ms/case "
              f"(median {med_loop * 1e3:.0f} ms)")
        rates = {}
        for w in (1, 2):
            if w == 2:          # the loop again, after the 1-worker sweep: the load drifts
                t_again, med_again = pooled_loop(_spec(args.cases, args.stop, args.fmus, tmp, next(phases)),
                                                 args.fmus)
                print(f"plain loop on reused FMUs again: {t_again / args.cases * 1e3:.0f} ms/case "
                      f"(median {med_again * 1e3:.0f} ms); taken as the mean of both")
                t_loop, med_loop = 0.5 * (t_loop + t_again), 0.5 * (med_loop + med_again)
            s, total = sweep(_spec(args.cases, args.stop, args.fmus, tmp, next(phases)), args.fmus, w, tmp)
            rates[w] = s.cases_per_second
            import pandas as pd
            rows = pd.read_parquet(s.table).sort_values("finished")
            in_case = float(rows["wall_time"].mean())
            median = float(rows["wall_time"].median())
            first = float(rows.groupby("worker")["wall_time"].first().mean())
            if w == 1:
                med_1 = median
            print(f"sweep, {w} worker{'s' if w > 1 else ''}: {s.wall_time:.2f} s for the cases "
                  f"({rates[w]:.2f} cases/s, {s.wall_time / args.cases * 1e3:.0f} ms/case), "
                  f"{in_case * 1e3:.0f} ms of it inside run_case (median {median * 1e3:.0f} ms, a worker's first "
                  f"case {first * 1e3:.0f} ms), "
                  f"cluster start {s.startup_time:.1f} s, {total:.1f} s in all; {s.counts['levitated']} levitated; "
                  f"load average {os.getloadavg()[0]:.2f}")
        print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f}x")
        per_case_1 = 1.0 / rates[1]
        print(f"engine cost per case vs the plain loop on reused FMUs: "
              f"{100 * (per_case_1 / (t_loop / args.cases) - 1):+.1f} % "
              f"(1 worker: {per_case_1 * 1e3:.0f} ms, loop: {t_loop / args.cases * 1e3:.0f} ms; "
              f"vs fresh FMUs per case: {100 * (per_case_1 / (t_fresh / args.cases) - 1):+.1f} %); "
              f"the median case: {100 * (med_1 / med_loop - 1):+.1f} % ({med_1 * 1e3:.0f} ms in the worker, "
              f"{med_loop * 1e3:.0f} ms in the loop)")
        if args.big:
            big = _spec(args.big, args.big_stop, args.fmus, tmp)
            s, total = sweep(big, args.fmus, None, tmp)
            print(f"{args.big} cases of {args.big_stop:g} s end to end on {s.workers} workers: {total:.1f} s "
                  f"({s.cases_per_second:.2f} cases/s over the cases, start-up {s.startup_time:.1f} s); "
                  f"{sum(s.counts.values())} rows, {s.counts['levitated']} levitated; load average "
                  f"{os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    from cosim.engine.fmu import exit_process
    exit_process(main())
