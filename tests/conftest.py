"""Shared fixtures: the FMUs, built once per test session."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from build_fmu import FMUS

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """A folder with the FMUs, freshly built from the sources of this checkout.

    The build runs in a separate process: pythonfmu's builder imports each
    slave script to write its model description, and modules imported here
    would shadow the copies inside the FMUs when the tests load them.
    """
    out = tmp_path_factory.mktemp("fmus")
    subprocess.run([sys.executable, "-m", "build_fmu", "--out", str(out)], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    assert all((out / f"{name}.fmu").exists() for name in FMUS)
    return out


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """End the session without the interpreter's exit handlers (see cosim.engine.fmu.exit_process):
    pythonfmu 0.7.0 can abort a process at exit after every test has passed."""
    from cosim.engine.fmu import exit_process
    exit_process(getattr(config, "_maglev_exitstatus", 0))


def pytest_sessionfinish(session, exitstatus):
    session.config._maglev_exitstatus = int(exitstatus)
