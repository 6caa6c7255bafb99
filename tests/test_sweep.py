"""``python -m cosim sweep``: specs, cases, the Dask runner, faults as rows, resume, and agreement
with ``python -m cosim run`` of the same case.

The sweeps run on a real LocalCluster of 2 process workers (one per core here). Physics the
tests rely on (issue 12, measured on these FMUs): with the plant's L at 0.6 of the controller's
nominal the magnet hits the track within about 0.2 s; at the nominal L it levitates in every mode.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy.util import read_csv

from cosim.sweep import runner
from cosim.sweep.metrics import METRICS, analyse
from cosim.sweep.spec import SpecError, load_spec
from cosim.sweep.worker import run_case, use_local

ROOT = Path(__file__).resolve().parent.parent

SMALL = """
[study]
name = "small"
base = "fig11"
time_limit = 120
tradeoff = ["gap_dev_peak", "i_peak"]
[set]
"scenario.stop_time" = 1.0
"disturbance.t_step" = 0.3
"controller.adapt_coil" = 0      # Table 1's coil throughout: L 0.6 falls (a fall is a result)
[grid]
"plant.L" = { values = [0.6, 1.0], relative = true }
"controller.mode" = [1, 2]
"""


def spec_of(text, fmu_dir, tmp_path, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_spec(path, fmu_dir)


@pytest.fixture(scope="module")
def scheduler():
    """A 2-worker LocalCluster configured as the sweep's own (allowed-failures 1), by address."""
    with runner.cluster(workers=2) as client:
        yield client.scheduler.address


# -- specs ---------------------------------------------------------------------------------

@pytest.mark.parametrize("body, entry, says", [
    ('[grid]\n"plant.Lx" = [1.0]', "[grid] plant.Lx", "did you mean 'L'"),
    ('[grid]\n"plnt.L" = [1.0]', "[grid] plnt.L", "did you mean 'plant'"),
    ('[grid]\n"controller.mode" = [0, 1.5]', "[grid] controller.mode", "needs an int"),
    ('[grid]\n"scenario.step" = [0.006]', "[grid] scenario.step", "is not served"),
    ('[grid]\n"scenario.stop" = [1.0]', "[grid] scenario.stop", "'stop_time'?"),
    ('[grid]\n"plant.R" = []', "[grid] plant.R", "no values"),
    ('[grid]\n"plant.R" = { start = 1, stop = 2 }', "[grid] plant.R", "missing num"),
    ('[grid]\n"plant.R" = [1.0, nan]', "[grid] plant.R", "not a finite number"),
    ('[set]\n"plant.R" = 1.0\n[grid]\n"plant.R" = [1.0]', "plant.R", "more than one"),
    ('[set]\n"plant.nope" = 1.0', "[set]", "unknown parameter of plant 'nope'"),
    ('[monte_carlo]\nsamples = 4\n"plant.R" = { dist = "gauss", mean = 1, std = 1 }',
     "[monte_carlo] plant.R", "unknown distribution 'gauss'"),
    ('[monte_carlo]\nsamples = 4\n"plant.R" = { dist = "normal", mean = 1 }',
     "[monte_carlo] plant.R", "missing std"),
    ('[monte_carlo]\nsamples = 4\n"plant.R" = { dist = "uniform", low = 2, high = 1 }',
     "[monte_carlo] plant.R", "must be below"),
    ('[monte_carlo]\nsamples = 0\n"plant.R" = { dist = "uniform", low = 1, high = 2 }',
     "[monte_carlo] samples", ">= 1"),
    ('[monte_carlo]\nsamples = 3\n"controller.mode" = { dist = "uniform", low = 0, high = 2 }',
     "[monte_carlo] controller.mode", "needs an int"),
    ('[grid]\n"disturbance.F_amp" = { values = [1.0], relative = true }',
     "[grid] disturbance.F_amp", "nonzero nominal"),
    ('[test_only]\nkill_cases = [0]', "[test_only]", "COSIM_SWEEP_TEST_HOOKS"),
    ('[sweep]\nx = 1', "[sweep]", "unknown section"),
    ('[grid]\n"plant.R" = [1.0]', "[study] tradeoff", "list of two metrics"),
    ('[grid]\n"plant.R" = [1.0]', "[study] tradeoff", "unknown metric 'i_pk'"),
])
def test_bad_specs_are_refused_naming_the_entry(fmu_dir, tmp_path, body, entry, says, monkeypatch):
    monkeypatch.delenv("COSIM_SWEEP_TEST_HOOKS", raising=False)
    study = '[study]\nbase = "fig11"\n'
    if "tradeoff" in entry:
        study += 'tradeoff = ["i_peak"]\n' if "two" in says else 'tradeoff = ["gap_dev_peak", "i_pk"]\n'
    with pytest.raises(SpecError) as err:
        spec_of(study + body, fmu_dir, tmp_path)
    assert entry in str(err.value) and says in str(err.value), str(err.value)


