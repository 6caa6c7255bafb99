"""What an experiment is and what it gives back (shared by ``cosim.paper.experiments`` and ``cosim.paper.report``)."""
from __future__ import annotations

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
