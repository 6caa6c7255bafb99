"""``python -m cosim sweep SPEC [--out DIR] [--scheduler ADDRESS | --cluster slurm] [--workers N] [--fmus DIR] [--replot]``.

``--cluster slurm`` (dask-jobqueue) submits the workers as SLURM jobs, ``--workers N`` of them
(default 1), each one worker process of one thread; ``--cluster-option KEY=VALUE`` passes a
keyword of ``dask_jobqueue.SLURMCluster`` (``queue=debug``, ``account=...``, ``memory=4GiB``,
``walltime=02:00:00``, ``job_extra_directives=["--exclusive"]``: a value is read as JSON if it
parses, else as a string). ``pbs``, ``sge``, ``lsf`` and ``htcondor`` are taken alike (untested).

``--replot`` runs nothing: it draws the figures and writes the report again from the rows of
``DIR/cases.parquet`` (a study's kept table), whatever FMU set computed them.

Exit status: 0 every case of the spec has a row (whatever its outcome: a case
that fell or whose FMU failed is a result); 1 the sweep itself could not run
(the cluster, the output folder); 2 a bad spec, bad arguments or FMUs not built
(nothing has run then).
"""
from __future__ import annotations

import sys
from pathlib import Path

OK, ERROR, USAGE = 0, 1, 2


def add_parser(sub) -> None:
    """Add the ``sweep`` subcommand to ``cosim``'s subparsers."""
    from system.wiring import DEFAULT_FMU_DIR, given_path
    p = sub.add_parser("sweep", help="run a parameter study or Monte-Carlo spec (TOML) on Dask")
    p.add_argument("spec", type=given_path, help="the study's spec file, e.g. studies/robustness.toml")
    p.add_argument("--out", type=given_path, default=None, help="output folder (default: results/sweeps/NAME); "
                   "a folder holding a table already is resumed: only missing cases run")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://HOST:8786 (default: a local cluster)")
    p.add_argument("--cluster", default=None, metavar="KIND", choices=("slurm", "pbs", "sge", "lsf", "htcondor"),
                   help="submit the workers as jobs of a batch system (dask-jobqueue): slurm (tested), "
                        "pbs, sge, lsf, htcondor")
    p.add_argument("--cluster-option", action="append", default=[], metavar="KEY=VALUE",
                   help="a keyword of the dask-jobqueue cluster, e.g. queue=debug, memory=4GiB, "
                        "walltime=02:00:00 (repeatable; a value is read as JSON if it parses)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core), or jobs of --cluster "
                        "(default 1)")
    p.add_argument("--fmus", type=given_path, default=DEFAULT_FMU_DIR,
                   help=f"folder of the FMU set (default: {DEFAULT_FMU_DIR}; build with python -m build_fmu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--replot", action="store_true",
                   help="run nothing: redraw the figures and the report from DIR/cases.parquet")


def main(args) -> int:
    """Run the ``sweep`` subcommand for parsed ``args``; returns the exit status."""
    from system.wiring import fmus_not_found
    from .spec import SpecError, load_spec
    if args.workers is not None and args.workers < 1:
        print("cosim sweep: --workers must be at least 1", file=sys.stderr)
        return USAGE
    cluster = getattr(args, "cluster", None)         # a Namespace made by hand may lack the newer options
    if cluster is not None and args.scheduler is not None:
        print("cosim sweep: --cluster starts its own scheduler; --scheduler connects to a running one: "
              "give one of them", file=sys.stderr)
        return USAGE
    try:
        options = _options(getattr(args, "cluster_option", None) or [])
    except ValueError as err:
        print(f"cosim sweep: {err}", file=sys.stderr)
        return USAGE
    if options and cluster is None:
        print("cosim sweep: --cluster-option needs --cluster", file=sys.stderr)
        return USAGE
    if args.workers is not None and args.scheduler is not None:
        print("cosim sweep: --workers sizes the local cluster; with --scheduler the cluster's own "
              "workers run the cases", file=sys.stderr)
        return USAGE
    not_found = fmus_not_found(args.fmus)
    if not_found:
        print(f"cosim sweep: {not_found}", file=sys.stderr)
        return USAGE
    if args.replot:
        return replot(args.spec, args.out, args.fmus)
    try:
        spec = load_spec(args.spec, args.fmus)
    except SpecError as err:
        print(f"cosim sweep: {err}", file=sys.stderr)
        return USAGE
    out = args.out or Path("results") / "sweeps" / spec.name
    return run(spec, out, args.fmus, args.scheduler, args.workers, not args.quiet, cluster, options)


def _options(items) -> dict:
    """``--cluster-option KEY=VALUE`` items as keyword arguments (a value as JSON if it parses)."""
    import json
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip().isidentifier():
            raise ValueError(f"--cluster-option {item!r}: not KEY=VALUE")
        try:
            out[key.strip()] = json.loads(value)
        except ValueError:
            out[key.strip()] = value
    return out


def replot(spec_path, out, fmu_dir) -> int:
    """Draw the figures and write the report of ``out`` again from its ``cases.parquet``
    (``fmu_dir``: the FMUs the spec is checked against; no case runs)."""
    import pandas as pd
    from .figures import write_figures
    from .report import write_report
    from .runner import OUTCOMES, Summary
    from .spec import SpecError, load_spec
    try:
        spec = load_spec(spec_path, fmu_dir)
    except SpecError as err:
        print(f"cosim sweep: {err}", file=sys.stderr)
        return USAGE
    out = out or Path("results") / "sweeps" / spec.name
    table = Path(out) / "cases.parquet"
    if not table.is_file():
        print(f"cosim sweep: --replot needs {table}: run the sweep into {out} first", file=sys.stderr)
        return USAGE
    df = pd.read_parquet(table)
    counts = {o: int((df["outcome"] == o).sum()) for o in OUTCOMES}
    summary = Summary(Path(out), table, len(spec.cases), 0, counts, 0.0, 0.0, 0)
    figures = write_figures(spec, df, out)
    report = write_report(spec, summary, df, figures, out)
    for f in figures:
        print(f"  figure: {f}")
    print(f"  report: {report}")
    return OK if len(df) == len(spec.cases) else ERROR


def run(spec, out, fmu_dir, scheduler=None, workers=None, progress=True, cluster=None, options=None) -> int:
    """Run a loaded spec into ``out`` and write its figures and report; returns the exit status."""
    import pandas as pd
    from .figures import write_figures
    from .report import write_report
    from .runner import run_sweep
    print(f"{spec.name}: {spec.title} - {len(spec.cases)} cases of {spec.base}")
    try:
        summary = run_sweep(spec, out, fmu_dir, scheduler, workers, progress, cluster_kind=cluster,
                            cluster_options=options)
    except (OSError, RuntimeError) as err:
        print(f"cosim sweep: {err}", file=sys.stderr)
        return ERROR
    df = pd.read_parquet(summary.table)
    figures = write_figures(spec, df, out)
    report = write_report(spec, summary, df, figures, out)
    counts = ", ".join(f"{n} {o}" for o, n in summary.counts.items() if n)
    print(f"{spec.name}: {len(df)} of {summary.cases} cases in {summary.table} ({counts})")
    if summary.computed:
        print(f"  {summary.computed} computed in {summary.wall_time:.1f} s on {summary.workers} workers "
              f"({summary.cases_per_second:.2f} cases/s; cluster start {summary.startup_time:.1f} s)")
    for f in figures:
        print(f"  figure: {f}")
    print(f"  report: {report}")
    return OK if len(df) == summary.cases else ERROR
