"""The native controller law (native/controller) against the Python reference, maglev.controller.

The C law is compiled into a shared library (``native/controller_ctypes.py``: ``cc -shared
-fPIC`` with the FMUs' warning flags) and driven through ctypes:

- the design of one degree of freedom against ``maglev.design.design_dof``, field by field, over
  gaps 4..10 mm, currents -10..10 A, both kinds of degree of freedom, both design modes,
  delay_steps 0/1, observer on/off, integral on/off, other Ts, tau and plants;
- the closed loop, sample by sample: the plain-Python plant driven by the C controller and,
  separately, by ``MaglevController`` on the paper's scenarios; gaps within 10 nm, currents
  within 10 uA, voltages within 1 mV over the whole run (issue 11's tolerances), and the same
  sensor-fault codes and messages;
  also with steps of 2, 3 and 5 ms and mixed 1, 2, 3 ms steps (a design for each), under a Jacobi
  master with delay_steps auto (the switch to 1 on the same sample), and an explicit delay the
  host contradicts reported on the same sample with the same message;
- the online coil identification (adapt_coil = 1, ``maglev.coil``) on plants whose L and R are
  0.6 and 0.7, or 1.5 and 1.3, of the nominal, in zero-power and gap-length control, under
  Gauss-Seidel and under Jacobi with delay_steps auto, and with L 0.7 under reverse Gauss-Seidel
  with mixed 1, 2, 3 ms steps: the same tolerances, and the coil adopted on the same sample with
  the same factors (bit for bit) and the same event message; on Table 1's plant under 10 um rms
  gap noise (seeded, the same in both runs) the same coils on the same samples;
- the state is a plain struct: a copy mid-run continues identically to the bit;
- bad parameters and steps outside the served range are refused with the Python's messages, and
  a closing step of 1e-13 s is a hold in both.

``python tests/test_native_controller.py`` prints the measured differences of every scenario.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from unittest import mock

import numpy as np
import pytest

import maglev.design as design
from maglev.controller import MaglevController
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER
from maglev.parameters import G, MagnetParameters
from maglev.plant import MaglevPlant, PlantInputs
from native_ctypes import load as load_ctypes

ROOT = Path(__file__).resolve().parent.parent
P = MagnetParameters()
H = 1e-3


cc = load_ctypes()
needs_cc = pytest.mark.skipif(cc.compiler() is None, reason="no C compiler on this machine")


@pytest.fixture(scope="module")
def lib():
    if cc.compiler() is None:
        pytest.skip("no C compiler on this machine")
    path, warnings = cc.build()
    assert warnings == "", f"the law does not compile warning-free:\n{warnings}"
    return cc.Library(path)


def python_controller(**kw) -> MaglevController:
    """The reference, configured as the pythonfmu MaglevController FMU configures it."""
    params = kw.pop("params", P)
    return MaglevController(params, **kw)


# -- the constants the C law copies ------------------------------------------------------------
def header_constants() -> dict:
    """The numeric #defines of the law's headers."""
    import re
    out = {}
    for h in cc.HEADERS:
        for name, value in re.findall(r"^#define (MGL_\w+) ([-+0-9.e]+)\b", h.read_text(), re.M):
            out[name] = float(value)
    return out


def test_the_constants_of_the_c_law_are_the_python_s():
    import maglev.coil as coil
    import maglev.parameters as par
    import maglev.timing as timing
    h = header_constants()
    pairs = {"MGL_VOLTAGE_DISTURBANCE": float(design.VOLTAGE_DISTURBANCE),
             "MGL_G": par.G, "MGL_M": par.M,
             "MGL_J": par.J, "MGL_N_TURNS": par.N_TURNS, "MGL_R_COIL": par.R_COIL,
             "MGL_L_COIL": par.L_COIL, "MGL_Z0": par.Z0, "MGL_S_POLE": par.S_POLE,
             "MGL_E_PM": par.E_PM, "MGL_L_PM": par.L_PM, "MGL_D_POLE": par.D_POLE,
             "MGL_GAP_STOPS": par.GAP_STOPS,
             "MGL_COIL_RIDGE": coil.RIDGE, "MGL_COIL_FACTOR_STEP": coil.FACTOR_STEP,
             "MGL_N_OBSERVER_SPEEDS": len(design.OBSERVER_SPEEDS)}
    for name, value in pairs.items():
        assert h[name] == value, name
    # the regressions, the means they difference and their bookkeeping
    n = int(h["MGL_COIL_N_SCALES"])
    assert tuple((h[f"MGL_COIL_SCALE{j}_WINDOW"], h[f"MGL_COIL_SCALE{j}_MEAN"])
                 for j in range(n)) == coil.SCALES
    n = int(h["MGL_COIL_N_MEANS"])
    assert tuple(h[f"MGL_COIL_MEAN{j}"] for j in range(n)) == coil.MEANS
    assert tuple(h[f"MGL_COIL_LOOKBACK{j}"] for j in range(n)) == coil.LOOKBACK
    assert h["MGL_COIL_MEAN_MAX"] == coil.MEANS[-1]
    assert h["MGL_COIL_LOOKBACK_MAX"] == max(coil.LOOKBACK)
    assert h["MGL_COIL_RESUM"] == coil.RESUM and h["MGL_COIL_SAMPLE"] == coil._SAMPLE
    # KNV0's iterations, as design_dof calls place_poles
    import inspect
    assert h["MGL_KNV0_MAXITER"] == design.KNV0_MAXITER
    assert "maxiter=KNV0_MAXITER)" in inspect.getsource(design._observer)


def test_the_c_configuration_s_defaults_are_controller_config_s(lib):
    """mgl_controller_default_params (generated from the Python, build_fmu.controller_table) gives
    every field of ControllerConfig(): the FMU's parameters, the design's tunables, the three
    estimators' settings."""
    import dataclasses

    from maglev.config import ControllerConfig
    config = ControllerConfig()
    p = cc._params(lib)
    for f in cc.ControllerParams._fields_:
        name = f[0]
        if name == "nominal":
            assert tuple(getattr(p.nominal, n) for n in cc.PLANT_FIELDS) == \
                tuple(getattr(config.params, n) for n in cc.PLANT_FIELDS)
        elif name in cc.SETTINGS_STRUCTS:
            want = cc.settings_struct(getattr(config, name))
            assert bytes(getattr(p, name)) == bytes(want), name
            assert len(cc.SETTINGS_STRUCTS[name]._fields_) == \
                len(dataclasses.fields(getattr(config, name))) + (name == "coil"), name
        elif name in cc.DESIGN_FIELDS:
            value = getattr(p, name)
            value = tuple(value) if name in ("observer_speeds", "schedule_gaps") else value
            assert value == getattr(config, name), name
        else:
            flag = {"observer": "disturbance_observer"}.get(name, name)
            assert getattr(p, name) == getattr(config, flag), name


