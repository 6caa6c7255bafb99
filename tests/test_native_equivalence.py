"""Equivalence of the native FMUs and their pythonfmu twins, measured on the paper's experiments.

Each native FMU in place of its twin (the others unchanged), and all three native together,
give the same trajectories as the pythonfmu set: gaps within 10 nm, currents within 10 uA,
voltages within 1 mV (the issue's tolerances; measured: about 1e-12 m, 1e-8 A, 1e-8 V, set by
the controller's design being computed in C to within ~1e-13 of scipy's), and every finding of
every experiment the same. The quick test runs two scenarios with the master on every set
(``FMU set`` folders written by build_fmu); the slow one runs all of cosim.paper.experiments on
the all-native sets.
"""
from __future__ import annotations


import numpy as np
import pytest

from build_fmu.native import find_compiler
from cosim.engine.master import simulate
from system import scenarios
from system.wiring import FMU_SETS, FmuSet

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler: no native FMUs")

GAP_TOL, CURRENT_TOL, VOLTAGE_TOL = 10e-9, 10e-6, 1e-3      # m, A, V
NATIVE_SETS = [name for name, native in FMU_SETS.items() if native]


def gaps_currents_voltages(ref, res) -> tuple[float, float, float]:
    """Largest differences of the plant's gaps [m], its currents [A] and the controller's voltages [V]."""
    def worst(cols):
        return max(float(np.max(np.abs(ref[c] - res[c]))) for c in cols)
    return (worst([f"plant.gap{k}" for k in range(1, 5)]), worst([f"plant.i{k}" for k in range(1, 5)]),
            worst([f"controller.e{k}" for k in range(1, 5)]))


@pytest.fixture(scope="module")
def references(fmu_dir):
    return {sc.name: simulate(sc, fmu_dir) for sc in (scenarios.fig7(), scenarios.fig11())}


@pytest.mark.parametrize("fmu_set", NATIVE_SETS)
def test_native_sets_follow_the_pythonfmu_trajectories(fmu_dir, references, fmu_set):
    for sc in (scenarios.fig7(), scenarios.fig11()):
        ref = references[sc.name]
        res = simulate(sc, FmuSet(fmu_dir, fmu_set))
        assert res.data.dtype.names == ref.data.dtype.names
        gap, cur, volt = gaps_currents_voltages(ref, res)
        assert gap <= GAP_TOL and cur <= CURRENT_TOL and volt <= VOLTAGE_TOL, (sc.name, gap, cur, volt)
        assert np.array_equal(ref["plant.contact"], res["plant.contact"])


def _columns(csv_path, names):
    """The named columns of a results CSV (other columns may hold text), as float arrays."""
    import csv
    with open(csv_path, newline="") as f:
        rows = list(csv.reader(f))
    header = [h.strip() for h in rows[0]]
    if not all(n in header for n in names):
        return None
    idx = [header.index(n) for n in names]
    data = np.array([[float(r[i]) for i in idx] for r in rows[1:]])
    return {n: data[:, k] for k, n in enumerate(names)}


_COLUMNS = [*(f"plant.gap{k}" for k in range(1, 5)), *(f"plant.i{k}" for k in range(1, 5)),
            *(f"controller.e{k}" for k in range(1, 5))]


#: The sets the slow test runs every experiment on: all three FMUs native (FMI 2.0 and 3.0).
#: Each single native FMU among pythonfmu twins runs fig7 and fig11 in the quick test above;
#: every experiment on those four sets as well cost 7 of a CI run's 34 minutes on an AMD EPYC
#: (2026-12-25), each of them running the Python controller or plant through all eleven.
ALL_NATIVE_SETS = [name for name in NATIVE_SETS if len(FMU_SETS[name]) == 3]


@pytest.mark.slow
def test_every_experiment_and_finding_the_same_on_the_all_native_sets(fmu_dir, tmp_path):
    from cosim.paper.experiments import EXPERIMENTS
    assert ALL_NATIVE_SETS == ["native", "native3"]
    for name, exp in EXPERIMENTS.items():
        ref = exp.run(fmu_dir, tmp_path / "pythonfmu" / name, {})
        for fmu_set in ALL_NATIVE_SETS:
            got = exp.run(fmu_dir / fmu_set, tmp_path / fmu_set / name, {})
            assert [(f.claim, f.ok) for f in got.findings] == [(f.claim, f.ok) for f in ref.findings], \
                (name, fmu_set)
            assert len(ref.csvs) == len(got.csvs)
            for csv_ref, csv_got in zip(ref.csvs, got.csvs):
                a, b = _columns(csv_ref, _COLUMNS), _columns(csv_got, _COLUMNS)
                if a is not None:
                    gap, cur, volt = gaps_currents_voltages(a, b)
                    print(f"{name} {fmu_set} {csv_ref.name}: gap {gap:.2g} m, current {cur:.2g} A, "
                          f"voltage {volt:.2g} V")
                    assert gap <= GAP_TOL and cur <= CURRENT_TOL and volt <= VOLTAGE_TOL, \
                        (name, fmu_set, csv_ref.name, gap, cur, volt)


