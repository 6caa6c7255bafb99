"""Running a sweep on Dask distributed: the cluster, the tasks, the faults, the table.

With no scheduler address the sweep starts a ``LocalCluster`` of process
workers with one thread each (pythonfmu FMUs run Python in the worker's own
interpreter and hold its GIL, so threads would not run cases side by side),
as many as the machine's cores unless told. With an address
(``tcp://HOST:8786``) it connects to that scheduler and first uploads the
project's Python packages (``Client.upload_file``), so the workers need only
the third-party packages. With ``cluster_kind`` ("slurm": ``--cluster slurm``) the
scheduler runs here and the workers are batch jobs (dask-jobqueue), the packages
uploaded to them likewise.

On the native set a case runs on the C runner (``cosim.runner``, chosen per case by the
worker's ``FMUPool``); such cases are short, and go to the workers in batches
(``batch_size``, one ``run_cases`` task each) so that a task's cost is spread over many.

Faults are rows, and every case gets one:

- an FMU that fails: ``fmu_error`` with the FMU's message (the worker goes on);
- a case past its time limit: ``timed_out`` (stopped at the next communication point);
- a worker process that dies (segfault, abort, out of memory): its Nanny starts a new
  one, the scheduler runs the case again, and after a second death the scheduler gives
  up on it (``KilledWorker``): ``crashed``. A batch given up on is submitted again case by
  case, so that only the case that kills its worker is ``crashed``. The local cluster is configured for that
  (``distributed.scheduler.allowed-failures`` = 1, ``worker-saturation`` = 1.0 so a
  worker holds only the case it runs and a death is blamed on that case alone), and
  without the workers' sampling profiler (``distributed.worker.profile.enabled``,
  10 to 18 % of a case's time here); a cluster of your own applies its own settings.
"""
from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import tempfile
import time
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa

from .metrics import METRICS
from .spec import Spec
from .table import CaseTable
from .worker import FMUSet, fmu_files, run_case, run_cases

#: Outcome values of the table.
OUTCOMES = ("levitated", "fell", "fmu_error", "timed_out", "crashed", "error")
#: Outcomes that count as failures in the progress line.
FAILURES = ("fell", "fmu_error", "timed_out", "crashed", "error")
#: Packages uploaded to a cluster that does not have the project installed.
CODE_PACKAGES = ("cosim", "system", "maglev")


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def rel_column(name: str) -> str:
    """Column of a relative variable's factor."""
    return f"{name}/nom"


def schema(spec: Spec) -> pa.Schema:
    """The table's columns for ``spec``."""
    fields = [("case", pa.int64()), ("key", pa.string()), ("fmu_set", pa.string()), ("base", pa.string())]
    for v in spec.varied:
        if v.name == "scenario.order":
            typ = pa.string()
        elif v.section == "grid" and not v.relative and all(isinstance(x, int) for x in v.values):
            typ = pa.int64()
        else:
            typ = pa.float64()
        fields.append((v.name, typ))
        if v.relative:
            fields.append((rel_column(v.name), pa.float64()))
    fields += [("outcome", pa.string()), ("t_fall", pa.float64()), ("t_reached", pa.float64()),
               ("message", pa.string())]
    fields += [(m, pa.float64()) for m in METRICS]
    fields += [("wall_time", pa.float64()), ("worker", pa.string()), ("finished", pa.float64())]
    return pa.schema(fields)


@dataclass
class Summary:
    """What a sweep did.

    Attributes
    ----------
    out_dir : Path
    table : Path
        ``out_dir/cases.parquet``.
    cases : int
        Cases of the spec.
    computed : int
        Cases run now (the others had a row already).
    counts : dict
        Outcome -> number of cases in the table.
    wall_time : float
        From the first task submitted to the last row [s] (0 if nothing ran).
    startup_time : float
        Starting or connecting to the cluster and delivering the FMUs [s].
    workers : int
    dashboard : str
    """

    out_dir: Path
    table: Path
    cases: int
    computed: int
    counts: dict
    wall_time: float
    startup_time: float
    workers: int
    dashboard: str = ""
    figures: list = field(default_factory=list)

    @property
    def cases_per_second(self) -> float:
        return self.computed / self.wall_time if self.wall_time > 0 else math.nan


