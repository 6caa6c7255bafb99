"""Every path option resolves against the folder the command was started in (issue 18.4)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from system.wiring import given_path

ROOT = Path(__file__).resolve().parent.parent


def test_given_path_is_absolute_against_the_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert given_path("build/fmus") == tmp_path / "build" / "fmus"
    assert given_path(tmp_path / "x") == tmp_path / "x"
    assert given_path("~/x") == Path.home() / "x"


def test_cosim_and_sweep_options_are_absolute(tmp_path, monkeypatch):
    from cosim.__main__ import _parser
    monkeypatch.chdir(tmp_path)
    args = _parser().parse_args(["run", "fig7", "--fmus", "fmus", "--out", "out"])
    assert args.fmus == tmp_path / "fmus" and args.out == tmp_path / "out"
    args = _parser().parse_args(["report", "--fmus", "fmus", "--out", "out"])
    assert args.fmus == tmp_path / "fmus" and args.out == tmp_path / "out"
    args = _parser().parse_args(["sweep", "s.toml", "--fmus", "fmus", "--out", "out"])
    assert (args.spec, args.fmus, args.out) == (tmp_path / "s.toml", tmp_path / "fmus", tmp_path / "out")


@pytest.mark.slow
def test_the_benchmark_takes_a_relative_fmu_dir(fmu_dir, tmp_path):
    """``python -m cosim.bench --fmu-dir build/fmus`` started elsewhere: its floor is built in a
    child that runs in the checkout, and still finds the FMUs."""
    (tmp_path / "build").mkdir()
    os.symlink(fmu_dir, tmp_path / "build" / "fmus")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "cosim.bench", "--quick", "--hours", "0", "--no-radau",
                           "--no-profile", "--fmu-dir", "build/fmus"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "building the floor FMUs" in done.stderr and "maglev co-simulation benchmark" in done.stdout
