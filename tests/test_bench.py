"""Smoke test of the benchmark (``python -m cosim.bench``) in its --quick mode.

It checks that every figure is computed, finite and self-consistent; it never
judges a timing target (those depend on the machine and its load).
"""
from __future__ import annotations

import math
from xml.etree import ElementTree

import numpy as np
import pytest

from cosim.bench import bench
from cosim.bench.floor import build_floor, interface
from system.wiring import COMPONENTS


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def _elements(xml: str):
    return [(e.tag, e.attrib) for e in ElementTree.fromstring(xml).iter()]


def test_floor_has_the_real_interfaces(fmu_dir, tmp_path):
    build_floor(fmu_dir, tmp_path)
    for model in COMPONENTS.values():
        _, real, real_structure = interface(fmu_dir / f"{model}.fmu")
        _, floor, floor_structure = interface(tmp_path / f"{model}.fmu")
        # name, type, causality, variability, initial, in the same order (same value references)
        assert [v[:5] for v in floor] == [v[:5] for v in real], model
        assert _elements(floor_structure) == _elements(real_structure), model


@pytest.fixture(scope="module")
def figures(fmu_dir):
    # a 0.3 s run with the step force at 0.1 s, and a 0.36 s memory run
    # two repeats, so that "the fastest of the repeats counts" is checked
    return bench.run_benchmark(quick=True, hours=1e-4, fmu_dir=fmu_dir, do_profile=True, repeat=2)


@pytest.mark.slow
def test_speed_figures_are_finite(figures):
    assert figures["experiment"]["steps"] == 300
    for name, run in figures["runs"].items():
        assert run["steps"] == 300, name
        assert run["wall"] > 0 and _finite(run["rtf"]) and run["rtf"] > 0, name
    for key in ("rtf_fmu", "rtf_python", "rtf_floor", "ratio_fmu_python", "ratio_fmu_floor",
                "rtf_fmu_stepping", "rtf_floor_stepping"):
        assert _finite(figures[key]) and figures[key] > 0, key
    # each timed run counts by its fastest repeat, every repeat's wall recorded beside it
    rep = figures["repeats"]
    assert {k: len(v) for k, v in rep.items()} == {"FMUs": 2, "Python": 2, "floor": 2}
    for name, walls in rep.items():
        assert figures["runs"][name]["wall"] == min(walls), name
    assert figures["ratio_fmu_python"] == pytest.approx(min(rep["FMUs"]) / min(rep["Python"]))
    assert figures["ratio_fmu_floor"] == pytest.approx(min(rep["FMUs"]) / min(rep["floor"]))


@pytest.mark.slow
def test_instrumented_loop_is_consistent(figures):
    # the master with the call hook gives the master's results, bit for bit
    assert figures["instrumented_matches_master"] == 0.0
    for key in ("instrumented", "instrumented_floor"):
        us = figures[key]["mean_us"]
        assert all(_finite(v) and v >= 0 for v in us.values()), key
        parts = sum(v for k, v in us.items() if k != "step")
        assert 0 < parts <= us["step"] * (1 + 1e-9), key
        assert us["step"] > 0 and bench.exchange_us(us) > 0
    assert set(figures["python_us"]) == {"disturbance", "controller", "plant"}


@pytest.mark.slow
def test_accuracy_figures_and_reference_convergence(figures):
    for key in ("err_fmu_ref", "err_python_ref", "err_fmu_python"):
        assert _finite(figures[key]["gap"]) and _finite(figures[key]["current"]), key
    # the quick run sees the step force: the magnet moves, so the errors compare something
    lo, hi = figures["gap_range"]
    assert hi - lo > 1e-4
    # the FMUs are the plain-Python models behind FMI: the same numbers
    assert figures["err_fmu_python"]["gap"] < 1e-12
    assert figures["err_fmu_python"]["current"] < 1e-9
    # the reference converged: rtol 1e-8, a bounded step and the other method all agree with it
    # far better than the 1 um / 1 mA targets
    checks = figures["err_ref_checks"]
    assert len(checks) == 3
    for name, e in checks.items():
        assert e["gap"] < 1e-10, name
        assert e["current"] < 1e-7, name


@pytest.mark.slow
def test_memory_figures(figures):
    mem = figures["memory"]
    assert mem["steps"] == 360
    assert 10 < mem["peak_MB"] < 10_000
    assert mem["peak_hour_MB"] >= mem["peak_MB"]
    assert mem["csv_MB"] > 0


@pytest.mark.slow
def test_targets_and_report(figures):
    targets = figures["targets"]
    assert [t["key"] for t in targets] == [t[0] for t in bench.TARGETS]
    text = bench.report(figures)
    for t in targets:
        v, limit = figures[t["key"]], t["limit"]
        assert t["value"] == v and v > 0, t["key"]
        # the verdict is the target's comparison of the figure with its limit ...
        holds = {">=": v >= limit, "<": v < limit, "<=": v <= limit}[t["op"]]
        assert t["ok"] is holds, t["key"]
        # ... by a factor that is the distance from the limit either way ...
        assert t["factor"] == pytest.approx(max(v / limit, limit / v)), t["key"]
        # ... and the printout says the same, once per target
        assert f"  {'PASS' if holds else 'MISS'}  {t['label']}: " in text, t["key"]
    verdicts = [line for line in text.splitlines() if line.startswith(("  PASS  ", "  MISS  "))]
    assert len(verdicts) == len(targets)
    assert "machine:" in text and "Targets" in text
    prof = figures["profile"]
    assert prof["own"] and prof["cumulative"] and prof["per_file"]
    assert "Where the time goes" in text


def test_judge_pass_and_miss():
    res = {t["key"]: t for t in bench.judge({"rtf_fmu": 5.0, "ratio_fmu_python": 1.0, "gap_err_fmu": 2e-6})}
    assert res["rtf_fmu"]["ok"] is False and res["rtf_fmu"]["factor"] == pytest.approx(2.0)
    assert res["ratio_fmu_python"]["ok"] is True and res["ratio_fmu_python"]["factor"] == pytest.approx(2.0)
    assert res["gap_err_fmu"]["ok"] is False and res["gap_err_fmu"]["factor"] == pytest.approx(2.0)
    assert res["peak_rss_hour_MB"]["ok"] is None


def test_state_scales_match_the_state():
    from maglev.plant import MaglevPlant

    plant = MaglevPlant()
    s = bench.state_scales(plant)
    assert s.shape == (len(plant.x),) and np.all(s > 0)
    assert s[0] == pytest.approx(plant.x[0])
    assert np.allclose(s[6:], plant.x[6:])   # flux linkages at z0, zero current


def test_interleaved_replay_of_a_copy_of_the_package(tmp_path):
    """``cosim.bench.interleaved``: this checkout's maglev and a copy of it, imported as a second
    package, replayed in turn: both give finite, positive figures, and the copy is a package of
    its own (its controller class is another object)."""
    import importlib
    import sys
    from pathlib import Path

    from cosim.bench import interleaved
    root = Path(__file__).resolve().parent.parent
    name = interleaved.package_copy(root, "maglev_copy_for_test", tmp_path)
    sys.path.insert(0, str(tmp_path))
    try:
        us = interleaved.compare({"this": "maglev", "copy": name}, seconds=0.2, repeat=1)
        copy = importlib.import_module(name + ".controller").MaglevController
        assert copy is not importlib.import_module("maglev.controller").MaglevController
    finally:
        sys.path.remove(str(tmp_path))
        for mod in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
            del sys.modules[mod]
    assert set(us) == {"this", "copy"}
    assert all(math.isfinite(v) and v > 0.0 for v in us.values()), us
