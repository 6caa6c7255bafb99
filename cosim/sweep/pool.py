"""FMU instances loaded once per process and reused from case to case (fmi2Reset).

``cosim.engine.master.simulate`` instantiates the three FMUs for every run
(about 25 ms here, plus a zip extraction each) and frees them at its end. A
sweep runs thousands of cases in each worker, so ``FMUPool`` keeps one
instance per component and gives the master that instance, reset with
fmi2Reset, instead of a new one. Reset brings an FMU back to the state it had
just after fmi2Instantiate (the FMI 2.0 standard, section 2.1.6; pythonfmu
0.7.0 builds a new slave object), so a reused instance gives the same result
as a fresh one; ``tests/test_sweep.py`` checks that bit for bit.

This is the sweep's one seam into the master and it is kept small on
purpose: the master has no way yet to be handed instances, so for the
duration of one call ``FMUPool.simulate`` replaces the master's name
``CheckedFMU`` with a function returning the pooled instance, and the
pooled instances ignore the master's ``free()``. The master's loop itself is
not copied. What the master needs so that this patch can go: an argument (or
hook) through which the caller supplies already instantiated FMUs which the
master does not free, and a per-step hook (the time limit below).

A case's time limit is enforced at the communication points: a pooled FMU's
``do_step`` raises ``CaseTimeout`` (a ``CosimError``, so the master closes the
run as it does for an FMU failure) once the wall-clock deadline has passed.
"""
from __future__ import annotations

import contextlib
import shutil
import tempfile
import time
from pathlib import Path

from fmpy import extract

from cosim.engine import master
from cosim.engine.fmu import CheckedFMU, CosimError
from system.wiring import fmu_paths


class CaseTimeout(CosimError):
    """A case ran past its wall-clock time limit; ``time`` is the simulated time reached [s]."""

    def __init__(self, fmu: str, time_reached: float, limit: float):
        self.limit = limit
        super().__init__(fmu, "time limit", time_reached,
                         f"the case ran past its time limit of {limit:g} s of wall time", [])


class PooledFMU(CheckedFMU):
    """A ``CheckedFMU`` that survives the master's ``free()`` and checks a deadline at each step."""

    #: ``time.perf_counter()`` value past which ``do_step`` raises ``CaseTimeout`` (None: no limit).
    deadline: float | None = None
    #: The limit the deadline came from [s], for the message.
    limit: float = 0.0

    def do_step(self, t: float, h: float) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise CaseTimeout(self.name, t, self.limit)
        super().do_step(t, h)

    def free(self) -> None:
        """Kept for the next case: the pool frees it (``release``)."""

    def release(self) -> None:
        """Terminate and free the instance for good."""
        CheckedFMU.free(self)

    def renew(self) -> None:
        """fmi2Reset: back to the state just after instantiation, with an empty log."""
        self.time = None
        self.call("reset")
        self.log.clear()


class FMUPool:
    """One reusable instance of each FMU of ``system.wiring`` in ``fmu_dir``.

    Parameters
    ----------
    fmu_dir : path
        Folder with the FMUs (file names from ``system.wiring.fmu_paths``).
    work_dir : path or None
        Where to extract them (default: a new temporary folder, removed by ``close``).
    """

    def __init__(self, fmu_dir, work_dir=None):
        self.fmu_dir = Path(fmu_dir)
        self._own_dir = work_dir is None
        self.work_dir = Path(tempfile.mkdtemp(prefix="cosim-pool-") if work_dir is None else work_dir)
        self.fmus: dict[str, PooledFMU] = {}
        self.cases = 0
        self._open()

    def _open(self) -> None:
        for inst, path in fmu_paths(self.fmu_dir).items():
            unzip = self.work_dir / inst
            if not unzip.is_dir():
                extract(str(path), unzipdir=str(unzip))
            self.fmus[inst] = PooledFMU(path, inst, unzip_dir=str(unzip))
        self._used = False

    def _renew(self) -> None:
        """Reset every instance; one that refuses the reset is freed and instantiated anew."""
        if not self._used:
            return
        for inst, f in list(self.fmus.items()):
            try:
                f.renew()
            except CosimError:
                f.release()
                self.fmus[inst] = PooledFMU(f.path, inst, unzip_dir=f.unzip_dir)

    @contextlib.contextmanager
    def _lent_to_master(self):
        original = getattr(master, "CheckedFMU", None)
        if original is None:
            raise RuntimeError("cosim.engine.master no longer instantiates FMUs through the name "
                               "CheckedFMU: FMUPool must be adapted to the master's reuse hook")
        master.CheckedFMU = lambda path, inst: self.fmus[inst]
        try:
            yield
        finally:
            master.CheckedFMU = original

    def simulate(self, scenario, time_limit: float | None = None, keep: bool = True, csv=None):
        """``master.simulate(scenario)`` on the pooled instances, reset first.

        Parameters
        ----------
        scenario : system.scenario.Scenario
        time_limit : float or None
            Wall-clock limit of the run [s]; past it the next step raises ``CaseTimeout``.
        keep, csv :
            As for ``cosim.engine.master.simulate``.

        Returns
        -------
        cosim.engine.master.Result
        """
        self._renew()
        self._used = True
        self.cases += 1
        deadline = None if time_limit is None else time.perf_counter() + float(time_limit)
        for f in self.fmus.values():
            f.deadline, f.limit = deadline, float(time_limit or 0.0)
        try:
            with self._lent_to_master():
                return master.simulate(scenario, self.fmu_dir, csv=csv, keep=keep)
        finally:
            for f in self.fmus.values():
                f.deadline = None

    def close(self) -> None:
        """Free the instances and remove the extracted FMUs (if the pool made the folder)."""
        for f in self.fmus.values():
            f.release()
        self.fmus.clear()
        if self._own_dir:
            shutil.rmtree(self.work_dir, ignore_errors=True)
