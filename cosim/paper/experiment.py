"""What an experiment is and what it gives back (shared by ``cosim.paper.experiments`` and ``cosim.paper.report``)."""
from __future__ import annotations

import contextlib
import contextvars
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable


@dataclass
class Finding:
    """One statement of the paper, checked on the co-simulated FMUs.

    Attributes
    ----------
    claim : str
        What the paper states (or requires).
    measured : str
        What the co-simulation gave, with numbers and units.
    ok : bool
        Whether the measurement bears the claim out.
    """

    claim: str
    measured: str
    ok: bool


@dataclass
class Outcome:
    """Results of one experiment: files written, findings, and named metrics (SI units)."""

    name: str
    title: str
    figures: list[Path] = field(default_factory=list)
    csvs: list[Path] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)
    metrics: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.findings)


@dataclass(frozen=True)
class Experiment:
    """A named experiment: ``run(fmu_dir, out_dir, overrides) -> Outcome``.

    ``overrides`` maps "instance.variable" to a value that replaces the
    scenario's (``cosim run NAME --set plant.m=8``).
    """

    name: str
    title: str
    run: Callable[[Path, Path, dict], Outcome]


@dataclass(frozen=True)
class RunHooks:
    """What a caller of an experiment wants told, or left out, of its co-simulations.

    Set for the calling thread with ``run_hooks`` (a context variable, so that
    experiments run in several threads at once each see their own).

    Attributes
    ----------
    step_hook : callable (steps, t) or None
        Passed to every ``cosim.engine.master.simulate`` of the experiment
        (``cosim.engine.hooks``): a ``CosimError`` it raises stops the run.
    on_start : callable (Scenario) or None
        Told each scenario, after the overrides, just before it runs (a Bode point that
        ``cosim.paper.bode`` remembers from an earlier run too).
    on_result : callable (Result) or None
        Given each run's ``Result`` (with its rows) once it completed.
    figures : bool
        Write the PNG figures (False: the findings, metrics and CSVs only).
    fmus : dict or None
        Instances to run on (``simulate(fmus=...)``: instance -> ``CheckedFMU``, reset
        before each run and left alive), so that a caller running many experiments
        instantiates the FMUs once; None: each run instantiates and frees its own.
    csv : bool
        Stream each run's rows to a CSV file (False: the rows are kept in the
        ``Result`` only, and ``cosim.engine.record.write_csv`` writes them
        later in the same layout; the Bode figures' small CSVs are written).
    """

    step_hook: Callable | None = None
    on_start: Callable | None = None
    on_result: Callable | None = None
    figures: bool = True
    fmus: dict | None = None
    csv: bool = True


_HOOKS: contextvars.ContextVar = contextvars.ContextVar("cosim_run_hooks", default=RunHooks())


def current_hooks() -> RunHooks:
    """The ``RunHooks`` in force in this thread (by default none, figures written)."""
    return _HOOKS.get()


@contextlib.contextmanager
def run_hooks(**kwargs):
    """Within this context the experiments run in this thread use ``RunHooks(**kwargs)``."""
    token = _HOOKS.set(RunHooks(**kwargs))
    try:
        yield
    finally:
        _HOOKS.reset(token)