class Progress:
    """A one-line progress bar on stderr: done / total, failures so far, rate and time left."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.done, self.failed = total, 0, 0
        self.enabled = enabled and total > 0
        self.stream = stream or sys.stderr
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.t0 = time.monotonic()
        self.last = -math.inf

    def update(self, outcome: str) -> None:
        self.done += 1
        self.failed += outcome in FAILURES
        now = time.monotonic()
        if not self.enabled or (now - self.last < (0.2 if self.tty else 10.0) and self.done < self.total):
            return
        self.last = now
        rate = self.done / max(now - self.t0, 1e-9)
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        filled = int(width * self.done / self.total)
        line = (f"[{'#' * filled}{'-' * (width - filled)}] {self.done}/{self.total} done, "
                f"{self.failed} failed, {rate:.2f} cases/s, {_duration(left)} left")
        self.stream.write(("\r" + line + " " * 4) if self.tty else line + "\n")
        if self.tty and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _code_zip(folder: Path) -> Path:
    """A zip of the project's Python packages, for workers that do not have them.

    Its name is new for every sweep: two sweeps on one cluster that uploaded files of one name
    raced on the workers' copy of it (a KeyError in ``upload_file``, seen here twice in about
    ten runs of tests/test_sweep.py), and the newest upload comes first on the workers' path anyway.
    """
    root = Path(__file__).resolve().parents[2]
    path = folder / f"cosim_sweep_code_{uuid.uuid4().hex[:12]}.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for pkg in CODE_PACKAGES:
            for f in (root / pkg).rglob("*.py"):
                z.write(f, f.relative_to(root).as_posix())
    return path


#: The Dask settings of the sweep's own schedulers (the local cluster's and, with ``--cluster``, the
#: batch system's, whose scheduler runs in this process): a crash retried once and blamed on the
#: case that ran, no sampling profiler in the workers.
SCHEDULER_CONFIG = {"distributed.scheduler.allowed-failures": 1,
                    "distributed.scheduler.worker-saturation": 1.0,
                    "distributed.worker.daemon": False,
                    # the worker's sampling profiler takes the GIL every 10 ms from the case's
                    # thread: measured here, 10 to 18 % of a case's time (the dashboard's
                    # profile page stays empty)
                    "distributed.worker.profile.enabled": False}
#: Batch systems ``--cluster`` takes (dask-jobqueue's cluster classes).
CLUSTERS = {"slurm": "SLURMCluster", "pbs": "PBSCluster", "sge": "SGECluster", "lsf": "LSFCluster",
            "htcondor": "HTCondorCluster"}
#: Defaults of a batch cluster's jobs: one worker process of one thread per job (pythonfmu FMUs
#: hold the worker's GIL), overridable with ``cluster_options`` (``--cluster-option KEY=VALUE``).
JOB_DEFAULTS = {"cores": 1, "processes": 1, "memory": "2GiB", "walltime": "01:00:00",
                "scheduler_options": {"dashboard_address": ":0"}}
#: How long to wait for the batch system's first worker [s] (queued jobs may wait long).
WORKER_WAIT = 600.0


@contextlib.contextmanager
def cluster(scheduler: str | None = None, workers: int | None = None, kind: str | None = None,
            options: dict | None = None):
    """A ``distributed.Client``: of a new local cluster, connected to ``scheduler``, or of a batch
    system's cluster (``kind``).

    Parameters
    ----------
    scheduler : str or None
        Address of a running scheduler (``tcp://HOST:8786``); None: start a cluster here.
    workers : int or None
        Worker processes of the local cluster (default: ``default_workers()``), or jobs of the
        batch system's (default 1).
    kind : str or None
        None: a LocalCluster; a name of ``CLUSTERS`` ("slurm"): the workers are that batch
        system's jobs (dask-jobqueue), each one worker process of one thread, the scheduler in
        this process (so ``SCHEDULER_CONFIG`` applies); the project's code is uploaded to them
        as to an external scheduler's workers.
    options : dict or None
        Keyword arguments of the dask-jobqueue cluster (``queue``, ``account``, ``memory``,
        ``walltime``, ``job_extra_directives``, ...) over ``JOB_DEFAULTS``; dask-jobqueue's own
        configuration (``~/.config/dask/jobqueue.yaml``) applies beneath both.
    """
    import dask
    from distributed import Client, LocalCluster
    if scheduler is not None:
        client = Client(scheduler)
        try:
            _upload_code(client)
            yield client
        finally:
            client.close()
        return
    if kind is not None:
        if kind not in CLUSTERS:
            raise ValueError(f"unknown cluster {kind!r} (allowed: {', '.join(CLUSTERS)})")
        try:
            import dask_jobqueue
        except ImportError:
            raise RuntimeError(f"--cluster {kind} needs dask-jobqueue: pip install dask-jobqueue "
                               f"(or the project's extra: pip install -e '.[cluster]')") from None
        opts = {**JOB_DEFAULTS, **(options or {})}
        prologue = list(opts.pop("job_script_prologue", []))
        prologue.append("export DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False")
        with dask.config.set(SCHEDULER_CONFIG):
            jc = getattr(dask_jobqueue, CLUSTERS[kind])(job_script_prologue=prologue, **opts)
            client = None
            try:
                n = workers or 1
                jc.scale(jobs=n)
                client = Client(jc)
                client.wait_for_workers(1, timeout=WORKER_WAIT)
                _upload_code(client)
                yield client
            finally:
                if client is not None:
                    client.close()
                jc.close()
        return
    n = workers or default_workers()
    with dask.config.set(SCHEDULER_CONFIG):
        lc = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(lc)
        try:
            yield client
        finally:
            client.close()
            lc.close()


def _upload_code(client) -> None:
    """Give the cluster's workers the project's Python packages (``_code_zip``)."""
    with tempfile.TemporaryDirectory() as tmp:
        client.upload_file(str(_code_zip(Path(tmp))))


def _task(spec: Spec, case, digest: str) -> dict:
    mid = set(spec.test_only.get("kill_mid_run", ()))
    return {"case": case.index, "key": case.key, "scenario": spec.scenario(case),
            "time_limit": spec.time_limit, "steady_window": spec.steady_window, "fmus": digest,
            "trajectory": spec.trajectories, "validated": True,    # load_spec checked every case
            "kill": case.index in set(spec.test_only.get("kill_cases", ())),
            "kill_after": KILL_AFTER if case.index in mid else None}


#: How long after its start a case of ``[test_only] kill_mid_run`` kills its worker [s].
KILL_AFTER = 0.05
#: Wall time a batch of cases on the C runner is made to take, about [s] (``batch_size``).
BATCH_SECONDS = 0.25
#: Simulated seconds per wall second assumed of a case on the C runner, to size its batches.
RUNNER_SPEED = 300.0


def batch_size(spec: Spec, n_cases: int, workers: int, runner: bool) -> int:
    """Cases per Dask task: 1 on the master (a case takes long enough to carry a task's cost); on
    the C runner as many as take about ``BATCH_SECONDS``, but at most an eighth of each worker's
    share (so the last batches still spread over the workers) and at most 64."""
    if not runner or n_cases <= 1:
        return 1
    stop = float(spec.scenario(spec.cases[0]).stop_time) if spec.cases else 1.0
    per_case = max(stop, 1e-3) / RUNNER_SPEED
    by_time = int(BATCH_SECONDS / per_case)
    by_share = math.ceil(n_cases / max(1, workers) / 8)
    return max(1, min(64, by_time, by_share))


def _row(spec: Spec, case, digest: str, result: dict) -> dict:
    row = {"case": case.index, "key": case.key, "fmu_set": digest, "base": spec.base,
           **case.values, **{rel_column(n): f for n, f in case.factors.items()},
           "finished": time.time()}
    row.update({k: v for k, v in result.items() if k != "trajectory"})
    return row


def _engine_name(engine: str) -> str:
    if engine == "runner":
        return "the C runner"
    if engine.startswith("master: "):
        return f"the master ({engine[8:]})"
    return engine or "none (the case did not run)"


def _failed(exc) -> dict:
    """The row of a case whose task failed: crashed (its worker died twice) or the error."""
    from distributed.scheduler import KilledWorker
    if isinstance(exc, KilledWorker):
        return _crashed(exc)
    from .worker import empty_metrics
    return {"outcome": "error", "message": f"{type(exc).__name__}: {exc}", "t_fall": math.nan,
            "t_reached": math.nan, "wall_time": math.nan, "worker": "", **empty_metrics()}


def _crashed(exc) -> dict:
    from .worker import empty_metrics
    tries = getattr(exc, "allowed_failures", None)
    times = f"{tries + 1} times" if isinstance(tries, int) else "repeatedly"
    return {"outcome": "crashed", "t_fall": math.nan, "t_reached": math.nan, "wall_time": math.nan,
            "worker": "", "message": f"the worker process running this case died {times} "
                                     f"(killed, segfault or out of memory); the case was given up",
            **empty_metrics()}


def run_sweep(spec: Spec, out_dir, fmu_dir, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, log=print, cluster_kind: str | None = None,
              cluster_options: dict | None = None) -> Summary:
    """Run every case of ``spec`` that has no row in ``out_dir`` yet; returns a ``Summary``.

    Parameters
    ----------
    spec : Spec
        A loaded spec (``cosim.sweep.spec.load_spec``).
    out_dir : path
        The sweep's folder (table, figures, report).
    fmu_dir : path
        Folder of the FMU set (``system.wiring.fmu_paths``' file names).
    scheduler, workers, cluster_kind, cluster_options :
        See ``cluster`` (its ``kind`` and ``options``).
    progress : bool
        Print the progress line on stderr.
    log : callable
        Where the messages go (the dashboard's address, what is skipped).
    """
    from distributed import as_completed
    from distributed.scheduler import KilledWorker
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = fmu_files(fmu_dir)
    from cosim.runner import shippable
    plugin = FMUSet(files, shippable())
    digest = plugin.digest
    table = CaseTable(out_dir, schema(spec))
    done = table.done(digest)
    todo = [c for c in spec.cases if c.key not in done]
    if done:
        log(f"{spec.name}: {len(spec.cases) - len(todo)} of {len(spec.cases)} cases already in "
            f"{table.parts}; running the {len(todo)} missing")
    wall, startup, n_workers, dashboard = 0.0, 0.0, 0, ""
    if todo:
        t0 = time.perf_counter()
        with cluster(scheduler, workers, cluster_kind, cluster_options) as client:
            client.register_plugin(plugin, name=plugin.name)
            n_workers = len(client.scheduler_info().get("workers", {}))
            dashboard = client.dashboard_link or ""
            import importlib.util
            note = "" if importlib.util.find_spec("bokeh") else " (needs bokeh>=3.1 installed to serve pages)"
            log(f"{spec.name}: {len(todo)} cases on {n_workers} workers; dashboard: {dashboard}{note}")
            startup = time.perf_counter() - t0
            t1 = time.perf_counter()
            by_key = {}
            futures = []
            from cosim.runner import engine_of_set
            on_runner = engine_of_set(fmu_dir).startswith("the C runner")
            size = batch_size(spec, len(todo), n_workers or 1, on_runner)
            for k in range(0, len(todo), size):
                group = todo[k:k + size]
                if size == 1:
                    c = group[0]
                    f = client.submit(run_case, _task(spec, c, digest), key=f"case-{c.index:06d}-{c.key}",
                                      pure=False)
                else:
                    f = client.submit(run_cases, [_task(spec, c, digest) for c in group],
                                      key=f"cases-{group[0].index:06d}-{group[-1].index:06d}-{digest[:8]}",
                                      pure=False)
                by_key[f.key] = group
                futures.append(f)
            bar = Progress(len(todo), progress)
            traj = out_dir / "trajectories"
            engines: dict = {}

            def record(c, result):
                engine = result.pop("engine", "") or ""
                engines[engine] = engines.get(engine, 0) + 1
                if "trajectory" in result:
                    _write_trajectory(traj / f"case-{c.index:05d}.parquet", result["trajectory"])
                table.add(_row(spec, c, digest, result))
                bar.update(result["outcome"])

            try:
                pending = as_completed(futures)
                for f in pending:
                    cases = by_key[f.key]
                    if f.status == "error":
                        exc = f.exception()
                        f.release()
                        if isinstance(exc, KilledWorker) and len(cases) > 1:
                            # a batch whose worker died: each of its cases again on its own, so
                            # that only the case that kills its worker is recorded as crashed
                            for c in cases:
                                g = client.submit(run_case, _task(spec, c, digest),
                                                  key=f"case-{c.index:06d}-{c.key}-alone", pure=False)
                                by_key[g.key] = [c]
                                pending.add(g)
                            continue
                        for c in cases:
                            record(c, _failed(exc))
                        continue
                    results = f.result()
                    f.release()
                    if len(cases) == 1 and isinstance(results, dict):
                        results = [results]
                    for c, result in zip(cases, results):
                        record(c, result)
            finally:
                table.flush()
            if engines:
                log(f"{spec.name}: engine " + "; ".join(
                    f"{_engine_name(e)}: {n} case{'s' if n != 1 else ''}" for e, n in engines.items()))
            wall = time.perf_counter() - t1
    index = {c.key: c.index for c in spec.cases}
    df = table.read()
    df = df[(df["fmu_set"] == digest) & df["key"].isin(index)].copy()
    df["case"] = df["key"].map(index)
    path = _consolidate(table, df)
    counts = {o: int((df["outcome"] == o).sum()) for o in OUTCOMES}
    return Summary(out_dir, path, len(spec.cases), len(todo), counts, wall, startup, n_workers, dashboard)


def _consolidate(table: CaseTable, df) -> Path:
    import pyarrow.parquet as pq
    df = df.sort_values("case", kind="stable").reset_index(drop=True)
    path = table.folder / "cases.parquet"
    tmp = path.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pandas(df, schema=table.schema, preserve_index=False), tmp)
    tmp.replace(path)
    return path


def _write_trajectory(path: Path, data) -> None:
    import pyarrow.parquet as pq
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({n: data[n] for n in data.dtype.names}), path)
