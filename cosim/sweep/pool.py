"""FMU instances loaded once per process and reused from case to case.

``cosim.engine.master.simulate`` instantiates the three FMUs for every run
and frees them at its end (about 25 ms here, plus a zip extraction each). A
sweep runs thousands of cases in each worker, so ``FMUPool`` keeps one
``CheckedFMU`` per component and lends them to the master
(``simulate(..., fmus=pool.fmus)``): the master resets an instance that ran
before with fmi2Reset, sets it up and steps it as a fresh one, and leaves it
alive. Reset brings an FMU back to the state it had just after
fmi2Instantiate (FMI 2.0, section 2.1.6; pythonfmu 0.7.0 builds a new slave
object), so a reused instance gives the fresh one's result bit for bit;
``tests/test_sweep.py`` checks that.

With ``engine="auto"`` (the default) a case the C runner can run (``cosim.runner.why_master``:
the native set, no call or exchange hook, not clocked) runs on the runner's own C instances
instead, kept and reset from case to case the same way (``cosim.runner.Runner``), with the same
rows to the bit; the ``CheckedFMU`` instances are made only when a case needs the master.
``engine="master"`` always uses the master. ``Result.engine`` says which ran.

A case's time limit is the master's step hook ``cosim.engine.hooks.TimeLimit``:
checked at every communication point, it stops the run with
``TimeLimitExceeded`` (a ``CosimError``, so the master closes the run as it
does for an FMU's failure).
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from fmpy import extract

from cosim.engine.fmu import CheckedFMU, CosimError
from cosim.engine.hooks import TimeLimit, TimeLimitExceeded
from cosim.engine.master import simulate
from system.wiring import fmu_paths

#: A case past its time limit (the master's ``TimeLimitExceeded``; ``time``, ``limit`` [s]).
CaseTimeout = TimeLimitExceeded


class FMUPool:
    """One reusable instance of each FMU of ``system.wiring`` in ``fmu_dir``.

    Parameters
    ----------
    fmu_dir : path
        Folder with the FMUs (file names from ``system.wiring.fmu_paths``).
    work_dir : path or None
        Where to extract them (default: a new temporary folder, removed by ``close``).
    """

    def __init__(self, fmu_dir, work_dir=None, engine: str = "auto"):
        self.fmu_dir = fmu_dir
        self.engine = engine
        self._runner = None     # the C runner's instances (cosim.runner.Runner), made on first use
        self._unavailable = None
        self._set_why = None
        self._own_dir = work_dir is None
        self.work_dir = Path(tempfile.mkdtemp(prefix="cosim-pool-") if work_dir is None else work_dir)
        self.fmus: dict[str, CheckedFMU] = {}
        self.cases = 0
        self.replaced = 0
        if engine == "master":
            self._master_fmus()

    def _master_fmus(self) -> dict:
        """The ``CheckedFMU`` instances the master runs on, made on first use (a case the C
        runner takes needs none)."""
        if not self.fmus:
            for inst, path in fmu_paths(self.fmu_dir).items():
                unzip = self.work_dir / inst
                if not unzip.is_dir():
                    extract(str(path), unzipdir=str(unzip))
                self.fmus[inst] = CheckedFMU(path, inst, unzip_dir=str(unzip))
        return self.fmus

    def _replace(self, inst: str, event_mode: bool | None = None) -> None:
        """Free instance ``inst`` and instantiate it anew (it refused fmi2Reset, or a case needs
        the other ``event_mode``: Event Mode is chosen at instantiation, FMI 3.0)."""
        old = self.fmus[inst]
        old.free()
        mode = old.event_mode if event_mode is None else event_mode
        self.fmus[inst] = CheckedFMU(old.path, inst, unzip_dir=old.unzip_dir, event_mode=mode)
        self.replaced += 1

    def simulate(self, scenario, time_limit: float | None = None, keep: bool = True, csv=None, *,
                 step_hook=None, progress: bool = False, call_hook=None, exchange_hook=None,
                 validated: bool = False):
        """``master.simulate(scenario, fmus=...)`` on the pooled instances; with ``engine`` "auto"
        (the default) on the C runner's instances instead wherever it can run the case
        (``cosim.runner``: the same rows to the bit; ``Result.engine`` says which ran).

        An instance that refuses the master's fmi2Reset is freed, instantiated
        anew and the case started again (once); so is an FMU with an input clock
        whose Event Mode (FMI 3.0, chosen at instantiation) is not the one the
        case needs (``scenario.clocked``).

        Parameters
        ----------
        scenario : system.scenario.Scenario
        time_limit : float or None
            Wall-clock limit of the run [s], from this call; past it the run stops with
            ``CaseTimeout`` at the next communication point.
        keep, csv :
            As for ``cosim.engine.master.simulate``.

        Returns
        -------
        cosim.engine.master.Result
        """
        self.cases += 1
        why = self._why_master(scenario, call_hook, exchange_hook)
        if why is None:
            return self._runner.simulate(scenario, csv, keep, progress, step_hook=step_hook,
                                         time_limit=time_limit, validated=validated)
        self._master_fmus()
        clocked = bool(getattr(scenario, "clocked", False))
        for inst, f in list(self.fmus.items()):     # the clocked FMUs: Event Mode as the case needs
            if f.clocks and f.event_mode != clocked:
                self._replace(inst, clocked)
        for attempt in (1, 2):
            hook = None if time_limit is None else TimeLimit(time_limit)
            try:
                res = simulate(scenario, self.fmu_dir, csv=csv, keep=keep, fmus=self.fmus,
                               step_hook=_both(hook, step_hook), progress=progress, call_hook=call_hook,
                               exchange_hook=exchange_hook)
                res.engine = "master" if why == "asked for" else f"master: {why}"
                return res
            except CosimError as err:
                if attempt == 2 or err.call != "reset" or err.fmu not in self.fmus:
                    raise
                self._replace(err.fmu)

    def warm(self) -> None:
        """Load the C runner's instances now, where the set allows them (a worker does it as the
        FMUs arrive, before its first case); the master's ``CheckedFMU`` ones are left to the
        first case, in the thread that runs it (pythonfmu FMUs run Python inside)."""
        if self.engine == "auto":
            self._why_master(None)

    def _why_master(self, scenario, call_hook=None, exchange_hook=None) -> str | None:
        """None if the C runner runs ``scenario`` (its instances made on first use), else why the
        master does (``cosim.runner.why_master``)."""
        if self.engine == "master":
            return "asked for"
        from cosim.runner import Runner, RunnerUnavailable, why_master
        if self._set_why is None:       # the set's own verdict, once per pool (its files stay)
            self._set_why = why_master(None, self.fmu_dir) or ""
        if self._set_why:
            return self._set_why
        why = why_master(scenario, self.fmu_dir, call_hook=call_hook, exchange_hook=exchange_hook,
                         check_set=False)
        if why is not None or self._runner is not None:
            return why
        if self._unavailable is None:
            try:
                self._runner = Runner(self.fmu_dir, work_dir=self.work_dir)
            except RunnerUnavailable as err:
                self._unavailable = str(err)
        return self._unavailable

    def close(self) -> None:
        """Free the instances (the C runner's too) and remove the extracted FMUs (if the pool made the folder)."""
        if self._runner is not None:
            self._runner.close()
            self._runner = None
        for f in self.fmus.values():
            f.free()
        self.fmus.clear()
        if self._own_dir:
            shutil.rmtree(self.work_dir, ignore_errors=True)


def _both(a, b):
    """One step hook calling ``a`` then ``b`` (either may be None)."""
    if a is None or b is None:
        return a or b

    def both(steps, t):
        a(steps, t)
        b(steps, t)
    return both
