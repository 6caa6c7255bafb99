"""What runs on a Dask worker: the FMU set it receives, and one case.

The FMUs travel as bytes inside a worker plugin (``FMUSet``): the scheduler
keeps the plugin and hands it to every worker that joins, a replaced one
included, so workers need no shared file system. Each worker writes the
files into its own local directory once and keeps one ``FMUPool`` of them
for all the cases it runs (``run_case``). A task carries only parameters
(the case's scenario and its settings), never an FMU object.
"""
from __future__ import annotations

import hashlib
import math
import os
import signal
import socket
import time
from pathlib import Path

from cosim.engine.fmu import CosimError
from system.wiring import fmu_paths

from .metrics import METRICS, analyse
from .pool import CaseTimeout, FMUPool

#: FMU set digest -> folder with its files, in this process.
_DIRS: dict = {}
#: FMU set digest -> the pool of this process.
_POOLS: dict = {}
#: Longest error message kept in a row [characters].
MESSAGE_CHARS = 4000


def fmu_files(fmu_dir) -> dict:
    """File name -> bytes of the FMUs of ``system.wiring`` in ``fmu_dir``."""
    return {p.name: p.read_bytes() for p in fmu_paths(fmu_dir).values()}


def digest_of(files: dict) -> str:
    """SHA-256 of an FMU set (names and contents): a case's results belong to this set."""
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    return h.hexdigest()


def use_local(fmu_dir) -> str:
    """Make ``run_case`` in this process use the FMUs in ``fmu_dir`` as they are; returns their digest."""
    digest = digest_of(fmu_files(fmu_dir))
    _DIRS[digest] = Path(fmu_dir)
    return digest


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover - dask is a dependency
    WorkerPlugin = object


class FMUSet(WorkerPlugin):
    """A worker plugin carrying an FMU set as bytes; ``setup`` writes it into the worker's folder.

    Parameters
    ----------
    files : dict
        File name -> bytes (``fmu_files``).
    """

    def __init__(self, files: dict, runner: dict | None = None):
        self.files = dict(files)
        self.digest = digest_of(self.files)
        self.name = f"cosim-fmus-{self.digest[:12]}"
        #: the C runner's library as built here (``cosim.runner.shippable``), for workers that
        #: have the project's Python code only (uploaded): not part of the set's digest
        self.runner = runner

    def setup(self, worker):
        folder = Path(worker.local_directory) / self.name
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in self.files.items():
            path = folder / name
            if not path.is_file() or path.stat().st_size != len(data):
                tmp = path.with_suffix(".part")
                tmp.write_bytes(data)
                tmp.replace(path)
        if self.runner:
            lib = folder / self.runner["name"]
            if not lib.is_file():
                tmp = lib.with_suffix(".part")
                tmp.write_bytes(self.runner["library"])
                tmp.replace(lib)
            from cosim.runner import use_library
            use_library(lib)
        _DIRS[self.digest] = folder
        try:        # the FMUs loaded now, not in the first case (a fault here is the case's row)
            _pool(self.digest).warm()
        except Exception:  # noqa: BLE001
            pass

    def teardown(self, worker):
        pool = _POOLS.pop(self.digest, None)
        if pool is not None:
            pool.close()


def _pool(digest: str) -> FMUPool:
    pool = _POOLS.get(digest)
    if pool is None:
        folder = _DIRS.get(digest)
        if folder is None:
            raise RuntimeError(f"FMU set {digest[:12]} was not delivered to this process "
                               f"(FMUSet plugin not registered)")
        pool = _POOLS[digest] = FMUPool(folder)
    return pool


def close_local() -> None:
    """Free the pools of this process (the driver's, after an in-process run)."""
    for digest in list(_POOLS):
        _POOLS.pop(digest).close()


def empty_metrics() -> dict:
    return {m: math.nan for m in METRICS}


def run_case(task: dict) -> dict:
    """Run one case on this process's pooled FMUs; returns its row (never raises for a case's fault).

    Parameters
    ----------
    task : dict
        ``case`` (int), ``key`` (str), ``scenario`` (Scenario), ``time_limit`` [s],
        ``steady_window`` [s], ``fmus`` (FMU set digest), ``trajectory`` (bool),
        ``validated`` (bool: the case was checked when its spec was loaded, not again),
        ``kill`` (bool, test hook: SIGKILL this process before running), ``kill_after``
        (seconds or None, test hook: SIGKILL this process that long after the case started).

    Returns
    -------
    dict
        ``outcome``, ``t_fall`` [s], ``message``, ``t_reached`` [s], ``wall_time`` [s],
        ``worker``, ``engine`` (``Result.engine``: "runner" or "master..."), the metrics, and ``trajectory`` (structured array) if asked.
    """
    if task.get("kill"):
        os.kill(os.getpid(), signal.SIGKILL)
    if task.get("kill_after") is not None:      # test hook: killed in the middle of the run
        import threading
        timer = threading.Timer(task["kill_after"], os.kill, (os.getpid(), signal.SIGKILL))
        timer.daemon = True
        timer.start()
    sc = task["scenario"]
    row = {"outcome": "error", "t_fall": math.nan, "message": "", "t_reached": math.nan,
           "worker": f"{socket.gethostname()}:{os.getpid()}", **empty_metrics()}
    wall0 = time.perf_counter()
    data = None
    try:
        pool = _pool(task["fmus"])
        res = pool.simulate(sc, time_limit=task["time_limit"], keep=True, validated=bool(task.get("validated")))
        row["engine"] = res.engine
        data = res.data
        row["t_reached"] = float(data["time"][-1])
        outcome, t_fall, metrics = analyse(data, sc, task["steady_window"], res.logs)
        row.update(outcome=outcome, t_fall=t_fall, **metrics)
        if outcome == "fell":
            row["message"] = _contact_message(data, t_fall)
    except CaseTimeout as err:
        row["engine"] = _engine_of(err)
        row.update(outcome="timed_out", t_reached=float(err.time),
                   message=f"stopped at t = {err.time:.6g} s of {sc.stop_time:g} s: past the time "
                           f"limit of {err.limit:g} s")
    except CosimError as err:
        row["engine"] = _engine_of(err)
        row.update(outcome="fmu_error", message=str(err)[:MESSAGE_CHARS],
                   t_reached=math.nan if err.time is None else float(err.time))
    except Exception as err:  # noqa: BLE001 - the sweep's own fault, kept as a row
        row.update(outcome="error", message=f"{type(err).__name__}: {err}"[:MESSAGE_CHARS])
    row["wall_time"] = time.perf_counter() - wall0
    if task.get("trajectory") and data is not None:
        row["trajectory"] = data
    return row


def run_cases(tasks: list) -> list:
    """Run several cases in turn (``run_case`` each): one Dask task for a batch of short cases,
    whose cost per task would otherwise be a good part of the case's own (the C runner's 1 s
    case takes a few ms)."""
    return [run_case(t) for t in tasks]


def _engine_of(err) -> str:
    res = getattr(err, "result", None)
    return getattr(res, "engine", "") if res is not None else ""


def _contact_message(data, t_fall) -> str:
    import numpy as np
    c = np.asarray(data["plant.contact"])
    k = int(np.nonzero(c != 0)[0][0])
    what = {1: "a pole touched the track", 2: "the magnet dropped onto its landing stops"}.get(
        int(c[k]), f"contact = {int(c[k])}")
    return f"{what} at t = {t_fall:.4f} s"
