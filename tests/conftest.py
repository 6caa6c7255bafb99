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


@pytest.fixture(scope="session")
def native(fmu_dir) -> Path:
    """The FMU folder, where the native FMUs are built (skips without a C compiler)."""
    from build_fmu.native import find_compiler

    if find_compiler() is None:
        pytest.skip("no C compiler: no native FMUs")
    return fmu_dir


def host_tool(var: str) -> Path:
    """The outside host named by the environment variable ``var`` (``cosim.hosts.TOOLS``), or a
    skip that says what is missing."""
    from cosim import hosts

    try:
        return hosts.find_tool(var)
    except hosts.HostMissing as err:
        pytest.skip(str(err))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """End the session without the interpreter's exit handlers (see cosim.engine.fmu.exit_process):
    pythonfmu 0.7.0 can abort a process at exit after every test has passed."""
    from cosim.engine.fmu import exit_process
    exit_process(getattr(config, "_maglev_exitstatus", 0))


def pytest_sessionfinish(session, exitstatus):
    session.config._maglev_exitstatus = int(exitstatus)
