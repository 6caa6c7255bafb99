"""The C runner (``cosim.runner``): the master's rows and logs bit for bit on the native FMI 2.0
and 3.0 sets in both orders, a refused call as the master reports it, the time limit, the engine
each tool picks, and a worker killed in the middle of a C run recorded as a crashed row."""
from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from cosim.engine.fmu import CosimError
from cosim.engine.hooks import TimeLimitExceeded
from system import scenarios
from system.wiring import FmuSet


@pytest.fixture(scope="module")
def runner_lib():
    from cosim.runner import available
    why = available()
    if why:
        pytest.skip(f"the C runner cannot be built here: {why}")


def _same(a, b) -> bool:
    """The same columns in the same order and every value the same bits (NaN equal to NaN)."""
    if a is None or b is None:
        return a is None and b is None
    return (a.dtype.names == b.dtype.names and len(a) == len(b) and
            all(np.array_equal(a[n], b[n], equal_nan=True) for n in a.dtype.names))


def _cases():
    """Scenarios that exercise everything the runner takes as data: parameters of both types,
    scheduled inputs stepping mid-run (an Integer mode and a Real reference), the gap noise."""
    fig11 = dataclasses.replace(scenarios.fig11(), stop_time=1.5)
    fig19 = dataclasses.replace(scenarios.fig19a(), stop_time=1.2)
    fig21 = dataclasses.replace(scenarios.fig21(), stop_time=1.0)
    sched = dataclasses.replace(fig11, name="scheduled",
                                inputs={"controller.mode": [(0.0, 0), (0.4, 1), (0.9, 2)],
                                        "controller.z_ref": [(0.0, 5e-3), (0.6, 5.5e-3)]},
                                parameters={**fig11.parameters, "controller.observer": 1, "plant.m": 5.5})
    noisy = dataclasses.replace(fig11, name="noisy", gap_noise=2e-6, noise_seed=7)
    return [fig11, fig19, fig21, sched, noisy]


@pytest.mark.parametrize("fmi", ["native", "native3"])
@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
def test_the_runner_gives_the_masters_rows_and_logs_bit_for_bit(native, runner_lib, fmi, order):
    from cosim.runner import Runner
    from cosim.sweep.pool import FMUPool
    fs = FmuSet(native, fmi)
    master = FMUPool(fs, engine="master")
    runner = Runner(fs)
    try:
        for sc in _cases():
            sc = dataclasses.replace(sc, order=order)
            for _ in range(2):          # fresh instances, then reset ones
                a = master.simulate(sc)
                b = runner.simulate(sc)
                assert a.engine == "master" and b.engine == "runner"
                assert _same(a.data, b.data), sc.name
                assert a.logs == b.logs and a.steps == b.steps
    finally:
        runner.close()
        master.close()


@pytest.mark.parametrize("fmi", ["native", "native3"])
def test_a_refused_call_is_the_masters_error_with_the_rows_up_to_it(native, runner_lib, fmi):
    from cosim.runner import Runner
    from cosim.sweep.pool import FMUPool
    fs = FmuSet(native, fmi)
    base = dataclasses.replace(scenarios.fig11(), stop_time=0.6)
    bad_param = dataclasses.replace(base, parameters={**base.parameters, "plant.m": -1.0})
    # mid-run: the mode input steps to a value the controller refuses
    bad_input = dataclasses.replace(base, inputs={"controller.mode": [(0.0, 2), (0.3, 7)]})
    master = FMUPool(fs, engine="master")
    runner = Runner(fs)
    try:
        for sc in (bad_param, bad_input, base):
            errors = []
            for engine in (master, runner):
                with pytest.raises(CosimError) as info:     # the base case: a time limit at once
                    engine.simulate(sc, time_limit=1e-4 if sc is base else None)
                errors.append(info.value)
            m, r = errors
            if sc is base:
                assert isinstance(m, TimeLimitExceeded) and isinstance(r, TimeLimitExceeded)
                assert r.result.data is not None and len(r.result.data) < 601
                continue
            assert (m.fmu, m.call, m.time) == (r.fmu, r.call, r.time)
            assert str(m) == str(r) and m.log == r.log
            assert _same(m.result.data, r.result.data)
        ok = runner.simulate(base)          # the instances serve the next case as usual
        assert _same(ok.data, master.simulate(base).data)
    finally:
        runner.close()
        master.close()