def test_bad_base_and_ambiguous_experiment(fmu_dir, tmp_path):
    with pytest.raises(SpecError, match="did you mean 'fig11'"):
        spec_of('[study]\nbase = "fig111"', fmu_dir, tmp_path)
    with pytest.raises(SpecError, match="fig6a, fig6b"):
        spec_of('[study]\nbase = "fig6"', fmu_dir, tmp_path)


def test_cli_refuses_a_bad_spec_before_anything_runs(fmu_dir, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[study]\nbase = "fig11"\n[grid]\n"plant.Lx" = [1.0]\n')
    p = subprocess.run([sys.executable, "-m", "cosim", "sweep", str(path), "--out", str(tmp_path / "o"),
                        "--fmus", str(fmu_dir)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "[grid] plant.Lx" in p.stderr, p.stderr
    assert not (tmp_path / "o").exists()


# -- cases ---------------------------------------------------------------------------------

def test_grid_is_full_factorial_and_relative_values_multiply_the_nominal(fmu_dir, tmp_path):
    spec = spec_of(SMALL + '"controller.tau" = { start = 0.04, stop = 0.06, num = 3 }\n', fmu_dir, tmp_path)
    assert len(spec.cases) == 2 * 2 * 3
    combos = {(c.factors["plant.L"], c.values["controller.mode"], c.values["controller.tau"]) for c in spec.cases}
    assert len(combos) == 12
    c = spec.cases[0]
    assert c.values["plant.L"] == pytest.approx(0.6 * 6.05e-3, rel=1e-12)
    sc = spec.scenario(c)
    assert sc.inputs["controller.mode"] == c.values["controller.mode"]   # a scheduled input: constant
    assert sc.parameters["plant.L"] == c.values["plant.L"] and sc.stop_time == 1.0
    assert len({c.key for c in spec.cases}) == 12


def test_monte_carlo_is_seeded_bounded_and_distributed(fmu_dir, tmp_path):
    text = """
[study]
base = "fig11"
[monte_carlo]
samples = 4000
seed = 3
"plant.m" = { dist = "uniform", low = 6.0, high = 8.0 }
"plant.R" = { dist = "normal", mean = 1.2, std = 0.1, low = 1.1, high = 1.5 }
"plant.L" = { dist = "lognormal", median = 1.0, sigma = 0.2, relative = true }
"""
    a = spec_of(text, fmu_dir, tmp_path, "a.toml")
    b = spec_of(text, fmu_dir, tmp_path, "b.toml")
    assert [c.values for c in a.cases] == [c.values for c in b.cases]
    m = np.array([c.values["plant.m"] for c in a.cases])
    r = np.array([c.values["plant.R"] for c in a.cases])
    f = np.array([c.factors["plant.L"] for c in a.cases])
    assert m.min() >= 6.0 and m.max() <= 8.0 and abs(m.mean() - 7.0) < 0.05     # 4 sigma of the mean: 0.036
    assert r.min() >= 1.1 and r.max() <= 1.5
    # normal(1.2, 0.1) truncated to [1.1, 1.5]: mean 1.2 + 0.1 (phi(-1) - phi(3)) / (Phi(3) - Phi(-1))
    phi = lambda x: math.exp(-x * x / 2) / math.sqrt(2 * math.pi)  # noqa: E731
    Phi = lambda x: 0.5 * (1 + math.erf(x / math.sqrt(2)))  # noqa: E731
    assert abs(r.mean() - (1.2 + 0.1 * (phi(-1) - phi(3)) / (Phi(3) - Phi(-1)))) < 0.005
    assert abs(np.median(np.log(f))) < 0.02 and abs(np.std(np.log(f)) - 0.2) < 0.01


# -- one case, in this process -------------------------------------------------------------

def test_pooled_fmus_give_the_fresh_result_bit_for_bit_and_faults_are_rows(fmu_dir, tmp_path):
    from cosim.engine.master import simulate
    from cosim.sweep.pool import FMUPool
    spec = spec_of(SMALL, fmu_dir, tmp_path)
    sc_fell, sc_ok = spec.scenario(spec.cases[0]), spec.scenario(spec.cases[3])
    fresh = simulate(sc_ok, fmu_dir).data
    pool = FMUPool(fmu_dir)
    try:
        pool.simulate(sc_fell)
        reused = pool.simulate(sc_ok).data
    finally:
        pool.close()
    assert all(np.array_equal(fresh[n], reused[n]) for n in fresh.dtype.names)
    digest = use_local(fmu_dir)
    task = {"case": 0, "key": "k", "scenario": sc_ok, "time_limit": 0.05, "steady_window": 0.5,
            "fmus": digest}
    row = run_case(task)
    assert row["outcome"] == "timed_out" and row["t_reached"] < 1.0 and "time limit" in row["message"]
    bad = spec.scenario(spec.cases[3])
    bad.parameters["plant.m"] = -1.0
    row = run_case({**task, "scenario": bad, "time_limit": 60})
    assert row["outcome"] == "fmu_error" and "m" in row["message"] and "plant" in row["message"]
    row = run_case({**task, "scenario": sc_ok, "time_limit": 60})
    assert row["outcome"] == "levitated" and row["t_reached"] == pytest.approx(1.0)


def test_the_master_runs_on_lent_fmus_resets_them_and_leaves_them_alive(fmu_dir):
    """simulate(fmus=...): the fresh result bit for bit from a reset instance, the instances alive."""
    import dataclasses
    from cosim.engine.fmu import CheckedFMU
    from cosim.engine.master import simulate
    from system import scenarios
    from system.wiring import ORDER, fmu_paths
    sc = dataclasses.replace(scenarios.fig11(), stop_time=0.3)
    fresh = simulate(sc, fmu_dir)
    paths = fmu_paths(fmu_dir)
    lent = {inst: CheckedFMU(paths[inst], inst) for inst in ORDER}
    try:
        calls = []
        first = simulate(sc, fmu_dir, fmus=lent, call_hook=lambda i, c, t, s: calls.append((i, c)))
        assert ("plant", "reset") not in calls and ("plant", "instantiate") not in calls   # fresh: used as is
        steps = []
        again = simulate(sc, fmu_dir, fmus=lent, step_hook=lambda k, t: steps.append((k, t)),
                         call_hook=lambda i, c, t, s: calls.append((i, c)))
        assert {(inst, "reset") for inst in ORDER} <= set(calls)
        assert all(f._alive for f in lent.values())                   # not freed by the master
        for res in (first, again):
            assert res.data.dtype.names == fresh.data.dtype.names
            assert all(np.array_equal(fresh[n], res[n]) for n in fresh.data.dtype.names)
            assert res.logs == fresh.logs                              # the run's own log, not the last
        assert [k for k, _ in steps] == list(range(1, fresh.steps + 1))
        assert steps[-1][1] == pytest.approx(0.3)
        with pytest.raises(ValueError, match="every instance"):
            simulate(sc, fmu_dir, fmus={"plant": lent["plant"]})
        with pytest.raises(ValueError, match="'plant' needs"):
            simulate(sc, fmu_dir, fmus=dict(lent, plant=lent["controller"]))
    finally:
        for f in lent.values():
            f.free()
    with pytest.raises(ValueError, match="has been freed"):
        simulate(sc, fmu_dir, fmus=lent)


def test_a_step_hook_stops_a_run_with_its_rows_and_a_time_limit_is_one(fmu_dir):
    import dataclasses
    from cosim.engine.fmu import CosimError
    from cosim.engine.hooks import TimeLimit, TimeLimitExceeded
    from cosim.engine.master import simulate
    from system import scenarios
    sc = dataclasses.replace(scenarios.fig11(), stop_time=0.3)

    def stop_at_100(k, t):
        if k == 100:
            raise CosimError("master", "test stop", t, "stopped by the test", [])
    with pytest.raises(CosimError, match="stopped by the test") as err:
        simulate(sc, fmu_dir, step_hook=stop_at_100)
    assert err.value.result.steps == 100 and len(err.value.result.data) == 101
    assert err.value.result.data["time"][-1] == pytest.approx(0.1)
    with pytest.raises(TimeLimitExceeded) as err:
        simulate(sc, fmu_dir, step_hook=TimeLimit(1e-3))
    assert 0 < err.value.result.steps < 300 and err.value.limit == 1e-3
    with pytest.raises(ValueError, match="must be > 0"):
        TimeLimit(0.0)


def test_the_pool_replaces_an_instance_that_refuses_the_reset(fmu_dir, monkeypatch):
    import dataclasses
    from cosim.engine.fmu import CosimError
    from cosim.engine.master import simulate
    from cosim.sweep.pool import FMUPool
    from system import scenarios
    sc = dataclasses.replace(scenarios.fig11(), stop_time=0.2)
    fresh = simulate(sc, fmu_dir).data
    pool = FMUPool(fmu_dir)
    try:
        pool.simulate(sc)
        broken = pool.fmus["controller"]
        real_call = broken.call

        def refuse_reset(method, *a, **k):
            if method == "reset":
                raise CosimError("controller", "reset", None, "refused by the test", [])
            return real_call(method, *a, **k)
        monkeypatch.setattr(broken, "call", refuse_reset)
        again = pool.simulate(sc).data
        assert pool.replaced == 1 and pool.fmus["controller"] is not broken and not broken._alive
        assert all(np.array_equal(fresh[n], again[n]) for n in fresh.dtype.names)
    finally:
        pool.close()


# -- sweeps on Dask ---------------------------------------------------------------------------

def test_small_sweep_end_to_end_on_a_local_cluster(fmu_dir, tmp_path):
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "cosim", "sweep", str(spec), "--out", str(out), "--workers", "2",
                        "--fmus", str(fmu_dir)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "dashboard: http" in p.stdout and "4/4 done" in p.stderr
    df = pd.read_parquet(out / "cases.parquet")
    assert list(df["case"]) == [0, 1, 2, 3] and set(METRICS) <= set(df.columns)
    assert pd.read_parquet(out / "table").shape[0] == 4
    low, nominal = df[df["plant.L/nom"] == 0.6], df[df["plant.L/nom"] == 1.0]
    assert (low["outcome"] == "fell").all() and (low["t_fall"] < 0.3).all()
    assert (nominal["outcome"] == "levitated").all()
    assert df["worker"].nunique() == 2
    from PIL import Image
    for name in ("maps.png", "tradeoff.png"):          # drawn: a real size, more than a few colours
        with Image.open(out / name) as im:
            assert im.width > 300 and len(im.convert("RGB").getcolors(1 << 16) or []) > 20, name
    report = (out / "report.md").read_text()
    assert "![maps](maps.png)" in report and "0.6: 0/2 !" in report
    # the target table: L 0.6 falls in both modes; at the nominal L zero-power brings the current
    # back to zero (below 10 mA) with the gap at rest: the target, in bold; semi-zero-power holds
    # but 0.7 s after the step is still moving (its 0.5 Hz filter: time constant 0.32 s): not bold
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in report.splitlines() if line.startswith("| 0.6 |") or line.startswith("| 1 |")}
    assert all(c.startswith("falls 0.") for c in rows["0.6"]), rows
    assert rows["1"][0] == "**holds, i to 0**" and rows["1"][1].startswith("holds, "), rows


def test_the_dashboard_address_serves_the_dashboard(scheduler):
    """bokeh is a dependency: the address the sweep prints answers with Dask's bokeh pages."""
    import urllib.request
    from distributed import Client
    with Client(scheduler) as client:
        link = client.dashboard_link
    with urllib.request.urlopen(link, timeout=60) as r:
        assert r.status == 200 and "bokeh" in r.read().decode().lower(), link


def test_a_sweep_row_equals_cosim_run_of_the_same_case(fmu_dir, tmp_path, scheduler):
    from cosim.__main__ import main
    spec = spec_of(SMALL, fmu_dir, tmp_path)
    summary = runner.run_sweep(spec, tmp_path / "sweep", fmu_dir, scheduler=scheduler, progress=False,
                               log=lambda *a: None)
    df = pd.read_parquet(summary.table)
    case = spec.cases[3]                                  # L nominal, semi-zero-power
    row = df[df["key"] == case.key].iloc[0]
    sets = [f"--set={k}={v!r}" for k, v in case.overrides.items()]
    assert main(["run", "fig11", "--out", str(tmp_path / "run"), "--fmus", str(fmu_dir), "--quiet",
                 *sets]) in (0, 3)
    data = read_csv(str(tmp_path / "run" / "fig11.csv"))
    outcome, t_fall, metrics = analyse(data, spec.scenario(case), spec.steady_window)
    assert outcome == row["outcome"] == "levitated"
    for m, v in metrics.items():      # the CSV keeps 16 significant digits
        if m == "coil_adoptions":     # from the controller's log, which a CSV does not keep
            assert math.isnan(v) and row[m] == 0.0      # L nominal: nothing adopted
            continue
        assert v == pytest.approx(row[m], rel=1e-12, abs=1e-15, nan_ok=True), m


def test_a_killed_worker_is_replaced_and_every_case_is_in_the_table(fmu_dir, tmp_path, scheduler,
                                                                    monkeypatch):
    monkeypatch.setenv("COSIM_SWEEP_TEST_HOOKS", "1")
    spec = spec_of("""
[study]
base = "fig11"
[set]
"scenario.stop_time" = 0.3
[grid]
"controller.tau" = [0.04, 0.045, 0.05, 0.055, 0.06, 0.065]
[test_only]
kill_cases = [2]
""", fmu_dir, tmp_path)
    summary = runner.run_sweep(spec, tmp_path / "out", fmu_dir, scheduler=scheduler, progress=False,
                               log=lambda *a: None)
    df = pd.read_parquet(summary.table)
    assert list(df["case"]) == list(range(6))
    crashed = df[df["outcome"] == "crashed"]
    assert list(crashed["case"]) == [2] and "died 2 times" in crashed["message"].iloc[0]
    assert (df[df["case"] != 2]["outcome"] == "levitated").all()


def test_a_resumed_sweep_computes_only_the_missing_cases(fmu_dir, tmp_path, scheduler):
    out = tmp_path / "out"
    first = spec_of(SMALL.replace("[1, 2]", "[2]"), fmu_dir, tmp_path, "first.toml")
    s1 = runner.run_sweep(first, out, fmu_dir, scheduler=scheduler, progress=False, log=lambda *a: None)
    assert s1.computed == 2
    before = pd.read_parquet(s1.table).set_index("key")
    bigger = spec_of(SMALL.replace("[0.6, 1.0]", "[0.6, 1.0, 1.2]").replace("[1, 2]", "[2]"),
                     fmu_dir, tmp_path, "bigger.toml")
    s2 = runner.run_sweep(bigger, out, fmu_dir, scheduler=scheduler, progress=False, log=lambda *a: None)
    assert s2.computed == 1 and s2.cases == 3
    after = pd.read_parquet(s2.table).set_index("key")
    assert len(after) == 3
    for key in before.index:      # untouched: same row, finished at the same time
        assert after.loc[key, "finished"] == before.loc[key, "finished"]
    s3 = runner.run_sweep(bigger, out, fmu_dir, scheduler=scheduler, progress=False, log=lambda *a: None)
    assert s3.computed == 0 and s3.workers == 0


# -- the linear analysis of the envelope (studies/linear_envelope.py) -------------------------

def _linear_envelope():
    import importlib.util
    spec = importlib.util.spec_from_file_location("linear_envelope", ROOT / "studies" / "linear_envelope.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_linear_analysis_blames_the_observers_coil_model_and_a_retuning_holds():
    """What studies/README.md says, computed: at L = 0.6 of nominal the nominal loop is unstable in
    every mode, its state feedback on the true states is not, nor is it with an observer that knows
    the plant's coil; the re-tuned candidate is stable over the target box's corners in every mode."""
    import maglev.design
    before = maglev.design.OBSERVER_SPEEDS
    le = _linear_envelope()
    from maglev.controller import MaglevController
    nominal = MaglevController(le.P)
    low = le.plant(L=0.6)
    for mode in (0, 1, 2):
        assert le.radius(mode, low, nominal) > 1.1, mode
        assert le.radius(mode, le.P, nominal) < 1.0, mode
        assert le.state_feedback_radius(mode, low, nominal) < 0.99, mode
        knows_coil = le.Hybrid(MaglevController(low), nominal)
        assert le.radius(mode, low, knows_coil) < 1.0, mode
    corners = [(L, R) for L in (0.6, 1.0, 1.5) for R in (0.7, 1.3)]
    w = le.worst(le.CANDIDATES["re-tuned"], corners)
    assert all(w[m][0] < 1.0 for m in (0, 1, 2)), w
    assert maglev.design.OBSERVER_SPEEDS == before      # restored
