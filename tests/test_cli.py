"""The command line: ``python -m cosim list | run | report``, its overrides and its exit codes."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.util import read_csv

from cosim.__main__ import FINDING_FAILED, OK, USAGE, ERROR, main, parse_set
from cosim.paper.experiments import EXPERIMENTS

ROOT = Path(__file__).resolve().parent.parent


def cosim(*args, cwd=ROOT):
    """Run ``python -m cosim ARGS`` in a fresh interpreter; (returncode, stdout, stderr)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, "-m", "cosim", *args], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def test_list_names_every_experiment_with_its_title(capsys):
    assert main(["list"]) == OK
    out = capsys.readouterr().out
    for name, exp in EXPERIMENTS.items():
        assert any(line.split()[0] == name and exp.title in line for line in out.splitlines())


def test_parse_set_numbers():
    assert parse_set(["plant.m=7", "controller.fc=0.1", "disturbance.F_step=-2.5e1",
                      "scenario.order=jacobi"]) == {"plant.m": 7, "controller.fc": 0.1,
                                                    "disturbance.F_step": -25.0,
                                                    "scenario.order": "jacobi"}
    assert isinstance(parse_set(["controller.integral=0"])["controller.integral"], int)
    for bad in ("plant.m", "m=3", "plant.m=heavy", "plant.m="):
        with pytest.raises(ValueError):
            parse_set([bad])


def test_usage_errors_exit_2_before_anything_runs(tmp_path, fmu_dir, capsys):
    assert main(["run", "fig99", "--fmus", str(fmu_dir)]) == USAGE
    assert "python -m cosim list" in capsys.readouterr().err
    assert main(["run", "fig7", "--fmus", str(fmu_dir), "--set", "plant.m=heavy"]) == USAGE
    assert main(["run", "fig7", "--fmus", str(fmu_dir), "--out", str(tmp_path),
                 "--set", "controller.fcc=0.2"]) == USAGE
    assert "fc" in capsys.readouterr().err          # the master names what is allowed
    assert main(["run", "fig7", "--fmus", str(tmp_path / "none")]) == USAGE
    err = capsys.readouterr().err
    assert "python -m build_fmu" in err and "MaglevPlant.fmu" in err
    assert not list(tmp_path.glob("*.csv"))


def test_fmu_error_exits_nonzero_with_the_fmus_message(tmp_path, fmu_dir, capsys):
    # a negative mass passes the master's type check; the plant FMU refuses it at initialisation
    rc = main(["run", "fig7", "--fmus", str(fmu_dir), "--out", str(tmp_path), "--quiet",
               "--set", "plant.m=-1.0"])
    assert rc == ERROR
    err = capsys.readouterr().err
    assert "plant" in err and "m = -1" in err


@pytest.mark.slow
def test_run_with_overrides_in_a_subprocess(tmp_path, fmu_dir):
    rc, out, err = cosim("run", "fig7", "--fmus", str(fmu_dir), "--out", str(tmp_path / "fig7"),
                         "--set", "scenario.stop_time=2", "--set", "disturbance.t_step=0.5",
                         "--set", "disturbance.F_step=10")
    assert rc == OK, err
    assert "PASS" in out and "FAIL" not in out and "4 of 4 findings" in out
    assert "100 %" in err                        # progress of the run
    d = read_csv(str(tmp_path / "fig7" / "fig7.csv"))
    assert abs(d["time"][-1] - 2.0) < 1e-9
    assert d["disturbance.F_z"][d["time"] < 0.5].max() == 0.0
    assert d["disturbance.F_z"][-1] == 10.0
    assert (tmp_path / "fig7" / "fig7.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_run_reports_a_claim_the_overrides_break(tmp_path, fmu_dir, capsys):
    # stopped 0.1 s after the step, the current has not returned to zero: the claim must fail
    rc = main(["run", "fig7", "--fmus", str(fmu_dir), "--out", str(tmp_path), "--quiet",
               "--set", "scenario.stop_time=1.1"])
    assert rc == FINDING_FAILED
    assert "FAIL" in capsys.readouterr().out


@pytest.mark.slow
def test_report_on_a_subset(tmp_path, fmu_dir, capsys):
    rc = main(["report", "fig7", "fig19", "--fmus", str(fmu_dir), "--out", str(tmp_path), "--quiet",
               "--set", "scenario.stop_time=2"])
    assert rc == OK, capsys.readouterr()
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "## fig7:" in text and "## fig19:" in text and "## fig6:" not in text
    assert "![fig7](fig7/fig7.png)" in text and (tmp_path / "fig7" / "fig7.png").is_file()
    assert "(fig19/fig19a.csv)" in text and (tmp_path / "fig19" / "fig19b.csv").is_file()
    assert "| The paper | The co-simulation | |" in text
    assert text.count("✅ pass") >= 2 + 9 and "**fail**" not in text
    assert "scenario.stop_time = 2" in text


def test_sweep_cli_says_which_fmus_are_missing_without_importing_cosim_main(tmp_path):
    """No import circle: ``cosim.__main__`` imports ``cosim.sweep.cli``, which takes the FMU check
    from ``system.wiring`` (not from ``cosim.__main__``); both say the same of missing FMUs."""
    code = ("import argparse, sys\n"
            "from cosim.sweep.cli import main\n"
            f"args = argparse.Namespace(workers=None, scheduler=None, fmus={str(tmp_path / 'none')!r}, "
            "spec='studies/none.toml', quiet=True)\n"
            "rc = main(args)\n"
            "print(rc, 'cosim.__main__' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).resolve().parent.parent)
    assert proc.stdout.split() == [str(USAGE), "False"], proc.stderr
    assert "cosim sweep: FMUs not found in" in proc.stderr and "MaglevPlant.fmu" in proc.stderr
    assert "python -m build_fmu" in proc.stderr
