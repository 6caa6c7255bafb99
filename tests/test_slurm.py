"""``cosim sweep --cluster slurm`` through a real SLURM: a single node started by the test
(``tests/slurm_local.py``: munged, slurmctld, slurmd in the foreground, their own config in a
temporary folder), the workers submitted as SLURM jobs by dask-jobqueue, the FMUs shipped to
them as bytes (the sweep's worker plugin) and the C runner's library with them. Skips, saying
why, where SLURM is not installed or cannot run (not root)."""
from __future__ import annotations

import subprocess

import pandas as pd
import pytest

from slurm_local import SlurmDidNotStart, local_slurm, why_not


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    why = why_not()
    if why:
        pytest.skip(why)
    pytest.importorskip("dask_jobqueue", reason="dask-jobqueue is not installed (pip install dask-jobqueue)")
    folder = tmp_path_factory.mktemp("slurm")
    try:
        with local_slurm(folder) as env:
            yield env
    except SlurmDidNotStart as err:
        pytest.skip(f"SLURM could not start here: {err}")


def test_a_sweep_runs_through_slurm_jobs_with_the_fmus_shipped_as_bytes(native, slurm, tmp_path):
    from cosim.sweep import runner
    from cosim.sweep.spec import load_spec
    fs = native / "native"
    spec_path = tmp_path / "slurm.toml"
    spec_path.write_text("""
[study]
name = "slurm"
base = "fig7"
[set]
"scenario.stop_time" = 0.3
[grid]
"controller.tau" = [0.04, 0.05, 0.06]
"plant.L" = { values = [0.6, 1.0], relative = true }
""")
    spec = load_spec(spec_path, fs)
    jobs, local = tmp_path / "jobs", tmp_path / "worker"
    logs = []
    seen_jobs, delivered = [], []

    def log(line):
        logs.append(line)
        if "cases on" in line:      # the workers have joined: their jobs are in SLURM's queue, and
            # the FMUs in the worker's own folder (a worker removes it when it ends)
            r = subprocess.run(["squeue", "-h", "-o", "%j %T"], env=slurm, capture_output=True, text=True)
            seen_jobs.append(r.stdout)
            delivered.extend((p, p.read_bytes()) for p in local.rglob("cosim-fmus-*/MaglevController.fmu"))
    summary = runner.run_sweep(
        spec, tmp_path / "out", fs, workers=1, progress=False, log=log, cluster_kind="slurm",
        cluster_options={"queue": "debug", "walltime": "00:10:00", "memory": "1GiB",
                         "log_directory": str(jobs), "local_directory": str(local)})
    df = pd.read_parquet(summary.table)
    assert sorted(df["case"]) == list(range(6)) and summary.workers == 1
    assert set(df["outcome"]) <= {"levitated", "fell"} and (df["outcome"] == "levitated").any()
    assert any("RUNNING" in s and "dask-worker" in s for s in seen_jobs), seen_jobs
    # the worker was a SLURM job: its job log, and the FMUs it received as bytes in its own folder
    assert any(p.name.endswith(".err") for p in jobs.iterdir())
    assert delivered and delivered[0][1] == (fs / "MaglevController.fmu").read_bytes()
    assert any("the C runner: 6 cases" in line for line in logs), logs
    # the same cases in this process give the same rows
    from cosim.sweep.worker import run_case, use_local
    digest = use_local(fs)
    for _, row in df.iterrows():
        case = spec.cases[int(row["case"])]
        here = run_case({"case": case.index, "key": case.key, "scenario": spec.scenario(case),
                         "time_limit": 60, "steady_window": spec.steady_window, "fmus": digest})
        assert here["outcome"] == row["outcome"]
        assert here["gap_dev_peak"] == row["gap_dev_peak"] or (pd.isna(here["gap_dev_peak"])
                                                                and pd.isna(row["gap_dev_peak"]))


@pytest.mark.parametrize("args, says", [
    (["--cluster", "slurm", "--scheduler", "tcp://127.0.0.1:1"], "give one of them"),
    (["--cluster-option", "queue=debug"], "--cluster-option needs --cluster"),
    (["--cluster", "slurm", "--cluster-option", "queue"], "not KEY=VALUE"),
])
def test_the_cluster_options_are_checked_before_anything_runs(native, tmp_path, args, says):
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    r = subprocess.run([sys.executable, "-m", "cosim", "sweep", str(root / "studies" / "robustness.toml"),
                        "--fmus", str(native / "native"), "--out", str(tmp_path / "out"), *args],
                       cwd=root, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and says in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def test_cluster_options_are_read_as_json_where_they_parse():
    from cosim.sweep.cli import _options
    assert _options(["queue=debug", "cores=2", 'job_extra_directives=["--exclusive"]', "walltime=01:00:00"]) == \
        {"queue": "debug", "cores": 2, "job_extra_directives": ["--exclusive"], "walltime": "01:00:00"}
