"""Decisions that rounding cannot flip (issue 16, item 2; ``docs/decisions.md``).

- the timing decisions' rule (``maglev.delay.favoured``): a lead within the dead band beyond
  MARGIN is a tie and decides nothing, a lead with no carrier (max(a, b) <= 0) neither; the
  structural tie of issue 16 (the ridge's solution of a rank-one interval regression after a
  1 -> 2 ms step leads by exactly MARGIN, to rounding) decides nothing;
- the identification measure (``maglev.numerics.identification``) is 1 - R^2 of each regressor on
  the ones before it, against numpy's least squares, and about 1e-16 for rank-deficient data;
- the C twins (``mgl_favoured``, ``mgl_identification``) give the Python's results to the bit;
- the thresholds are frozen settings that refuse values out of range, and the estimators use
  the settings they are given.
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest

from maglev import delay, numerics, sensors
from maglev.parameters import MagnetParameters
from native_ctypes import library

ROOT = Path(__file__).resolve().parent.parent
S0 = delay.TimingSettings()


def _upper(A):
    n = A.shape[0]
    return tuple(float(A[i, j]) for i in range(n) for j in range(i, n))


def test_a_lead_inside_the_dead_band_or_without_a_carrier_decides_nothing():
    t = S0.margin + S0.dead_band
    assert S0.dead_band > 1e6 * 2.2e-16      # far above rounding of a lead of order 1
    assert delay.favoured(1.0, 2.0, math.nan, S0)[0] is None           # lead exactly MARGIN
    assert delay.favoured(1.0, 2.0 * (1 + 1e-12), math.nan, S0)[0] is None
    assert delay.favoured(2.0, 1.0, math.nan, S0)[0] is None           # -MARGIN
    b = 1.0 / (1.0 - t) * 1.0001                                        # just beyond the band
    assert delay.favoured(1.0, b, math.nan, S0) == (1, pytest.approx(t, rel=1e-3))
    assert delay.favoured(b, 1.0, math.nan, S0)[0] == 0
    assert delay.favoured(-1.0, -0.1, math.nan, S0)[0] is None         # no positive coefficient
    assert math.isnan(delay.favoured(-1.0, -0.1, math.nan, S0)[1])
    assert delay.favoured(0.0, 0.0, math.nan, S0)[0] is None


def test_the_first_interval_sample_after_a_doubled_step_is_a_tie():
    """The ridge's solution of one row z is z (z . y) / (|z|^2 + ridge): its p_l / p_e is
    r_l / r_e = h_late / h_early whatever the response, 2 after a 1 -> 2 ms step, a lead of
    exactly MARGIN. Over many responses and voltages the lead stays within rounding of it (to
    1e-11 measured: the elimination of a system conditioned |z|^2 / ridge), far inside the dead
    band, and never decides."""
    rng = np.random.default_rng(16)
    h_e, h_l = 1e-3, 2e-3
    hm = (h_e + h_l) / 2
    re, rl = h_e / hm, h_l / hm
    worst = 0.0
    for _ in range(200):
        e, im, x4, y = rng.normal(size=4) * (0.03, 1.0, 0.3, 0.5)
        z = np.array([re * e, rl * e, re * im, rl * im, x4])
        S, q = _upper(np.outer(z, z)), tuple(z * y)
        p_e, p_l = numerics.ridged_solver(5)(S, q, S0.ridge)[:2]
        favour, lead = delay.favoured(p_e, p_l, math.nan, S0)
        if p_e > 0:
            worst = max(worst, abs(lead - S0.margin))
            assert favour is None
    assert worst < 1e-9 < S0.dead_band


def test_the_identification_is_one_minus_r2_of_each_regressor_on_the_ones_before():
    rng = np.random.default_rng(5)
    for n in (4, 5):
        for _ in range(20):
            X = rng.normal(size=(30, n)) @ rng.normal(size=(n, n))
            S = _upper(X.T @ X)
            want = 1.0
            for k in range(n):
                xk = X[:, k]
                if k:
                    coef = np.linalg.lstsq(X[:, :k], xk, rcond=None)[0]
                    res = xk - X[:, :k] @ coef
                else:
                    res = xk
                want = min(want, float(res @ res / (xk @ xk)))
            assert numerics.identification(S, n, 0.0) == pytest.approx(want, rel=1e-8)
        # rank-deficient data (three rows for four or five coefficients) cannot tell
        X = rng.normal(size=(3, n))
        assert numerics.identification(_upper(X.T @ X), n, 0.0) < 1e-12


def test_settings_refuse_values_out_of_range_and_are_used():
    with pytest.raises(ValueError, match="timing setting margin = 1.5 is out of range"):
        delay.TimingSettings(margin=1.5)
    with pytest.raises(ValueError, match="timing setting persistence = 0 is out of range"):
        delay.TimingSettings(persistence=0)
    with pytest.raises(ValueError, match="frozen_eps must be below move_eps"):
        sensors.SensorSettings(frozen_eps=1e-9, move_eps=1e-9)
    with pytest.raises(ValueError, match="sensor setting parity_tol = nan is out of range"):
        sensors.SensorSettings(parity_tol=float("nan"))
    assert sensors.SensorSettings() == sensors.SensorSettings(
        sensors.RANGE_TOL, sensors.PARITY_TOL, sensors.JUMP_TOL, sensors.FROZEN_EPS,
        sensors.MOVE_EPS, sensors.FROZEN_TIME, sensors.RECOVER_TIME, sensors.PERSIST_TIME)
    # a residual of 0.3 mm: inconsistent under the default 0.2 mm, consistent under 0.4 mm
    g = (5e-3, 5e-3, 5.3e-3, 5e-3)
    for tol, fault_after in ((0.2e-3, sensors.SEVERAL), (0.4e-3, sensors.NONE)):
        mon = sensors.GapSensorMonitor(settings=sensors.SensorSettings(parity_tol=tol))
        for _ in range(60):
            mon.check(g)
        assert mon.fault == fault_after
    # a persistence of 1: the first informative sample that favours the other delay decides
    est = delay.DelayEstimator(MagnetParameters(), delay.TimingSettings(persistence=1))
    assert est.settings.persistence == 1


# -- the C twins, to the bit ------------------------------------------------------------------------
def _lib():
    cc, lib = library()
    lib.mgl_identification.restype = ctypes.c_double
    lib.mgl_identification.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_double]
    lib.mgl_favoured.restype = ctypes.c_int
    lib.mgl_favoured.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                 ctypes.c_void_p, ctypes.c_void_p]
    lib.mgl_timing_settings_default.argtypes = [ctypes.c_void_p]
    return cc, lib


def test_the_c_rule_and_identification_are_the_python_s_to_the_bit():
    cc, lib = _lib()
    st = cc.TimingSettings()
    lib.mgl_timing_settings_default(ctypes.byref(st))
    assert tuple(getattr(st, f) for f, _ in st._fields_) == (
        S0.excitation, S0.forgetting, S0.ridge, S0.margin, S0.dead_band, S0.identified,
        S0.persistence)
    rng = np.random.default_rng(7)
    lead = ctypes.c_double()
    for a, b in [(1.0, 2.0), (2.0, 1.0), (-1.0, -2.0), (0.0, 0.0)] + \
            [tuple(rng.normal(size=2)) for _ in range(200)]:
        got = lib.mgl_favoured(a, b, math.nan, ctypes.byref(st), ctypes.byref(lead))
        want, want_lead = delay.favoured(a, b, math.nan, S0)
        assert got == (-1 if want is None else want)
        assert (math.isnan(lead.value) and math.isnan(want_lead)) or lead.value == want_lead
    for n in (4, 5):
        for rows in (2, 3, 8, 30):
            X = rng.normal(size=(rows, n))
            S = _upper(X.T @ X)
            arr = (ctypes.c_double * len(S))(*S)
            for least in (0.0, 1e-6):
                assert lib.mgl_identification(n, arr, least) == numerics.identification(S, n, least)