# -- the design -------------------------------------------------------------------------------
def exact_kessler_poles(order, tau, gamma=2.0):
    """Kessler's poles in closed form (gamma = 2), in kessler_poles' order: what the C uses."""
    assert gamma == 2.0
    if order == 4:
        return np.array([-2 - 2j, -2 - 2j, -2 + 2j, -2 + 2j]) / tau
    return np.array([-1 - math.sqrt(3) * 1j, -2, -1 + math.sqrt(3) * 1j]) / tau


def rel(a, b) -> float:
    """Largest difference relative to the largest magnitude of the reference b."""
    a, b = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    scale = np.abs(b).max()
    return float(np.abs(a - b).max() / scale) if scale > 0 else float(np.abs(a).max())


#: Tolerances of the C design against design_dof, relative to each field's largest entry.
#: - Phi, Gam, off: a matrix exponential of a small matrix, exact to rounding (measured 4e-15).
#: - Fx, Fw, Kr: Ackermann with scaled states, its rounding amplified by the conditioning of the
#:   controllability matrix (measured 8e-11).
#: - Fu (the delay gain, a small difference of large terms) and M (five KNV0 iterations on poles
#:   near 1): the Python's own results move by 1.9e-9 (Fu) and 1.7e-9 (M) when its model is
#:   perturbed by one unit in the last place (measured: K_A, K_B, L, m times 1 +/- 2.2e-16), so no
#:   implementation agrees with it beyond a few 1e-9; measured 3.8e-9 and 2.5e-9.
TOL = {"Phi": 1e-12, "Gam": 1e-12, "off": 1e-12, "Fx": 1e-9, "Fw": 1e-9, "Kr": 1e-9,
       "Fu": 1e-8, "M": 1e-8}
#: Against design_dof as it is: its np.roots places Kessler's double pair of poles only to
#: 2e-8 (a double root's sqrt(eps) conditioning), so the observer's speed |s| it takes from it is
#: off by up to 2e-8 and its observer gains by up to 1.7e-8 (measured); Ackermann's gains see
#: only the product of the split pair, second order.
TOL_ROOTS = dict(TOL, M=1e-7)

GRID = [(dof, g, i) for dof in (0, 1) for g in (4e-3, 5.5e-3, 7e-3, 8.5e-3, 10e-3)
        for i in (-10.0, -5.0, 0.0, 5.0, 10.0)]
VARIANTS = [(mode, dl, dob, integ) for mode in (GAP_LENGTH, ZERO_POWER) for dl in (0, 1)
            for dob in (False, True) for integ in (False, True)
            if not (mode == ZERO_POWER and not integ)]


def compare_design(lib, params, dof, g, i, Ts, tau, mode, dl, dob, integ, worst, tol):
    ref = design.design_dof(design.dof_model(params, dof, g, i), Ts, tau, mode, dl, dob, integ)
    got = cc.c_design_dof(lib, params, dof, g, i, Ts, tau, mode, dl, dob, integ)
    for field in ("K_A", "K_B", "f_off"):      # the model, from native/common
        assert got[field] == pytest.approx(getattr(ref, field), rel=1e-15, abs=1e-12)
    for field, t in tol.items():
        e = rel(got[field], getattr(ref, field))
        worst[field] = max(worst.get(field, 0.0), e)
        assert e <= t, (f"{field} differs by {e:.3g} (relative) at dof {dof}, gap {g}, current {i}, "
                        f"mode {mode}, delay {dl}, observer {dob}, integral {integ}")


def test_design_matches_design_dof_over_operating_points_and_variants(lib):
    worst = {}
    with mock.patch.object(design, "kessler_poles", exact_kessler_poles):
        for dof, g, i in GRID:
            for mode, dl, dob, integ in VARIANTS:
                compare_design(lib, P, dof, g, i, 1e-3, 0.05, mode, dl, dob, integ, worst, TOL)
    print("worst relative differences:", {k: f"{v:.2g}" for k, v in worst.items()})


def test_design_matches_other_sample_periods_time_constants_and_plants(lib):
    worst = {}
    plants = (P, P.with_(R=0.66, m=7.7, L=0.007), P.with_(J_beta=0.025, d=0.08, E_PM=1300.0))
    with mock.patch.object(design, "kessler_poles", exact_kessler_poles):
        for params in plants:
            for Ts, tau in ((0.5e-3, 0.05), (2e-3, 0.05), (1e-3, 0.03), (1e-3, 0.1)):
                for dof in (0, 2):
                    for mode, dl, dob, integ in VARIANTS[::2]:
                        compare_design(lib, params, dof, 6e-3, 1.0, Ts, tau, mode, dl, dob, integ,
                                       worst, TOL)


def test_design_matches_design_dof_with_its_numerical_roots(lib):
    """Without the closed-form patch: design_dof exactly as the controller calls it."""
    worst = {}
    for dof, g, i in GRID[::3]:
        for mode, dl, dob, integ in VARIANTS:
            compare_design(lib, P, dof, g, i, 1e-3, 0.05, mode, dl, dob, integ, worst, TOL_ROOTS)


@pytest.mark.parametrize("dob", [True, False])
def test_the_c_design_places_the_observer_at_other_speeds_as_the_python(lib, dob):
    """Observer speeds other than the defaults: the C design is the Python's (the tolerance of
    the other design comparisons) and its observer poles are where maglev.design puts them,
    exp(-|s_K| speed Ts) for the Kessler poles s_K."""
    speeds = (0.3, 2.35, 2.51, 4.01, 5.55)
    Ts, tau = 1e-3, 0.052
    for mode in (GAP_LENGTH, ZERO_POWER):
        model = design.dof_model(P, 0, 5.5e-3, 0.5)
        py = design.design_dof(model, Ts, tau, mode, 0, dob, True, speeds)
        c = cc.c_design_dof(lib, P, 0, 5.5e-3, 0.5, Ts, tau, mode, 0, dob, True,
                            observer_speeds=speeds)
        assert rel(c["M"], np.array(py.M)) < 1e-7 and rel(c["Phi"], np.array(py.Phi)) < 1e-12
        Phi, M = c["Phi"], c["M"]
        C = np.eye(Phi.shape[0])[[0, 2]]
        got = np.sort(np.linalg.eigvals(Phi - M @ C @ Phi).real)
        wc = abs(design.kessler_poles(4, tau)[0])
        want = np.sort(np.exp(-wc * np.array(speeds[:Phi.shape[0]]) * Ts))
        # poles 0.008 apart: the eigenvalues of the placed matrix are that sensitive to its
        # rounding (3.5e-9 measured)
        assert np.abs(got - want).max() < 1e-7


def test_zero_power_without_integral_is_refused_as_in_python(lib):
    with pytest.raises(ValueError, match="zero-power control needs the integral of the current"):
        design.design_dof(design.dof_model(P, 0), 1e-3, 0.05, ZERO_POWER, integral=False)
    with pytest.raises(cc.NativeError, match="zero-power control needs the integral of the current"):
        cc.c_design_dof(lib, P, 0, P.z0, 0.0, 1e-3, 0.05, ZERO_POWER, integral=False)


