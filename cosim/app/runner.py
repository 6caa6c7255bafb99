"""One page's simulations: one at a time, in a thread of their own, the newest request winning.

A page hands each change to ``Runner.submit``. The runner keeps at most one request waiting: a
new one replaces the waiting one and cancels the one running (its ``step_hook`` raises
``Cancelled`` at the next communication step, ``cosim.engine.hooks``; on the C runner within
``cosim.runner.HOOK_EVERY`` steps), so a flood of changes costs one run, never a queue of them.
A page's runs share one set of FMU instances (a ``cosim.sweep.pool.FMUPool``, made at its first
run, reset before each: bit for bit a fresh instance's run; the native set's runs on the C
runner, ``cosim.runner``; freed after an FMU error and with the page). Across pages a shared semaphore (``Runner.limit``) caps
the simulations running at once. The experiment runs without figures and without streaming its
CSVs (``cosim.paper.experiment.run_hooks``); its runs' rows are kept for the plots and written
only when the page saves them.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from cosim.engine.fmu import CosimError
from cosim.engine.hooks import MASTER, TimeLimitExceeded
from cosim.engine.record import write_csv
from cosim.paper.experiment import Outcome, run_hooks
from cosim.paper.experiments import EXPERIMENTS

#: Least wall time between two progress reports of a run [s].
PROGRESS_EVERY = 0.25
#: Longest wall time a request may take (all its runs) [s]; past it the run stops with a message.
RUN_LIMIT = 300.0


def is_bode(name: str) -> bool:
    """Whether experiment ``name`` is a Bode figure (its points, not its runs, are its data)."""
    from cosim.paper import bode
    exp = EXPERIMENTS.get(name)
    return exp is not None and exp.run in (bode.fig13, bode.fig14)


class Cancelled(CosimError):
    """A run stopped because a newer request came (raised by the runner's step hook)."""

    def __init__(self, time_reached: float):
        super().__init__(MASTER, "cancel", time_reached, "a newer change of the page replaced this run", [])


@dataclass
class Request:
    """What to run: experiment ``name`` with ``overrides`` ("instance.variable" -> value)."""

    name: str
    overrides: dict = field(default_factory=dict)


@dataclass
class RunOutput:
    """What a completed run gave the page.

    Attributes
    ----------
    request : Request
    outcome : Outcome
        Findings and metrics, as the report has them.
    results : list of cosim.engine.master.Result
        The runs' rows, in the order the experiment ran them.
    scenarios : list of Scenario
        Every scenario the experiment ran (or, a Bode point remembered, took from its cache).
    folder : Path
        Where the experiment wrote its own files (the Bode figures' CSVs).
    wall_time : float
        Request to result [s].
    """

    request: Request
    outcome: Outcome
    results: list
    scenarios: list
    folder: Path
    wall_time: float

    def save(self, out_dir) -> list:
        """Write the runs' CSVs (as ``cosim run`` writes them) and the experiment's own files into
        ``out_dir``; returns the paths."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        paths = [write_csv(out_dir / f"{r.scenario.name}.csv", r.data) for r in self.results
                 if not is_bode(self.request.name)]
        for p in sorted(self.folder.glob("*.csv")):
            paths.append(Path(shutil.copy2(p, out_dir / p.name)))
        return paths


@dataclass
class Failure:
    """A run that did not complete: ``kind`` "input" (refused before it ran), "fmu" (an FMU
    stopped it) or "error"; ``message`` says what."""

    request: Request
    kind: str
    message: str


class Runner:
    """Runs a page's requests one at a time in a worker thread; see the module docstring.

    Parameters
    ----------
    fmu_dir : path
        The FMUs.
    on_done : callable (RunOutput or Failure)
        Called in the worker thread with the outcome of the newest request (a superseded one
        is dropped).
    on_progress : callable (str) or None
        Called in the worker thread with a line of progress, at most every PROGRESS_EVERY s.
    limit : threading.Semaphore or None
        Shared by the pages of a server: the simulations running at once.

    A request that takes more than ``run_limit`` (RUN_LIMIT) seconds of wall time is stopped
    and reported as a failure.
    """

    def __init__(self, fmu_dir, on_done, on_progress=None, limit=None):
        self.fmu_dir = Path(fmu_dir)
        self.on_done, self.on_progress = on_done, on_progress
        self.limit = limit if limit is not None else threading.Semaphore(1)
        self.run_limit = RUN_LIMIT
        self._cv = threading.Condition()
        self._pending: tuple | None = None
        self._generation = 0
        self._closed = False
        self.running = 0             # simulations of this runner running now (0 or 1)
        self.max_running = 0         # the most there ever were at once
        self.runs_started = 0
        self.cancelled: list = []    # (experiment, simulated time reached [s]) of each cancelled run
        self._fmus = None   # the page's instances, made at its first run, reset for each
        self._work = Path(tempfile.mkdtemp(prefix="cosim-app-"))
        self._last_folder: Path | None = None
        self._thread = threading.Thread(target=self._loop, name="cosim-app-runner", daemon=True)
        self._thread.start()

    def submit(self, request: Request) -> int:
        """Queue ``request`` in place of any waiting one, cancel the one running; returns its number."""
        with self._cv:
            self._generation += 1
            self._pending = (self._generation, request)
            self._cv.notify()
            return self._generation

    def close(self) -> None:
        """Cancel what runs, stop the thread, remove the working folder."""
        with self._cv:
            self._closed = True
            self._generation += 1
            self._cv.notify()
        self._thread.join(timeout=30.0)
        if not self._thread.is_alive():
            self._free()
        shutil.rmtree(self._work, ignore_errors=True)

    def _instances(self):
        """The page's FMU instances, made on first use: a ``cosim.sweep.pool.FMUPool``, whose
        cases run on the C runner's instances where the runner can run them (the native set)
        and on ``CheckedFMU`` ones through the master otherwise, reset before each run."""
        if self._fmus is None:
            from cosim.sweep.pool import FMUPool
            self._fmus = FMUPool(self.fmu_dir)
        return self._fmus

    def _free(self) -> None:
        """Free the page's instances (made anew at the next run)."""
        if self._fmus is not None:
            try:
                self._fmus.close()
            except Exception:  # noqa: BLE001 - an instance that cannot be freed is dropped all the same
                pass
        self._fmus = None

    def idle(self, timeout: float = 60.0) -> bool:
        """Wait until nothing runs or waits (for tests and the command line); False on timeout."""
        end = time.monotonic() + timeout
        with self._cv:
            while self._pending is not None or self.running:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cv.wait(left)
        return True

    # -- the worker ----------------------------------------------------------------------
    def _loop(self) -> None:
        while True:
            with self._cv:
                while self._pending is None and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                gen, request = self._pending
                self._pending = None
                self.running += 1
                self.max_running = max(self.max_running, self.running)
                self.runs_started += 1
            try:
                with self.limit:
                    outcome = self._run(gen, request) if gen == self._generation else None
                if outcome is not None and gen == self._generation:
                    self.on_done(outcome)
            except Exception as err:  # noqa: BLE001 - the page's callback failed: say so, keep serving
                print(f"cosim app: {type(err).__name__}: {err}", file=sys.stderr)
            finally:
                with self._cv:
                    self.running -= 1
                    self._cv.notify_all()

    def _run(self, gen: int, request: Request):
        t0 = time.perf_counter()
        folder = self._work / f"run{gen}"
        results, runs = [], []
        last = [0.0]

        def started(sc):
            runs.append(sc)

        def step_hook(steps: int, t: float) -> None:
            if self._generation != gen:
                raise Cancelled(t)
            now = time.perf_counter()
            if now - t0 > self.run_limit:
                raise TimeLimitExceeded(t, self.run_limit)
            if self.on_progress is not None and now - last[0] >= PROGRESS_EVERY:
                last[0] = now
                sc = runs[-1]
                self.on_progress(f"{request.name}: run {len(runs)} ({sc.name}) at t = {t:.2f} of "
                                 f"{sc.stop_time:g} s, {now - t0:.1f} s of wall time")
        try:
            exp = EXPERIMENTS[request.name]
        except KeyError:
            return Failure(request, "input", f"no experiment {request.name[:40]!r}")
        from cosim.engine.validation import ScenarioError
        try:
            with run_hooks(step_hook=step_hook, on_start=started, on_result=results.append,
                           figures=False, csv=False, fmus=self._instances()):
                outcome = exp.run(self.fmu_dir, folder, dict(request.overrides))
        except Cancelled as err:
            self.cancelled.append((request.name, err.time))
            shutil.rmtree(folder, ignore_errors=True)
            return None
        except ScenarioError as err:
            shutil.rmtree(folder, ignore_errors=True)
            return Failure(request, "input", str(err))
        except TimeLimitExceeded as err:
            shutil.rmtree(folder, ignore_errors=True)
            return Failure(request, "error", f"{request.name} stopped at t = {err.time:.3g} s: it took more "
                           f"than {self.run_limit:g} s of wall time")
        except CosimError as err:
            self._free()                 # an instance that failed is not lent again
            shutil.rmtree(folder, ignore_errors=True)
            return Failure(request, "fmu", f"an FMU stopped the run:\n{err}")
        except Exception as err:  # noqa: BLE001 - the page says what stopped it and keeps the last result
            self._free()
            shutil.rmtree(folder, ignore_errors=True)
            return Failure(request, "error", f"{type(err).__name__}: {err}")
        if self._last_folder is not None and self._last_folder != folder:
            shutil.rmtree(self._last_folder, ignore_errors=True)
        self._last_folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        return RunOutput(request, outcome, results, runs, folder, time.perf_counter() - t0)