def test_each_tool_picks_the_runner_where_it_can_and_says_why_not(native, runner_lib, monkeypatch):
    from cosim.runner import simulate, why_master
    sc = dataclasses.replace(scenarios.fig7(), stop_time=0.2)
    assert simulate(sc, FmuSet(native, "native")).engine == "runner"
    assert simulate(sc, FmuSet(native, "native3")).engine == "runner"
    assert "not a native FMU" in simulate(sc, native).engine          # the pythonfmu set
    clocked = dataclasses.replace(sc, clocked=True)
    assert "clocked" in simulate(clocked, FmuSet(native, "native3")).engine
    assert "call hook" in why_master(sc, FmuSet(native, "native"), call_hook=print)
    from cosim.engine.master import simulate as master
    from cosim.sweep.pool import FMUPool
    pool = FMUPool(FmuSet(native, "native3"))      # a sweep's worker: either engine, case by case
    try:
        for case in (sc, clocked, sc):
            res = pool.simulate(case)
            assert res.engine == ("runner" if case is sc else
                                  "master: a clocked scenario (FMI 3.0 Event Mode: the master ticks the clock)")
            assert _same(res.data, master(case, FmuSet(native, "native3")).data)
    finally:
        pool.close()
    monkeypatch.setenv("COSIM_ENGINE", "master")
    assert simulate(sc, FmuSet(native, "native")).engine.startswith("master")


def test_cosim_run_says_which_engine_ran(native, runner_lib, tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    r = subprocess.run([sys.executable, "-m", "cosim", "run", "fig7", "--quiet", "--fmus",
                        str(native / "native"), "--out", str(tmp_path / "run")], cwd=root,
                       capture_output=True, text=True)
    assert "engine: the C runner" in r.stdout, r.stdout + r.stderr


def test_a_worker_killed_in_the_middle_of_a_c_run_is_a_crashed_row(native, runner_lib, tmp_path,
                                                                    monkeypatch):
    """The case's worker is SIGKILLed 0.05 s into its 60 s run (in the C loop, which takes more
    than that even at 1000x real time): the sweep records it as crashed, the other cases of its
    batch run again on their own and levitate, and this process goes on."""
    from cosim.sweep import runner
    from cosim.sweep.spec import load_spec
    monkeypatch.setenv("COSIM_SWEEP_TEST_HOOKS", "1")
    fs = native / "native"
    spec_path = tmp_path / "kill.toml"
    spec_path.write_text("""
[study]
base = "fig7"
[set]
"scenario.stop_time" = 0.5
[grid]
"controller.tau" = [0.04, 0.045, 0.05, 0.055, 0.06, 0.065, 0.07, 0.075]
[test_only]
kill_mid_run = [3]
""")
    spec = load_spec(spec_path, fs)
    spec.cases[3].values["scenario.stop_time"] = 60.0
    long = spec.scenario

    def scenario(case):
        sc = long(case)
        return dataclasses.replace(sc, stop_time=60.0) if case.index == 3 else sc
    monkeypatch.setattr(spec, "scenario", scenario)
    monkeypatch.setattr(runner, "BATCH_SECONDS", 10.0)      # batches of several cases
    logs = []
    summary = runner.run_sweep(spec, tmp_path / "out", fs, workers=2, progress=False, log=logs.append)
    df = pd.read_parquet(summary.table)
    assert list(df["case"]) == list(range(8))
    crashed = df[df["outcome"] == "crashed"]
    assert list(crashed["case"]) == [3], df[["case", "outcome", "message"]]
    assert (df[df["case"] != 3]["outcome"] == "levitated").all()
    assert any("the C runner: 7 cases" in line for line in logs), logs


def test_the_sweep_benchmark_prints_its_targets_on_the_native_set(native, runner_lib):
    """A smoke run of ``python -m cosim.sweep.bench`` (figures not representative): the bare
    runner, both sweeps, and the three targets it is judged by, each with its figure."""
    import re
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    r = subprocess.run([sys.executable, "-m", "cosim.sweep.bench", "--cases", "8", "--master-cases", "1",
                        "--stop", "0.2", "--big", "0", "--no-markdown", "--fmus", str(native / "native")],
                       cwd=root, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = r.stdout
    assert re.search(r"bare C runner, plain loop, reused instances: [\d.]+ ms/case .*x real time", out), out
    assert re.search(r"sweep, 1 worker: .*\d+x real time per worker", out), out
    assert re.search(r"speed-up with 2 workers: [\d.]+x \(target >= 1.8x\)", out), out
    assert re.search(r"engine cost per case, sweep on 1 worker / the bare runner: [\d.]+x \(target <= 1.2x", out), out
    assert re.search(r"C loop \(native_loop\) \d+x real time .*target >= 1000x\), C runner from Python \d+x", out), out
