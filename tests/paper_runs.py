"""The paper's experiments as ``python -m cosim report`` runs them, shared by tests/test_experiments.py
and tests/test_readme_figures.py.

An experiment costs 2 to 20 s of wall time; each (experiment, FMU folder) runs once per test
session, unchanged (no overrides), into the temporary folder of the first test that asks for it
(pytest keeps it for the session).
"""
from __future__ import annotations

from pathlib import Path

from cosim.paper import experiments as E
from cosim.paper.experiment import Outcome

_RUNS: dict = {}


def outcome(name: str, fmu_dir, tmp_path) -> Outcome:
    """The Outcome of experiment ``name`` on the FMUs in ``fmu_dir``, written under ``tmp_path``
    the first time it is asked for and remembered for the session."""
    key = (name, str(Path(fmu_dir).resolve()))
    if key not in _RUNS:
        _RUNS[key] = E.run(name, fmu_dir, Path(tmp_path) / name)
    return _RUNS[key]
