"""The project as a user installs it: the built wheel in a clean virtual environment, run from
outside the repository.

A copy of the checkout (without .venv, build/ or caches, so the build cannot write into this
one) is built with ``pip wheel . --no-deps``; the wheel goes into a fresh venv with its runtime
dependencies at the versions of the running environment (pip's cache serves them, else PyPI);
then, from a folder outside the repository, with ``python -I`` (no working directory, no
PYTHONPATH on sys.path), ``python -m cosim list`` and the benchmark's quick mode
``python -m cosim.bench --quick``, which builds the FMUs from the installed packages
(``build_fmu`` bundles the installed ``fmu_src`` and ``maglev``) and co-simulates them.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from importlib.metadata import version
from pathlib import Path

import pytest

from cosim.paper.experiments import EXPERIMENTS

ROOT = Path(__file__).resolve().parent.parent
#: The top-level packages the wheel must ship (pyproject.toml finds them).
PACKAGES = ("maglev", "system", "fmu_src", "build_fmu", "cosim")
#: Runtime dependencies, pinned to the versions under test.
DEPENDENCIES = ("numpy", "scipy", "matplotlib", "fmpy", "pythonfmu")
_IGNORE = shutil.ignore_patterns(".git", ".venv", "build", "results", "__pycache__", "*.egg-info",
                                 ".pytest_cache", "*.pyc", "dist")

pytestmark = pytest.mark.slow


def _run(cmd, cwd, timeout=900, env=None):
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n" \
                                 f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python of a fresh venv with the wheel installed, a working folder outside the repository)."""
    tmp = tmp_path_factory.mktemp("packaging")
    src, dist = tmp / "src", tmp / "dist"
    shutil.copytree(ROOT, src, ignore=_IGNORE)
    _run([sys.executable, "-m", "pip", "wheel", ".", "--no-deps", "--no-input", "-q", "-w", dist], cwd=src)
    wheels = list(dist.glob("maglev_fmu-*.whl"))
    assert len(wheels) == 1, wheels
    with zipfile.ZipFile(wheels[0]) as z:
        top = {n.split("/")[0] for n in z.namelist() if not n.split("/")[0].endswith(".dist-info")}
        names = set(z.namelist())
    assert top == set(PACKAGES), f"the wheel ships {sorted(top)}"
    # every module of the checkout's packages is in the wheel (a module left out fails at run time)
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            rel = f.relative_to(ROOT).as_posix()
            assert rel in names, f"{rel} is not in the wheel"
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", venv], cwd=tmp)
    py = venv / "bin" / "python"
    constraints = tmp / "constraints.txt"
    constraints.write_text("".join(f"{d}=={version(d)}\n" for d in DEPENDENCIES))
    _run([py, "-m", "pip", "install", "--no-input", "-q", "-c", constraints, wheels[0]], cwd=tmp)
    work = Path(tempfile.mkdtemp(prefix="maglev-installed-", dir=tmp))
    assert ROOT not in work.resolve().parents and work.resolve() != ROOT
    return py, work


def _env():
    return {k: os.environ[k] for k in ("PATH", "HOME", "LANG", "TMPDIR") if k in os.environ}


def test_the_packages_come_from_the_venv(installed):
    py, work = installed
    code = ("import json, sys, maglev, system, fmu_src, build_fmu, cosim, cosim.bench.floor; "
            "print(json.dumps({m: sys.modules[m].__file__ for m in "
            "('maglev', 'system', 'fmu_src', 'build_fmu', 'cosim', 'cosim.bench.floor')}))")
    out = _run([py, "-I", "-c", code], cwd=work, env=_env()).stdout
    import json
    files = json.loads(out.strip().splitlines()[-1])
    site = Path(py).parent.parent.resolve()
    for name, f in files.items():
        assert site in Path(f).resolve().parents, f"{name} imported from {f}, not from the venv"
        assert ROOT not in Path(f).resolve().parents


def test_cosim_list_from_the_wheel(installed):
    py, work = installed
    for cmd in ([py, "-I", "-m", "cosim", "list"], [py.parent / "cosim", "list"]):
        out = _run(cmd, cwd=work, env=_env()).stdout
        rows = [line.split(None, 1) for line in out.strip().splitlines()]
        assert [(n, t.strip()) for n, t in rows] == [(n, e.title) for n, e in EXPERIMENTS.items()]


def test_benchmark_quick_mode_from_the_wheel(installed):
    py, work = installed
    proc = _run([py, "-I", "-m", "cosim.bench", "--quick"], cwd=work, env=_env(), timeout=600)
    out = proc.stdout
    assert "maglev co-simulation benchmark" in out
    # the FMUs it built from the installed packages agree with the tight reference
    assert "PASS  gap error vs reference" in out and "PASS  current error vs reference" in out
    # and nothing was written beside the installed packages or into the working folder
    site = next((Path(py).parent.parent / "lib").glob("python3*/site-packages"))
    assert sorted(p.name for p in work.iterdir()) == []
    assert not (site / "build").exists() and not (site / "results").exists()
