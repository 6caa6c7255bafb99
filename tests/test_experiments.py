"""The paper's experiments on the co-simulated FMUs: each claim through the Outcome's findings,
and the same physics asserted again directly on the CSV data the experiment wrote.

The direct assertions use only the recorded columns and the closed-form force law of
``maglev.magnet`` (not the experiments' own helpers), so a wrong analysis in
``cosim.paper.experiments`` cannot hide a wrong result. Some scenarios are shortened through the
overrides mechanism where the claim allows it (the semi-zero-power currents decay with a time
constant of about 1 / (2 pi fc) = 0.32 s, so 3 s after an event is ten of them).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.util import read_csv

import paper_runs
from cosim.paper import experiments as E
from system import scenarios
from maglev import magnet
from maglev.parameters import G, MagnetParameters

P = MagnetParameters()
K_A, K_B = magnet.force_slopes(P, P.z0, 0.0)
PNG = b"\x89PNG\r\n\x1a\n"

pytestmark = pytest.mark.slow


def run(name, fmu_dir, tmp_path, overrides=None):
    """Run experiment ``name``; check the files it promises; return (outcome, {csv stem: data}).

    Without overrides the run is the session's one of ``paper_runs`` (test_readme_figures reads
    the same)."""
    if overrides is None:
        out = paper_runs.outcome(name, fmu_dir, tmp_path)
    else:
        out = E.run(name, fmu_dir, tmp_path / name, overrides)
    assert out.name == name and out.findings
    assert out.figures and all(p.read_bytes()[:8] == PNG for p in out.figures)
    data = {p.stem: read_csv(str(p)) for p in out.csvs}
    return out, data


def at(d, col, t0, t1):
    """Samples of column ``col`` with t0 <= time <= t1."""
    m = (d["time"] >= t0) & (d["time"] <= t1)
    assert m.any()
    return d[col][m]


def coil_max(d, prefix, t0, t1):
    return max(np.max(np.abs(at(d, f"{prefix}{k}", t0, t1))) for k in range(1, 5))


def assert_findings(out, n_expected=None):
    failed = [f"{f.claim} -> {f.measured}" for f in out.findings if not f.ok]
    assert not failed, "\n".join(failed)
    if n_expected is not None:
        assert len(out.findings) == n_expected


def test_fig6_integral_term_removes_the_steady_gap_error(fmu_dir, tmp_path):
    out, d = run("fig6", fmu_dir, tmp_path)
    assert_findings(out)
    a, b = d["fig6a"], d["fig6b"]
    stop = a["time"][-1]
    err_a = at(a, "plant.z", stop - 0.2, stop) - at(a, "controller.z_ref", stop - 0.2, stop)
    err_b = at(b, "plant.z", stop - 0.2, stop) - at(b, "controller.z_ref", stop - 0.2, stop)
    # without the integral the payload pulls the magnet away from the track ...
    assert np.all(err_a > 0.1e-3)
    # ... with it the gap is the command, and the coils carry the payload instead
    assert np.max(np.abs(err_b)) < 1e-6
    assert np.mean(at(b, "plant.i1", stop - 0.2, stop)) > np.mean(at(b, "plant.i1", 1.2, 1.4)) + 0.5
    assert np.all(a["plant.contact"] == 0) and np.all(b["plant.contact"] == 0)


def test_fig7_zero_power_moves_the_gap_and_returns_the_current_to_zero(fmu_dir, tmp_path):
    out, d = run("fig7", fmu_dir, tmp_path)
    assert_findings(out)
    d = d["fig7"]
    F, t_step = scenarios.fig7().parameters["disturbance.F_step"], scenarios.fig7().parameters["disturbance.t_step"]
    stop = d["time"][-1]
    z_before = np.mean(at(d, "plant.z", t_step - 0.2, t_step - 0.01))
    z_after = np.mean(at(d, "plant.z", stop - 0.2, stop))
    assert abs(z_before - P.z0) < 1e-6
    # the closed form of the calibrated force law: the PMs alone hold m g + F there
    z_pm = magnet.zero_power_gap(P, P.m * G + F)
    assert abs(z_after - z_pm) < 0.01 * F / K_A
    # physics that disagrees with the paper's 4.2 mm, on purpose: the linear model is lower still
    assert 4.2e-3 < P.z0 - F / K_A < z_after < z_before
    assert coil_max(d, "plant.i", stop - 0.2, stop) < 0.01 * F / K_B
    assert coil_max(d, "controller.e", stop - 0.2, stop) < P.R * 0.01 * F / K_B
    # zero power at the end, not during the transient: the coils did work to move the magnet
    assert np.max(np.abs(d["plant.i1"])) > 10 * 0.01 * F / K_B
    assert abs(out.metrics["z_after"] - z_after) < 1e-9


def test_fig9_disturbance_observer_estimates_velocity_and_force(fmu_dir, tmp_path):
    out, d = run("fig9", fmu_dir, tmp_path)
    assert_findings(out)
    a, b = d["fig9a"], d["fig9b"]
    sc = scenarios.fig9(True).parameters
    t_unload, W = sc["disturbance.t_unload"], sc["disturbance.load_mass"] * G
    w = (t_unload - 0.3, t_unload - 0.01)
    off_a = at(a, "controller.dz_hat", *w) - at(a, "plant.dz", *w)
    off_b = at(b, "controller.dz_hat", *w) - at(b, "plant.dz", *w)
    true_rate = np.max(np.abs(at(a, "plant.dz", *w)))
    # the Luenberger observer's rate estimate is off although the magnet stands still
    assert np.min(np.abs(off_a)) > 100 * max(true_rate, 1e-6)
    assert np.max(np.abs(off_b)) < 1e-3 * np.min(np.abs(off_a))
    # the offset is there only while the force acts
    before = at(a, "controller.dz_hat", 1.2, 1.49) - at(a, "plant.dz", 1.2, 1.49)
    assert np.max(np.abs(before)) < 0.01 * np.min(np.abs(off_a))
    Fd = at(b, "controller.Fd_hat", *w)
    assert np.max(np.abs(Fd - W)) < 0.02 * W
    # the Luenberger observer has no force estimate
    assert np.all(a["controller.Fd_hat"] == 0.0)


def test_fig11_semi_zero_power_current_decays_slowly_to_zero(fmu_dir, tmp_path):
    out, d = run("fig11", fmu_dir, tmp_path, {"scenario.stop_time": 4.5})
    assert_findings(out)
    d = d["fig11"]
    t_step, F = 1.0, 20.0
    fc = scenarios.fig11().parameters["controller.fc"]
    tau = 1.0 / (2 * math.pi * fc)
    iz = sum(d[f"plant.i{k}"] for k in range(1, 5)) / 4
    t = d["time"]
    peak = np.max(np.abs(iz[t >= t_step]))
    # slowly: half a filter time constant after the peak more than a tenth is left ...
    k_pk = np.argmax(np.abs(iz) * (t >= t_step))
    assert abs(iz[np.searchsorted(t, t[k_pk] + 0.5 * tau)]) > 0.1 * peak
    # ... but it does converge to zero
    assert coil_max(d, "plant.i", 4.0, 4.5) < 0.01 * F / K_B
    assert abs(np.mean(at(d, "plant.z", 4.0, 4.5)) - magnet.zero_power_gap(P, P.m * G + F)) < 0.01 * F / K_A


def test_fig12_semi_zero_power_vibrates_less_for_more_current(fmu_dir, tmp_path):
    out, d = run("fig12", fmu_dir, tmp_path, {"scenario.stop_time": 4.6})
    assert_findings(out)
    semi, zero = d["fig12_mode2"], d["fig12_mode1"]
    w = (2.6, 4.6)           # after 5 filter time constants, 4 whole periods of 2 Hz
    assert np.ptp(at(semi, "plant.z", *w)) < 0.9 * np.ptp(at(zero, "plant.z", *w))
    assert np.ptp(at(semi, "plant.i1", *w)) > 1.1 * np.ptp(at(zero, "plant.i1", *w))
    assert np.mean(at(semi, "plant.P_coil", *w)) > np.mean(at(zero, "plant.P_coil", *w))
    # the force really is the 2 Hz one of the scenario
    assert abs(np.max(at(semi, "disturbance.F_z", *w)) - 10.0) < 0.1


def test_fig15_estimate_error_is_the_force_laws_linearisation_error(fmu_dir, tmp_path):
    out, d = run("fig15", fmu_dir, tmp_path)
    assert_findings(out)
    d = d["fig15"]
    stop = d["time"][-1]
    w = (stop - 0.3, stop)
    F = np.mean(at(d, "disturbance.F_z", *w))
    z = np.mean(at(d, "plant.z", *w))
    i = np.mean(at(d, "plant.i1", *w))
    err = np.mean(at(d, "controller.Fd_hat", *w)) - F
    # the paper's observer, linear at (z0, 0), would be several newtons off at this point ...
    f_true = 4 * magnet.pole_force(P, z, i)
    f_nominal = P.m * G + K_A * (P.z0 - z) + K_B * i
    assert f_nominal - f_true < -0.05 * F
    # ... the gain-scheduled one is off by no more than its cell's curvature allows
    assert abs(err) < 0.1 * abs(f_nominal - f_true)
    assert abs(err - out.metrics["error_predicted"]) < K_A * 1e-6
    # and the real force balance holds: the plant's magnets carry m g + F
    assert abs(np.mean(at(d, "plant.F_mag", *w)) - (P.m * G + F)) < 1e-3


def test_fig19_gap_length_step_and_payload(fmu_dir, tmp_path):
    out, d = run("fig19", fmu_dir, tmp_path)
    assert_findings(out)
    a, b = d["fig19a"], d["fig19b"]
    z_from, z_to = a["controller.z_ref"][0], a["controller.z_ref"][-1]
    assert (z_from, z_to) == (5e-3, 7e-3)
    assert np.max(a["plant.z"]) < z_to + 0.1 * (z_to - z_from)
    assert np.max(a["plant.z"]) > z_to        # it does overshoot a little (Kessler: ~6 %)
    assert abs(a["plant.z"][-1] - z_to) < 1e-6
    assert abs(b["plant.z"][-1] - P.z0) < 1e-6
    i_needed = magnet.equilibrium_current(P, P.z0, (P.m + 1.0) * G)
    assert abs(b["plant.i1"][-1] - i_needed) < 0.01 * G / K_B
    assert abs(b["controller.e1"][-1] - P.R * i_needed) < 0.01 * P.R * G / K_B


def test_fig20_semi_zero_power_payload_gap_shrinks_voltage_to_zero(fmu_dir, tmp_path):
    out, d = run("fig20", fmu_dir, tmp_path, {"scenario.stop_time": 4.5})
    assert_findings(out)
    d = d["fig20"]
    W = 1.0 * G
    z_end = np.mean(at(d, "plant.z", 4.2, 4.5))
    assert z_end < P.z0 - 0.3e-3
    assert abs(z_end - magnet.zero_power_gap(P, P.m * G + W)) < 0.01 * W / K_A
    assert coil_max(d, "controller.e", 4.2, 4.5) < P.R * 0.01 * W / K_B


def test_fig21_unbalanced_load_tilts_the_magnet_on_poles_1_and_4(fmu_dir, tmp_path):
    ov = {"disturbance.t_load": 0.5, "disturbance.t_unload": 3.5, "scenario.stop_time": 6.5}
    out, d = run("fig21", fmu_dir, tmp_path, ov)
    assert_findings(out)
    d = d["fig21"]
    W = 0.4 * G
    tol = 0.01 * W / K_A
    gap = {k: d[f"plant.gap{k}"] for k in range(1, 5)}
    before = {k: np.mean(at(d, f"plant.gap{k}", 0.2, 0.49)) for k in gap}
    loaded = {k: np.mean(at(d, f"plant.gap{k}", 3.2, 3.49)) for k in gap}
    end = {k: np.mean(at(d, f"plant.gap{k}", 6.2, 6.5)) for k in gap}
    # the load sits on the line x = -d: poles 1 and 4 alike, poles 2 and 3 alike
    assert abs(loaded[1] - loaded[4]) < 1e-7 and abs(loaded[2] - loaded[3]) < 1e-7
    # poles 1, 4 rise to where each PM carries a quarter of m g plus half the load
    g14 = magnet.zero_power_gap(P, 4 * (P.m * G / 4 + W / 2))
    assert abs(loaded[1] - g14) < tol and loaded[1] < before[1] - 0.2e-3
    assert abs(loaded[2] - before[2]) < tol
    assert coil_max(d, "plant.i", 3.2, 3.49) < 0.01 * W / K_B
    assert all(abs(end[k] - before[k]) < tol for k in gap)
    assert np.all(d["plant.contact"] == 0)
    assert min(np.min(g) for g in gap.values()) > 4e-3


def test_registry_names_titles_and_an_unknown_name():
    assert list(E.EXPERIMENTS) == ["fig6", "fig7", "fig9", "fig11", "fig12", "fig13", "fig14", "fig15",
                                   "fig19", "fig20", "fig21"]
    assert all(e.name == n and e.title for n, e in E.EXPERIMENTS.items())
    with pytest.raises(KeyError, match="fig8"):
        E.run("fig8", "fmus", "out")


def test_overrides_route_to_parameters_inputs_and_the_run():
    sc = E.apply_overrides(scenarios.fig19a(), {"controller.z_ref": 6e-3, "plant.m": 7.0,
                                                "scenario.stop_time": 1.5, "controller.mode": 1},
                           inputs={"controller.z_ref", "controller.mode"})
    assert sc.inputs["controller.z_ref"] == 6e-3 and sc.inputs["controller.mode"] == 1
    assert sc.parameters["plant.m"] == 7.0 and sc.stop_time == 1.5
    assert scenarios.fig19a().stop_time == 2.0          # the original is left alone
    from cosim.engine.validation import ScenarioError
    with pytest.raises(ScenarioError, match="stop_time"):
        E.apply_overrides(scenarios.fig7(), {"scenario.stoptime": 1})
    with pytest.raises(ScenarioError, match="instance"):
        E.apply_overrides(scenarios.fig7(), {"ctrl.fc": 1})
