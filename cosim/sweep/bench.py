"""Benchmark of the sweep: ``python -m cosim.sweep.bench [--cases N] [--stop T] [--big N]``.

Prints, for cases alike (semi-zero-power, a 20 N step, ``--stop`` s each, tau
varied so that no two are the same, and no two phases share a tau: the
controller's designs are cached per process, and each phase starts without
the designs of the others, as a sweep's case does):

1. plain loops in this process, no Dask, the same metrics: the bare C runner
   (``cosim.runner.Runner``, one set of C instances reset from case to case: what a sweep's
   worker runs a native case on), and the master (``cosim.engine.master.simulate``) with fresh
   FMUs per case (as ``cosim run`` did) and with one set of FMUs lent to it for every case
   (``FMUPool(engine="master")``), on ``--master-cases`` of the cases (it is slower);
2. the sweep on a LocalCluster of 1 worker and of 2 workers: cases per second and the
   real-time factor (simulated seconds per wall second) from the first task submitted to the
   last row written (cluster start-up printed apart), and the speed-up;
3. the engine's cost per case: (sweep with 1 worker) / (the plain loop on the same engine) - 1,
   what Dask, the task's transport, the table and a new process's first case add to the
   same work (targets on the native set: the sweep at least 300x real time on one worker,
   at most 1.2x the bare runner's cost per case, 2 workers at least 1.8x one);
4. a sweep of ``--big`` cases (default 1000) end to end, start-up included;
5. beside them, in the same run (``--no-c-loop``: not), what the stepping alone reaches: the C
   loop of ``examples/c_host/native_loop.c`` and the C runner from Python on a 20 s zero-power
   case, as ``python -m cosim.bench.native`` measures them (target: the C loop at least 1000x
   real time).

On a set the runner cannot run (the pythonfmu set) the "runner" rows are left out and the
plain loop compared with is the master's on reused FMUs.

The machine's load average is printed with the figures: this machine's two
cores are shared, and a busy neighbour shows in every number. ``--repeat`` runs phases 1-3
that many times and prints each figure's range.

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


def pooled_loop(spec, fmu_dir, engine: str = "master") -> tuple[float, float]:
    """(seconds in all, median seconds per case) to run every case of ``spec`` on one FMUPool
    (reused FMUs; ``engine`` "master", or "auto": the C runner where it can) and analyse it,
    in this process."""
    import statistics
    from .metrics import analyse
    from .pool import FMUPool
    t0 = time.perf_counter()
    pool = FMUPool(fmu_dir, engine=engine)
    each = []
    try:
        for c in spec.cases:
            t1 = time.perf_counter()
            sc = spec.scenario(c)
            res = pool.simulate(sc, time_limit=spec.time_limit, validated=True)
            analyse(res.data, sc, spec.steady_window, res.logs)
            each.append(time.perf_counter() - t1)
    finally:
        pool.close()
    return time.perf_counter() - t0, statistics.median(each)


def runner_loop(spec, fmu_dir) -> tuple[float, float] | None:
    """As ``pooled_loop`` on the bare C runner (``cosim.runner.Runner``); None if it cannot run
    the set."""
    import statistics
    from cosim.runner import Runner, RunnerUnavailable
    from .metrics import analyse
    t0 = time.perf_counter()
    try:
        r = Runner(fmu_dir)
    except RunnerUnavailable:
        return None
    each = []
    try:
        for c in spec.cases:
            t1 = time.perf_counter()
            sc = spec.scenario(c)
            res = r.simulate(sc, time_limit=spec.time_limit, validated=True)    # as a sweep's worker
            analyse(res.data, sc, spec.steady_window, res.logs)
            each.append(time.perf_counter() - t1)
    finally:
        r.close()
    return time.perf_counter() - t0, statistics.median(each)


def _stepping(fmu_dir, work: Path) -> tuple[float, float]:
    """(C loop, C runner from Python) real-time factors on ``cosim.bench.native``'s case, 20 s:
    the fastest of 3 each."""
    import dataclasses
    from cosim.bench.native import _c_loop_rtf, _runner_rtfs
    from system import scenarios
    work.mkdir(parents=True, exist_ok=True)
    # the native set under its own names is beside the folder of pythonfmu names (build/fmus/native)
    base = Path(fmu_dir)
    root = base.parent if not (base / "MaglevControllerC.fmu").is_file() else base
    c = _c_loop_rtf(root, 20.0, 3, work)
    sc = dataclasses.replace(scenarios.fig7(), stop_time=20.0)
    r = _runner_rtfs(root, sc, 3).get("native", float("nan"))
    return c, r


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
    ap.add_argument("--cases", type=int, default=240, help="cases of the 1- and 2-worker runs (default 240)")
    ap.add_argument("--master-cases", type=int, default=24,
                    help="cases of the master's plain loops (default 24; they are slower)")
    ap.add_argument("--stop", type=float, default=1.0, help="simulated seconds per case (default 1)")
    ap.add_argument("--big", type=int, default=1000, help="cases of the end-to-end sweep (0: skip)")
    ap.add_argument("--big-stop", type=float, default=0.3, help="simulated seconds per big-sweep case")
    ap.add_argument("--repeat", type=int, default=1, help="runs of phases 1-3; each figure's range is printed")
    ap.add_argument("--no-c-loop", action="store_true", help="leave out the C loop's and the runner's stepping")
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
        phases = iter(range(1, 1000))
        n, stop = args.cases, args.stop

        def spec(cases=n, st=stop):
            return _spec(cases, st, args.fmus, tmp, next(phases))
        print(f"{n} cases of {stop:g} s simulated (semi-zero-power, 20 N step); "
              f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        figures: dict = {}

        def keep(name, value):
            figures.setdefault(name, []).append(value)
        for rep in range(args.repeat):
            if args.repeat > 1:
                print(f"-- repeat {rep + 1} of {args.repeat}, load average {os.getloadavg()[0]:.2f}")
            m = min(args.master_cases, n)
            if m:
                t_fresh = plain_loop(spec(m), args.fmus)
                print(f"master, plain loop, fresh FMUs per case: {t_fresh / m * 1e3:.1f} ms/case "
                      f"({m * stop / t_fresh:.0f}x real time)")
                t_m, med_m = pooled_loop(spec(m), args.fmus, "master")
                print(f"master, plain loop, reused FMUs: {t_m / m * 1e3:.1f} ms/case (median "
                      f"{med_m * 1e3:.1f} ms; {m * stop / t_m:.0f}x real time)")
                keep("master reused, ms/case", t_m / m * 1e3)
            bare = runner_loop(spec(), args.fmus)
            if bare is not None:
                t_loop, med_loop = bare
                print(f"bare C runner, plain loop, reused instances: {t_loop / n * 1e3:.2f} ms/case (median "
                      f"{med_loop * 1e3:.2f} ms; {n * stop / t_loop:.0f}x real time)")
                engine = "the bare runner"
            else:
                t_loop, med_loop = pooled_loop(spec(), args.fmus, "master")
                print(f"(the C runner cannot run this set: the master's plain loop, reused FMUs, "
                      f"{t_loop / n * 1e3:.1f} ms/case, is the reference)")
                engine = "the master's plain loop"
            keep("plain loop, ms/case", t_loop / n * 1e3)
            keep("plain loop, x real time", n * stop / t_loop)
            rates = {}
            import pandas as pd
            for w in (1, 2):
                s, total = sweep(spec(), args.fmus, w, tmp)
                rates[w] = s.cases_per_second
                rows = pd.read_parquet(s.table)
                median = float(rows["wall_time"].median())
                first = float(rows.sort_values("finished").groupby("worker")["wall_time"].first().mean())
                rtf = rates[w] * stop
                if w == 1:
                    med_1 = median
                keep(f"sweep {w} worker, x real time", rtf)
                print(f"sweep, {w} worker{'s' if w > 1 else ''}: {s.wall_time:.2f} s for the cases "
                      f"({rates[w]:.1f} cases/s, {s.wall_time / n * 1e3:.2f} ms/case, {rtf:.0f}x real time"
                      f"{' per worker' if w == 1 else ''}); in run_case median {median * 1e3:.2f} ms, a worker's "
                      f"first case {first * 1e3:.0f} ms; cluster start {s.startup_time:.1f} s, {total:.1f} s in "
                      f"all; {s.counts['levitated']} levitated; load average {os.getloadavg()[0]:.2f}")
            keep("speed-up 2 workers", rates[2] / rates[1])
            per_case_1 = 1.0 / rates[1]
            cost = per_case_1 / (t_loop / n)
            keep("sweep / plain loop per case", cost)
            print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f}x (target >= 1.8x)")
            print(f"engine cost per case, sweep on 1 worker / {engine}: {cost:.2f}x (target <= 1.2x; "
                  f"{per_case_1 * 1e3:.2f} ms against {t_loop / n * 1e3:.2f} ms); the median case "
                  f"{med_1 / med_loop:.2f}x ({med_1 * 1e3:.2f} ms in the worker, {med_loop * 1e3:.2f} ms in the loop)")
            if not args.no_c_loop and bare is not None:
                c, rr = _stepping(args.fmus, Path(tmp) / f"c{rep}")
                keep("C loop, x real time", c)
                print(f"stepping alone, 20 s zero-power: C loop (native_loop) {c:.0f}x real time "
                      f"({1e3 / c:.2f} us a step; target >= 1000x), C runner from Python {rr:.0f}x "
                      f"({1e3 / rr:.2f} us a step)")
        if args.repeat > 1:
            print(f"ranges over {args.repeat} repeats (fewest .. most):")
            for name, vals in figures.items():
                print(f"  {name:32s} {min(vals):10.2f} .. {max(vals):.2f}")
        if args.big:
            big = _spec(args.big, args.big_stop, args.fmus, tmp)
            s, total = sweep(big, args.fmus, None, tmp)
            print(f"{args.big} cases of {args.big_stop:g} s end to end on {s.workers} workers: {total:.1f} s "
                  f"({s.cases_per_second:.2f} cases/s over the cases, start-up {s.startup_time:.1f} s; "
                  f"{args.big * args.big_stop / total:.0f}x real time in all); "
                  f"{sum(s.counts.values())} rows, {s.counts['levitated']} levitated; load average "
                  f"{os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    from cosim.engine.fmu import exit_process
    exit_process(main())