#: Tunables set away from their defaults (maglev.config.TUNING_PARAMETERS), every one of them.
TUNED = {"controller.observer_speed1": 0.3, "controller.observer_speed2": 2.35,
         "controller.observer_speed3": 2.51, "controller.observer_speed4": 4.01,
         "controller.observer_speed5": 5.55, "controller.schedule_tau": 5e-3,
         "controller.current_limit_tau": 4e-3, "controller.timing_margin": 0.4,
         "controller.timing_persistence": 5, "controller.sensor_parity_tol": 0.3e-3,
         "controller.sensor_jump_tol": 0.3e-3, "controller.coil_tolerance": 0.08,
         "controller.coil_evidence": 20.0,
         # the other estimators' thresholds, each moved off its default (the runs stay alike)
         "controller.timing_excitation": 2e-3, "controller.timing_forgetting": 0.99,
         "controller.timing_ridge": 2e-4, "controller.timing_dead_band": 2e-3,
         "controller.timing_identified": 1e-12, "controller.sensor_range_tol": 0.08e-3,
         "controller.sensor_frozen_eps": 2e-12, "controller.sensor_move_eps": 2e-9,
         "controller.sensor_frozen_time": 0.02, "controller.sensor_recover_time": 0.15,
         "controller.sensor_persist_time": 0.06, "controller.coil_evidence_fast": 1.0,
         "controller.coil_evidence_max": 1000.0, "controller.coil_step_evidence": 5.0,
         "controller.coil_least_fast": 0.12, "controller.coil_least_slow": 1e-3,
         "controller.coil_forgetting": 0.996, "controller.coil_information": 2e-2,
         "controller.coil_confidence": 2.5, "controller.coil_agreement": 0.12,
         "controller.coil_noisy_agreement": 0.2, "controller.coil_stability": 0.06,
         "controller.coil_consistency": 0.12, "controller.coil_fit": 2e-2,
         "controller.coil_exact": 2e-4, "controller.coil_samples": 50.0,
         "controller.coil_excitation": 1.5e-3, "plant.L": 0.8 * 6.05e-3}


@pytest.mark.parametrize("fmu_set", ["native-controller", "native3-controller"])
def test_the_native_controller_at_other_tunables_follows_the_pythonfmu_one(fmu_dir, fmu_set):
    """Every FMU tunable set away from its default (the re-tuned observer, other time constants
    and thresholds; a plant of L x0.8 for the coil adaptation): fig11 with the native controller
    (FMI 2.0 and 3.0) in place of its twin, within the tolerances above; the tunables change the
    run far beyond them (the parameters reach the law)."""
    import dataclasses
    from maglev.config import TUNING_PARAMETERS
    assert {n.split(".")[1] for n in TUNED if n.startswith("controller.")} == \
        set(TUNING_PARAMETERS.names())
    sc = scenarios.fig11()
    tuned = dataclasses.replace(sc, parameters={**sc.parameters, **TUNED})
    ref = simulate(tuned, fmu_dir)
    res = simulate(tuned, FmuSet(fmu_dir, fmu_set))
    gap, cur, volt = gaps_currents_voltages(ref, res)
    assert gap <= GAP_TOL and cur <= CURRENT_TOL and volt <= VOLTAGE_TOL, (gap, cur, volt)
    assert np.array_equal(ref["plant.contact"], res["plant.contact"])
    plain = dataclasses.replace(sc, parameters={**sc.parameters, "plant.L": TUNED["plant.L"]})
    assert gaps_currents_voltages(simulate(plain, fmu_dir), ref)[1] > 100 * CURRENT_TOL


@pytest.mark.parametrize("leakage", [0.3, 0.6])
def test_the_native_plant_with_leakage_follows_the_pythonfmu_one(fmu_dir, leakage):
    """The plant's leakage part of L (maglev.magnet) in both plants: fig11 (20 N step,
    semi-zero-power) with plant.leakage set, the native plant in place of its twin, within the
    tolerances above; and the leakage changes the run (the test can fail), far beyond them."""
    import dataclasses
    sc = scenarios.fig11()
    leaky = dataclasses.replace(sc, parameters={**sc.parameters, "plant.leakage": leakage})
    ref = simulate(leaky, fmu_dir)
    res = simulate(leaky, FmuSet(fmu_dir, "native-plant"))
    gap, cur, volt = gaps_currents_voltages(ref, res)
    assert gap <= GAP_TOL and cur <= CURRENT_TOL and volt <= VOLTAGE_TOL, (gap, cur, volt)
    plain = simulate(sc, fmu_dir)
    assert gaps_currents_voltages(plain, ref)[1] > 100 * CURRENT_TOL


@pytest.mark.parametrize("fmu_set", ["pythonfmu", "native-plant"])
def test_the_plants_declare_and_refuse_a_leakage_of_0_9_or_more(fmu_dir, fmu_set):
    """Range [0, 0.9): both plants declare max = the double below 0.9 (FMI's max is inclusive)
    and a run with 0.9 is refused with a message naming the parameter."""
    import dataclasses
    import math
    from fmpy import read_model_description
    from system.wiring import fmu_paths
    path = fmu_paths(FmuSet(fmu_dir, fmu_set))["plant"]
    v = {v.name: v for v in read_model_description(str(path)).modelVariables}["leakage"]
    assert float(v.max) == math.nextafter(0.9, 0.0) and float(v.min) == 0.0
    sc = scenarios.fig11()
    bad = dataclasses.replace(sc, stop_time=0.01,
                              parameters={**sc.parameters, "plant.leakage": 0.9})
    from cosim.engine.fmu import CosimError
    with pytest.raises(CosimError, match=r"leakage = 0\.9 is out of range: allowed \[0, 0\.9\)"):
        simulate(bad, FmuSet(fmu_dir, fmu_set))