# -- the closed loop, sample by sample ------------------------------------------------------------
def timing_settings(**kw):
    from maglev.delay import TimingSettings
    return TimingSettings(**kw)


def sensor_settings(**kw):
    from maglev.sensors import SensorSettings
    return SensorSettings(**kw)


def coil_settings(**kw):
    from maglev.coil import CoilSettings
    return CoilSettings(**kw)


def stuck(k, value=None, t0=0.2):
    """Gap sensor k sticks at value (default z0: its reading when it sticks) from t0 on."""
    def f(t, g):
        if t >= t0:
            g[k - 1] = P.z0 if value is None else value
        return g
    return f


def step_at(t1, a, b):
    return lambda t: a if t < t1 else b


def gap_noise(rms, seed):
    """White noise of ``rms`` [m] on every gap sensor (a measurement hook in the fault slot):
    each sample's noise drawn from a generator seeded with (seed, t in ns), so that the run under
    the Python law and the one under the C law measure the same noisy gaps."""
    def f(t, gaps):
        rng = np.random.default_rng((seed, int(round(t * 1e9))))
        return [g + rms * x for g, x in zip(gaps, rng.standard_normal(4))]
    return f


#: The master order of a scenario: 0 Gauss-Seidel, 1 Jacobi, REVERSE reverse Gauss-Seidel (the
#: plant steps first, the controller samples at the end of the step: ``maglev.closed_loop``).
REVERSE = "reverse"
#: name: (seconds, controller kwargs, plant kwargs, disturbance kwargs, mode(t), z_ref(t),
#:        gap fault, communication step (or the steps one by one), order: 0, 1 or REVERSE)
SCENARIOS = {
    "gap step 5 -> 7 mm (fig. 19a)": (2.0, {}, {"z_start": 5e-3}, {}, GAP_LENGTH,
                                      step_at(1.0, 5e-3, 7e-3), None, H, 0),
    "zero-power, 20 N step (fig. 7)": (2.5, {}, {}, {"F_step": 20.0, "t_step": 1.0}, ZERO_POWER,
                                       P.z0, None, H, 0),
    "semi-zero-power, 1 kg payload (fig. 20)": (4.0, {}, {}, {"load_mass": 1.0, "t_load": 1.0},
                                                SEMI_ZERO_POWER, P.z0, None, H, 0),
    "Luenberger observer (fig. 9a)": (3.0, {"disturbance_observer": False}, {},
                                      {"load_mass": 20.0 / G, "t_load": 1.5}, GAP_LENGTH,
                                      step_at(0.5, P.z0, 6e-3), None, H, 0),
    "no-integral law (fig. 6a)": (2.5, {"integral": False}, {},
                                  {"load_mass": 1.0, "t_load": 1.5}, GAP_LENGTH,
                                  step_at(0.5, P.z0, 6e-3), None, H, 0),
    "stuck gap sensor 2": (1.5, {}, {}, {"load_mass": 1.0, "t_load": 0.3}, SEMI_ZERO_POWER,
                           P.z0, stuck(2), H, 0),
    "gap sensor 3 out of range (0 mm)": (1.5, {}, {}, {"load_mass": 1.0, "t_load": 0.3},
                                         SEMI_ZERO_POWER, P.z0, stuck(3, 0.0), H, 0),
    "gap command to the range end 4 mm": (3.0, {}, {}, {}, GAP_LENGTH, 4e-3, None, H, 0),
    "gap command to the range end 10 mm": (3.0, {}, {}, {}, GAP_LENGTH, 10e-3, None, H, 0),
    "amplifier saturation, e_max 1.9 V": (2.0, {"e_max": 1.9}, {"z_start": 5e-3}, {}, GAP_LENGTH,
                                          step_at(1.0, 5e-3, 7e-3), None, H, 0),
    "mode switches 0 -> 2 -> 1, 20 N": (3.0, {}, {}, {"F_step": 20.0, "t_step": 0.3},
                                        lambda t: 0 if t < 0.8 else (2 if t < 2.0 else 1),
                                        P.z0, None, H, 0),
    "Jacobi master, delay_steps 1": (2.0, {"delay_steps": 1}, {}, {"F_step": 20.0, "t_step": 0.5},
                                     SEMI_ZERO_POWER, P.z0, None, H, 1),
    "Jacobi master, delay_steps auto (switches to 1)": (2.0, {}, {}, {"F_step": 20.0, "t_step": 0.5},
                                                        ZERO_POWER, P.z0, None, H, 1),
    "Jacobi master, auto, h = 3 ms, gap step": (1.5, {}, {"z_start": 5e-3}, {}, GAP_LENGTH,
                                                step_at(0.5, 5e-3, 7e-3), None, 3e-3, 1),
    "h = 2 ms, gap step": (1.5, {}, {"z_start": 5e-3}, {}, GAP_LENGTH, step_at(0.5, 5e-3, 7e-3),
                           None, 2e-3, 0),
    "h = 5 ms, zero-power, 20 N": (2.0, {}, {}, {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0,
                                   None, 5e-3, 0),
    "mixed 1, 2, 3 ms steps, semi-zero-power, 1 kg": (2.4, {}, {}, {"load_mass": 1.0, "t_load": 0.5},
                                                      SEMI_ZERO_POWER, P.z0, None,
                                                      [1e-3, 2e-3, 3e-3] * 400, 0),
    "mixed steps under Jacobi, auto, stuck sensor": (2.4, {}, {}, {"F_step": 20.0, "t_step": 0.5},
                                                     SEMI_ZERO_POWER, P.z0, stuck(2, t0=1.0),
                                                     [1e-3, 2e-3, 3e-3] * 400, 1),
    "reverse Gauss-Seidel, mixed 1, 2, 3 ms steps, gap step": (
        1.5, {}, {"z_start": 5e-3}, {}, GAP_LENGTH, step_at(0.5, 5e-3, 7e-3), None,
        [1e-3, 2e-3, 3e-3] * 250, REVERSE),
    "reverse Gauss-Seidel, mixed 1, 2, 3 ms steps, zero-power, 20 N": (
        2.4, {}, {}, {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0, None,
        [1e-3, 2e-3, 3e-3] * 400, REVERSE),
    "reverse Gauss-Seidel, mixed steps, semi-zero-power, 1 kg, stuck sensor": (
        2.4, {}, {}, {"load_mass": 1.0, "t_load": 0.5}, SEMI_ZERO_POWER, P.z0, stuck(2, t0=1.0),
        [1e-3, 2e-3, 3e-3] * 400, REVERSE),
    "reverse Gauss-Seidel, constant 1 ms, zero-power, 20 N": (
        1.5, {}, {}, {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0, None, H, REVERSE),
    "adapt_coil 0, plant L x1.2 R x1.3, zero-power": (
        1.5, {"adapt_coil": 0}, {"params": P.with_(L=P.L * 1.2, R=P.R * 1.3)},
        {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0, None, H, 0),
}

#: The coil identification (adapt_coil = 1) on plants the nominal design does not hold
#: (``maglev.coil``): each must adopt a coil, on the same sample in both laws.
COIL_L06_R07 = P.with_(L=P.L * 0.6, R=P.R * 0.7)
COIL_L15_R13 = P.with_(L=P.L * 1.5, R=P.R * 1.3)
ADAPT = {
    "adapt_coil, L x0.6 R x0.7, zero-power, 20 N": (
        1.5, {"adapt_coil": True}, {"params": COIL_L06_R07}, {"F_step": 20.0, "t_step": 0.5},
        ZERO_POWER, P.z0, None, H, 0),
    "adapt_coil, L x0.6 R x0.7, gap-length, 20 N": (
        1.5, {"adapt_coil": True}, {"params": COIL_L06_R07}, {"F_step": 20.0, "t_step": 0.5},
        GAP_LENGTH, P.z0, None, H, 0),
    "adapt_coil, L x1.5 R x1.3, zero-power, 20 N": (
        1.5, {"adapt_coil": True}, {"params": COIL_L15_R13}, {"F_step": 20.0, "t_step": 0.5},
        ZERO_POWER, P.z0, None, H, 0),
    "adapt_coil, L x1.5 R x1.3, gap-length, 20 N": (
        1.5, {"adapt_coil": True}, {"params": COIL_L15_R13}, {"F_step": 20.0, "t_step": 0.5},
        GAP_LENGTH, P.z0, None, H, 0),
    "adapt_coil, Jacobi, auto, L x1.5 R x1.3, zero-power, 20 N": (
        1.5, {"adapt_coil": True}, {"params": COIL_L15_R13}, {"F_step": 20.0, "t_step": 0.5},
        ZERO_POWER, P.z0, None, H, 1),
    "adapt_coil, 30 % leakage, L x1.5 R x1.3, zero-power, 20 N": (
        1.5, {"adapt_coil": True}, {"params": COIL_L15_R13, "leakage": 0.3},
        {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0, None, H, 0),
    "adapt_coil, reverse Gauss-Seidel, mixed 1, 2, 3 ms steps, L x0.7, zero-power, 20 N": (
        2.4, {"adapt_coil": True}, {"params": P.with_(L=P.L * 0.7)},
        {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0, None, [1e-3, 2e-3, 3e-3] * 400,
        REVERSE),
}
SCENARIOS.update(ADAPT)
#: The coil identification on Table 1's plant under 10 and 30 um rms gap noise (``maglev.coil``:
#: the regressions of differences of means and the evidence rule are made for it): no coil
#: adopted, in either law.
NOISE = {
    "adapt_coil, Table 1's plant, 10 um rms gap noise, zero-power, 20 N": (
        2.0, {"adapt_coil": True}, {}, {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0,
        gap_noise(10e-6, 5), H, 0),
    "adapt_coil, Table 1's plant, 30 um rms gap noise, semi-zero-power, 20 N": (
        2.0, {"adapt_coil": True}, {}, {"F_step": 20.0, "t_step": 0.5}, SEMI_ZERO_POWER, P.z0,
        gap_noise(30e-6, 5), H, 0),
}
SCENARIOS.update(NOISE)
#: The coil adaptation on a plant with 60 % of each coil's L in a leakage path (issue 16): in the
#: 20 N step's swing the gaps leave the sensors' range and the timing estimator switches the delay
#: twice (the coil's regressions restart, what they have seen kept); what follows is decided by the
#: rules for the data after the start (``CoilEstimator.restarted``, ``CoilSettings.samples``): equal in both laws.
LEAKY = {
    "adapt_coil, 60 % leakage, L x0.8, zero-power, 20 N (delay switched in the swing)": (
        1.5, {"adapt_coil": True}, {"params": P.with_(L=P.L * 0.8), "leakage": 0.6},
        {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0, None, H, 0),
    "adapt_coil, 60 % leakage, Table 1's coil, zero-power, 20 N": (
        1.0, {"adapt_coil": True}, {"leakage": 0.6}, {"F_step": 20.0, "t_step": 0.5},
        ZERO_POWER, P.z0, None, H, 0),
}
SCENARIOS.update(LEAKY)
#: Under 30 um rms gap noise on a coil far off (L x1.5 R x0.7): the four coils' slow estimates
#: scatter by more than ``agreement`` and are heard within ``noisy_agreement``, equal in both laws.
SCENARIOS.update({
    "adapt_coil, L x1.5 R x0.7, 30 um rms gap noise, zero-power": (
        0.6, {"adapt_coil": True}, {"params": P.with_(L=P.L * 1.5, R=P.R * 0.7)}, {},
        ZERO_POWER, P.z0, gap_noise(30e-6, 0), H, 0),
})


#: The twins away from the default tunables and settings (``ControllerConfig``'s fields, the
#: C's MglControllerParams): the same tolerances, sample by sample.
RETUNED_SPEEDS = (0.3, 2.35, 2.51, 4.01, 5.55)     # studies/linear_envelope.py's re-tuning
TUNED = {
    "re-tuned observer speeds, tau 0.052 s, gap step, 20 N": (
        2.0, {"observer_speeds": RETUNED_SPEEDS, "tau": 0.052}, {"z_start": 5e-3},
        {"F_step": 20.0, "t_step": 1.4}, GAP_LENGTH, step_at(0.5, 5e-3, 7e-3), None, H, 0),
    "fast observer speeds 8 .. 12, Luenberger, 1 kg": (
        2.0, {"observer_speeds": (8.0, 9.0, 10.0, 11.0, 12.0), "disturbance_observer": False},
        {}, {"load_mass": 1.0, "t_load": 0.5}, GAP_LENGTH, step_at(1.0, P.z0, 6e-3), None, H, 0),
    "other schedule grid, hysteresis, schedule_tau, current_limit_tau, semi-zero-power, 1 kg": (
        3.0, {"cell_gap": 0.4e-3, "cell_current": 0.3, "hysteresis": 0.6, "schedule_tau": 5e-3,
              "current_limit_tau": 4e-3, "schedule_gaps": (4e-3, 9e-3)},
        {}, {"load_mass": 1.0, "t_load": 0.5}, SEMI_ZERO_POWER, P.z0, None, H, 0),
    "timing margin 0.4, persistence 8, Jacobi, auto, 20 N": (
        2.0, {"timing": timing_settings(margin=0.4, persistence=8)}, {},
        {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER, P.z0, None, H, 1),
    "sensor settings: parity and jump 0.3 mm, stuck after 20 ms, stuck sensor 2": (
        1.5, {"sensors": sensor_settings(parity_tol=0.3e-3, jump_tol=0.3e-3, frozen_time=0.02)},
        {}, {"load_mass": 1.0, "t_load": 0.3}, SEMI_ZERO_POWER, P.z0, stuck(2), H, 0),
}
SCENARIOS.update(TUNED)
TUNED.update({
    # the slow regression's evidence, the dead band and the fit the fast one must miss before
    # the slow one is heard decide: a second adoption (on the leakage's swing) where the
    # defaults adopt once
    "coil evidence 2, tolerance 0.06, fit 1e-3, 30 % leakage, L x1.5 R x1.3, zero-power, 20 N": (
        1.5, {"coil": coil_settings(evidence=(0.0, 2.0), tolerance=(0.06, 0.06), fit=1e-3)},
        {"params": COIL_L15_R13, "leakage": 0.3}, {"F_step": 20.0, "t_step": 0.5}, ZERO_POWER,
        P.z0, None, H, 0),
    # a dead band wider than the coil's difference: nothing adopted where the defaults adopt
    "coil tolerance 0.4, L x1.2 R x1.3, zero-power, 20 N": (
        1.5, {"coil": coil_settings(tolerance=(0.4, 0.4))},
        {"params": P.with_(L=P.L * 1.2, R=P.R * 1.3)}, {"F_step": 20.0, "t_step": 0.5},
        ZERO_POWER, P.z0, None, H, 0),
})
SCENARIOS.update(TUNED)


# -- the discrete decisions, sample by sample ------------------------------------------------------
def _tri(v) -> int:
    """A favour as the C has it: -1 none, 0, 1 (True late, False early)."""
    return -1 if v is None else int(v)


def decision_record(ctrl) -> tuple:
    """The controller's discrete decisions after a sample and the statistics they are taken on:
    (decisions, statistics), each a dict, read from either law."""
    if isinstance(ctrl, MaglevController):
        st, t, sen = ctrl.state, ctrl.timing, ctrl.sensors
        cell, sched = st.cell, st.sched
        dec = {"delay": st.delay, "late": int(st.late), "favour": _tri(t.favour),
               "late_favour": _tri(t.late_favour), "count": t.count, "late_count": t.late_count,
               "sensor fault": sen.fault, "cell": tuple(cell)}
        stat = {"lead": t.lead, "info": t.info, "late_lead": t.late_lead, "late_info": t.late_info,
                "residual": sen.residual, "sched": tuple(sched)}
    else:
        t = ctrl.timing
        delay, late, code = ctrl.schedule     # code: 1000 gap index + current index
        g = round(code / 1000)
        dec = {"delay": delay, "late": late, "favour": t.favour, "late_favour": t.late_favour,
               "count": t.count, "late_count": t.late_count, "sensor fault": ctrl.sensor_fault,
               "cell": (g, code - 1000 * g)}
        stat = {"lead": t.lead, "info": t.info, "late_lead": t.late_lead, "late_info": t.late_info,
                "residual": ctrl.gap_residual, "sched": ctrl.sched}
    return dec, stat


def _threshold_report(name, stat_py, stat_c) -> str:
    """How far the statistic of decision ``name`` stood from its threshold(s) in each law."""
    import maglev.controller as ctl
    from maglev import delay, sensors
    if name in ("favour", "count", "delay", "late_favour", "late_count", "late"):
        pre = "late_" if name.startswith("late") else ""
        s = delay.TimingSettings()
        t = s.margin + s.dead_band
        lp, lc = stat_py[pre + "lead"], stat_c[pre + "lead"]
        ip, ic = stat_py[pre + "info"], stat_c[pre + "info"]
        out = (f"{pre}lead (b - a) / max(a, b): Python {lp!r}, C {lc!r}, thresholds +/-{t!r} "
               f"(distance {abs(lp) - t:.3g} / {abs(lc) - t:.3g})")
        if s.identified > 0.0:
            out += (f"; {pre}identification: Python {ip!r}, C {ic!r}, threshold "
                    f"{s.identified!r} (distance {ip - s.identified:.3g} / "
                    f"{ic - s.identified:.3g})")
        return out
    if name == "sensor fault":
        rp, rc = stat_py["residual"], stat_c["residual"]
        t = sensors.PARITY_TOL
        return (f"parity residual: Python {rp!r}, C {rc!r}, thresholds {t!r} and {0.5 * t!r} "
                f"(distance {abs(rp) - t:.3g} / {abs(rc) - t:.3g} m)")
    if name == "cell":
        out = []
        for who, (g, i) in (("Python", stat_py["sched"]), ("C", stat_c["sched"])):
            out.append(f"{who} schedule point ({g!r} m, {i!r} A)")
        return ("; ".join(out) + f"; a cell is left {ctl.HYSTERESIS} cell widths from its centre "
                f"({ctl.HYSTERESIS * ctl.CELL_GAP!r} m, {ctl.HYSTERESIS * ctl.CELL_CURRENT!r} A)")
    return ""


def first_decision_difference(trace_py, trace_c) -> str | None:
    """None when both laws took every decision on the same samples; else which decision parted
    first, on which sample, and how far its statistic stood from its threshold in each law."""
    for k, ((dp, sp), (dc, sc)) in enumerate(zip(trace_py, trace_c)):
        for name in dp:
            if dp[name] != dc[name]:
                return (f"decision '{name}' differs first at sample {k}: Python {dp[name]!r}, C "
                        f"{dc[name]!r}; {_threshold_report(name, sp, sc)}")
    return None


def run(ctrl, seconds, plant_kw, dist_kw, mode, z_ref, fault, h, delay, wait=0, trace=None):
    """The plain-Python plant under ``ctrl``: per step the plant's gaps and currents, the
    controller's voltages, Fd_hat, z_star, sensor fault code and messages. ``wait`` steps of
    unconnected inputs (all zero) come first. ``trace``, a list, gets each step's
    ``decision_record``."""
    plant = MaglevPlant(**plant_kw)
    dist = LinearMotorDisturbance(DisturbanceParameters(**dist_kw))
    mode_at = mode if callable(mode) else (lambda t: mode)
    zref_at = z_ref if callable(z_ref) else (lambda t: z_ref)
    python = isinstance(ctrl, MaglevController)
    fault_code = (lambda: ctrl.sensors.fault) if python else (lambda: ctrl.sensor_fault)
    coil = (lambda: ctrl.state.coil) if python else (lambda: ctrl.coil)
    drain = ctrl.drain_events
    steps = [h] * int(round(seconds / h)) if isinstance(h, float) else list(h)
    for _ in range(wait):
        ctrl.step(steps[0], (0.0,) * 4, (0.0,) * 4, P.z0, mode_at(0.0))
    n = len(steps)
    rows, events, contact = np.empty((n, 17)), [], 0
    e_prev = (0.0,) * 4
    t = 0.0
    for k, hk in enumerate(steps):
        gaps = list(plant.gaps)
        if fault:
            gaps = fault(t, gaps)
        if delay == REVERSE:
            # the plant first, with the voltages of the last sample; the controller samples at t + hk
            plant.step(hk, PlantInputs(e_prev, dist.at(t + hk)))
            t += hk
            gaps = list(plant.gaps)
            if fault:
                gaps = fault(t, gaps)
            e = ctrl.step(hk, gaps, plant.currents, zref_at(t), mode_at(t))
            e_prev = e
        else:
            e = ctrl.step(hk, gaps, plant.currents, zref_at(t), mode_at(t))
            d = dist.at(t + hk)
            plant.step(hk, PlantInputs(e_prev if delay else e, d))
            e_prev = e
            t += hk
        rows[k] = (*plant.gaps, *plant.currents, *e, ctrl.Fd_hat, ctrl.z_star, fault_code(),
                   *coil())
        events.extend((k, m) for m in drain())
        contact = max(contact, plant.contact)
        if trace is not None:
            trace.append(decision_record(ctrl))
    return rows, events, contact


def compare_runs(lib, name):
    seconds, ckw, pkw, dkw, mode, z_ref, fault, h, delay = SCENARIOS[name]
    trace_ref, trace_got = [], []
    ref, ev_ref, contact = run(python_controller(**ckw), seconds, pkw, dkw, mode, z_ref, fault,
                                 h, delay, trace=trace_ref)
    got, ev_got, _ = run(cc.CController(lib, P, **ckw), seconds, pkw, dkw, mode, z_ref,
                                 fault, h, delay, trace=trace_got)
    diff = np.abs(got - ref)
    return {"gap": diff[:, 0:4].max(), "current": diff[:, 4:8].max(), "voltage": diff[:, 8:12].max(),
            "Fd_hat": diff[:, 12].max(), "z_star": diff[:, 13].max(),
            "fault codes equal": bool((got[:, 14] == ref[:, 14]).all()),
            "events equal": ev_got == ev_ref, "events": ev_ref, "ref": ref, "got": got,
            "coil equal": bool((got[:, 15:17] == ref[:, 15:17]).all()),
            "contact": contact,
            "decisions": first_decision_difference(trace_ref, trace_got)}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_closed_loop_sample_by_sample(lib, name):
    r = compare_runs(lib, name)
    assert r["decisions"] is None, r["decisions"]
    assert r["gap"] <= 10e-9, f"gaps differ by {r['gap']:.3g} m"
    assert r["current"] <= 10e-6, f"currents differ by {r['current']:.3g} A"
    assert r["voltage"] <= 1e-3, f"voltages differ by {r['voltage']:.3g} V"
    assert r["Fd_hat"] <= 1e-6 * 20.0 and r["z_star"] <= 10e-9
    assert r["fault codes equal"] and r["events equal"]
    assert r["coil equal"], "the adopted coil factors differ"
    ref = r["ref"]
    if "sensor" in name:   # the fault was seen, and the scenario levitated
        assert ref[-1, 14] in (2, 3) and r["events"]
    assert np.isfinite(ref).all()
    assert r["contact"] == 0, "the scenario should levitate throughout"
    if "saturation" in name:   # the limit binds (it needs 1.92 V)
        assert (np.abs(np.abs(ref[:, 8]) - 1.9) < 1e-12).sum() >= 5


#: ControllerConfig's fields the TUNED scenarios set away from their defaults.
TUNED_FIELDS = ("observer_speeds", "cell_gap", "cell_current", "hysteresis", "schedule_gaps",
                "schedule_tau", "current_limit_tau", "timing", "sensors", "coil")


@pytest.mark.parametrize("name", list(TUNED))
def test_each_tuned_scenario_runs_otherwise_than_at_the_default_tuning(name):
    """The twins' agreement in the TUNED scenarios is away from the defaults: the Python run at
    the scenario's tunables and settings differs from the run at the defaults."""
    seconds, ckw, pkw, dkw, mode, z_ref, fault, h, delay = SCENARIOS[name]
    assert set(ckw) & set(TUNED_FIELDS)
    default = {k: v for k, v in ckw.items() if k not in TUNED_FIELDS}
    tuned, ev_tuned, _ = run(python_controller(**ckw), seconds, pkw, dkw, mode, z_ref, fault, h,
                             delay)
    plain, ev_plain, _ = run(python_controller(**default), seconds, pkw, dkw, mode, z_ref, fault,
                             h, delay)
    assert np.abs(tuned - plain).max() > 0.0 or ev_tuned != ev_plain


@pytest.mark.parametrize("name", list(ADAPT))
def test_the_coil_is_adopted_on_the_same_sample_with_the_same_factors_and_message(lib, name):
    """adapt_coil = 1 on a plant of another L and R: both laws adopt a coil once, on the same
    sample, with bit-equal factors within 10 % of the plant's and the same message; the
    closed-loop tolerances of the other scenarios hold throughout (before and after)."""
    r = compare_runs(lib, name)
    plant = SCENARIOS[name][2]["params"]
    truth = (plant.L / P.L, plant.R / P.R)
    ref, got = r["ref"], r["got"]
    changes = np.nonzero(np.any(np.diff(ref[:, 15:17], axis=0) != 0.0, axis=1))[0] + 1
    assert changes.size == 1, f"adoptions at samples {changes.tolist()}"
    k = int(changes[0])
    assert np.array_equal(got[:, 15:17], ref[:, 15:17])
    assert tuple(ref[0, 15:17]) == (1.0, 1.0)
    factors = tuple(ref[k, 15:17])
    for f, t in zip(factors, truth):
        assert abs(math.log(f / t)) < math.log(1.1), (factors, truth)
    coil_events = [(j, m) for j, m in r["events"] if m.startswith("coil:")]
    assert len(coil_events) == 1 and coil_events[0][0] == k
    assert coil_events[0][1].endswith(f"made for {factors[0]:.4g} and {factors[1]:.4g} of them")
    assert r["events equal"]
    assert r["gap"] <= 10e-9 and r["current"] <= 10e-6 and r["voltage"] <= 1e-3
    assert r["contact"] == 0


@pytest.mark.parametrize("name", list(NOISE))
def test_under_gap_noise_the_coils_adopted_are_the_same_and_near_table_1s(lib, name):
    """adapt_coil = 1 on Table 1's plant under 10 and 30 um rms gap noise: both laws take the
    same decisions on the same samples (bit-equal factors, the same messages): none, the data
    not supporting another coil (``maglev.coil.CoilEstimator.decision``)."""
    r = compare_runs(lib, name)
    ref, got = r["ref"], r["got"]
    assert np.array_equal(got[:, 15:17], ref[:, 15:17])
    assert r["events equal"]
    assert (ref[:, 15:17] == 1.0).all() and not [m for _, m in r["events"] if m.startswith("coil:")]
    assert r["gap"] <= 10e-9 and r["current"] <= 10e-6 and r["voltage"] <= 1e-3
    assert r["contact"] == 0


def test_without_adapt_coil_no_coil_is_adopted(lib):
    """adapt_coil = 0 on a plant of another L and R: (1, 1) throughout in both."""
    r = compare_runs(lib, "adapt_coil 0, plant L x1.2 R x1.3, zero-power")
    assert (r["ref"][:, 15:17] == 1.0).all() and (r["got"][:, 15:17] == 1.0).all()
    assert not [m for _, m in r["events"] if m.startswith("coil:")]


@pytest.mark.parametrize("delay", [0, 1])
def test_an_explicit_delay_the_host_contradicts_is_reported_alike(lib, delay):
    """delay_steps = 1 under Gauss-Seidel (or 0 under Jacobi at h = 2 ms): both laws report the
    contradiction on the same sample with the same message, before the magnet is lost."""
    jacobi = delay == 0
    h = 2e-3 if jacobi else H
    args = (0.3, {}, {}, GAP_LENGTH, P.z0, None, h, int(jacobi))
    ref, ev_ref, _ = run(python_controller(delay_steps=delay), *args)
    got, ev_got, _ = run(cc.CController(lib, P, delay_steps=delay), *args)
    timing = [(k, m) for k, m in ev_ref if m.startswith("timing:")]
    assert len(timing) == 1 and f"delay_steps = {delay};" in timing[0][1]
    assert ev_got == ev_ref
    k = timing[0][0]
    assert np.abs(got[:k + 1] - ref[:k + 1]).max() < 1e-6
    lost = np.nonzero(np.minimum.reduce(ref[:, 0:4], axis=1) < 1e-3)[0]   # a gap below 1 mm
    assert lost.size and k < lost[0], "reported before the magnet was lost"


def test_a_closing_step_is_a_hold_in_both(lib):
    """A step of 1e-13 s (hosts that add up time end on one): no sample, nothing changes."""
    py, c = MaglevController(P), cc.CController(lib, P)
    for ctrl in (py, c):
        ctrl.step(H, (P.z0,) * 4, (0.0,) * 4, P.z0, 0)
    before_c, before_py = c.get_state(), py.get_state()
    assert c.step(1e-13, (6e-3,) * 4, (1.0,) * 4, P.z0, 0) == py.step(1e-13, (6e-3,) * 4,
                                                                      (1.0,) * 4, P.z0, 0)
    assert c.get_state() == before_c
    assert py.state == before_py[0]


def test_the_wait_for_a_first_measurement_is_the_same(lib):
    """Unconnected inputs (all zero) for 5 steps: both wait with zero voltage, then levitate alike."""
    args = (1.0, {}, {"F_step": 20.0, "t_step": 0.5}, SEMI_ZERO_POWER, P.z0, None, H, 0)
    py = MaglevController(P)
    c = cc.CController(lib, P)
    before = c.get_state()
    c.step(H, (0.0,) * 4, (0.0,) * 4, P.z0, SEMI_ZERO_POWER)
    assert c.get_state() == before and c.voltages == (0.0,) * 4
    ref, _, _ = run(py, *args, wait=5)
    got, _, _ = run(c, *args, wait=5)
    assert np.abs(got[:, :4] - ref[:, :4]).max() < 10e-9
    assert np.abs(got[:, 8:12] - ref[:, 8:12]).max() < 1e-3


# -- the state is plain data -----------------------------------------------------------------------
def test_a_copy_of_the_state_continues_identically_to_the_bit(lib):
    """memcpy of the struct mid-run (after a cell change and a mode change are behind and ahead)."""
    plant = MaglevPlant(z_start=5e-3)
    a = cc.CController(lib, P)
    zref = step_at(0.3, 5e-3, 7e-3)

    def loop(ctrl, plant, k0, k1):
        out = []
        for k in range(k0, k1):
            t = k * H
            e = ctrl.step(H, plant.gaps, plant.currents, zref(t), 0 if t < 0.6 else 2)
            plant.step(H, PlantInputs(e))
            o = ctrl.outputs()
            out.append((*o.e, o.Fd_hat, o.z_star, o.z_hat, o.dz_hat, o.T_alpha_hat, o.T_beta_hat,
                        o.gap_residual, o.sensor_fault))
        return out

    loop(a, plant, 0, 450)
    snapshot, plant_state = a.get_state(), plant.get_state()
    b = cc.CController(lib, P, tau=0.08)          # another instance, other parameters: all replaced
    b.set_state(snapshot)
    plant_b = MaglevPlant(z_start=5e-3)
    plant_b.set_state(plant_state)
    out_a = loop(a, plant, 450, 900)
    out_b = loop(b, plant_b, 450, 900)
    assert out_a == out_b                          # == on floats: identical bits (no NaN here)
    assert a.get_state() == b.get_state()
    # and a rollback: the snapshot put back into a replays the same samples again
    a.set_state(snapshot)
    plant.set_state(plant_state)
    assert loop(a, plant, 450, 900) == out_b


# -- refusals -------------------------------------------------------------------------------------
BAD = [dict(Ts=0.0), dict(Ts=0.02), dict(Ts=float("nan")), dict(tau=0.005), dict(tau=20.0),
       dict(fc=-0.1), dict(fc=600.0), dict(e_max=0.0), dict(e_max=float("inf")),
       dict(delay_steps=2), dict(i_min=-20.0), dict(i_min=0.5), dict(i_max=0.0),
       dict(i_max=5e3), dict(z_min=-1e-3), dict(z_max=3e-3), dict(z_max=0.013),
       dict(params=P.with_(m=0.0)), dict(params=P.with_(R=float("nan"))),
       dict(params=P.with_(L=1e6)), dict(params=P.with_(z0=0.013)),
       dict(params=P.with_(k_force=-1.0)), dict(gap_sensor_min=-1e-3, gap_sensor_max=10e-3),
       dict(gap_sensor_min=8e-3, gap_sensor_max=6e-3),
       dict(observer_speeds=(4.0, 4.5, 5.0, 5.5, 60.0)), dict(observer_speeds=(5.0,) * 5),
       dict(observer_speeds=(0.0, 4.5, 5.0, 5.5, 6.0)), dict(schedule_tau=2.0),
       dict(current_limit_tau=0.0)]


@pytest.mark.parametrize("kw", BAD, ids=lambda kw: ",".join(
    f"{k}={v}" if k != "params" else "plant" for k, v in kw.items()))
def test_bad_parameters_are_refused_with_the_python_message(lib, kw):
    with pytest.raises(ValueError) as py:
        python_controller(**dict(kw))
    kw = dict(kw)
    params = kw.pop("params", P)
    with pytest.raises(cc.NativeError) as c:
        cc.CController(lib, params, **kw)
    if "gap_sensor_min" in kw:   # the FMU's own message (GapSensorMonitor's is about lo, hi)
        lo, hi = kw["gap_sensor_min"], kw["gap_sensor_max"]
        assert str(c.value) == (f"parameters gap_sensor_min = {lo!r}, gap_sensor_max = {hi!r} are "
                                f"out of range: allowed 0 <= gap_sensor_min < gap_sensor_max")
    else:
        assert str(c.value) == str(py.value)


@pytest.mark.parametrize("name", ["observer", "integral", "adapt_coil"])
def test_flags_other_than_0_or_1_are_refused(lib, name):
    """The FMU's Integer flags (the pythonfmu slave's message)."""
    import ctypes
    p = cc._params(lib, P)
    setattr(p, name, 2)
    buf, msg = ctypes.create_string_buffer(lib.state_size), ctypes.create_string_buffer(256)
    assert lib.lib.mgl_controller_init(buf, ctypes.byref(p), msg, 256) != 0
    assert msg.value.decode() == f"parameter {name} = 2 is out of range: allowed 0 or 1"


@pytest.mark.parametrize("h", [6e-3, 0.05e-3, -1e-3, float("nan"), float("inf"), 1e-8])
def test_steps_that_are_not_served_are_refused_and_change_nothing(lib, h):
    py, c = MaglevController(P), cc.CController(lib, P)
    c.step(H, (P.z0,) * 4, (0.0,) * 4, P.z0, 0)
    before = c.get_state()
    with pytest.raises(cc.NativeError) as err:
        c.step(h, (P.z0,) * 4, (0.0,) * 4, P.z0, 0)
    assert c.get_state() == before
    with pytest.raises(ValueError) as ref:
        py.step(h, (P.z0,) * 4, (0.0,) * 4, P.z0, 0)
    assert str(err.value) == str(ref.value)
    assert str(err.value) == (f"step size {h!r} s is not served: the controller (Ts = 0.001 s) "
                              f"serves steps from 0.0001 s to 0.005 s, and takes a step shorter "
                              f"than 1e-09 s as a hold")


def test_bad_mode_and_non_finite_inputs_are_refused_and_change_nothing(lib):
    c = cc.CController(lib, P)
    c.step(H, (P.z0,) * 4, (0.0,) * 4, P.z0, 0)
    before = c.get_state()
    with pytest.raises(cc.NativeError) as err:
        c.step(H, (P.z0,) * 4, (0.0,) * 4, P.z0, 3)
    with pytest.raises(ValueError) as ref:
        MaglevController(P).sample((P.z0,) * 4, (0.0,) * 4, P.z0, 3)
    assert str(err.value) == str(ref.value)
    with pytest.raises(cc.NativeError, match="input gap3 = nan is not a finite number"):
        c.step(H, (P.z0, P.z0, float("nan"), P.z0), (0.0,) * 4, P.z0, 0)
    with pytest.raises(cc.NativeError, match="input i2 = inf is not a finite number"):
        c.step(H, (P.z0,) * 4, (0.0, float("inf"), 0.0, 0.0), P.z0, 0)
    assert c.get_state() == before
    c.step(H, (P.z0,) * 4, (0.0,) * 4, float("nan"), 0)   # a NaN command: the last one is held
    assert c.z_star == pytest.approx(P.z0, abs=1e-12)


# -- warnings and sanitizers ------------------------------------------------------------------------
@needs_cc
def test_sources_compile_warning_free_with_strict_flags(tmp_path):
    for src in cc.SOURCES:
        res = subprocess.run([cc.compiler(), *cc.CFLAGS, "-Wshadow", "-Wconversion", "-Wno-sign-conversion",
                              f"-I{ROOT / 'native' / 'common'}", f"-I{ROOT / 'native' / 'controller'}",
                              "-c", str(src), "-o", str(tmp_path / (src.stem + ".o"))],
                             capture_output=True, text=True)
        assert res.returncode == 0 and res.stderr == "", f"{src.name}:\n{res.stderr}"


_SAN_SCRIPT = r"""
import sys
sys.path.insert(0, sys.argv[1])
import controller_ctypes as cc
from maglev.plant import MaglevPlant, PlantInputs
from maglev.parameters import MagnetParameters
lib = cc.Library(sys.argv[2])
P = MagnetParameters()
for kw, mode in (({}, 2), ({"disturbance_observer": False}, 0), ({"integral": False}, 0),
                 ({"delay_steps": 1}, 1), ({"adapt_coil": True}, 1)):
    plant_p = P.with_(L=P.L * 0.6, R=P.R * 0.7) if kw.get("adapt_coil") else P
    plant, c = MaglevPlant(plant_p, z_start=5e-3), cc.CController(lib, P, **kw)
    for k in range(600):
        g = list(plant.gaps)
        if k > 300: g[1] = 5e-3
        e = c.step(1e-3 if k % 7 else 3e-3, g, plant.currents, 5e-3 if k < 200 else 7e-3, mode)
        plant.step(1e-3 if k % 7 else 3e-3, PlantInputs(e))
    c.drain_events()
    for bad in ({"Ts": 0.0}, {"tau": -1.0}):
        try:
            cc.CController(lib, P, **bad)
        except ValueError:
            pass
print("sanitized run ok")
"""


@needs_cc
def test_the_law_runs_clean_under_address_and_undefined_behaviour_sanitizers(tmp_path):
    path, warnings = cc.build(tmp_path, sanitize=True)
    assert warnings == ""
    runtime = subprocess.run([cc.compiler(), "-print-file-name=libasan.so"], capture_output=True,
                             text=True).stdout.strip()
    if not os.path.isabs(runtime):
        pytest.skip("the compiler has no AddressSanitizer runtime")
    env = dict(os.environ, LD_PRELOAD=runtime, ASAN_OPTIONS="detect_leaks=0:abort_on_error=1",
               UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
    res = subprocess.run([sys.executable, "-c", _SAN_SCRIPT, str(ROOT / "native"), str(path)],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert res.returncode == 0 and "sanitized run ok" in res.stdout, res.stderr[-3000:]
    assert "runtime error" not in res.stderr


if __name__ == "__main__":
    library = cc.Library(cc.build()[0])
    print(f"{'scenario':45s} {'gap [m]':>10s} {'current [A]':>12s} {'voltage [V]':>12s} "
          f"{'Fd_hat [N]':>11s}  events, coil")
    for scenario in SCENARIOS:
        r = compare_runs(library, scenario)
        print(f"{scenario:45s} {r['gap']:10.2g} {r['current']:12.2g} {r['voltage']:12.2g} "
              f"{r['Fd_hat']:11.2g}  {len(r['events'])} {'equal' if r['events equal'] else 'DIFFER'}"
              f", {'equal' if r['coil equal'] else 'DIFFER'} {tuple(r['ref'][-1, 15:17])}")
        for k, m in r["events"]:
            if m.startswith("coil:"):
                print(f"    sample {k}: {m}")
