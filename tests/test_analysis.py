"""The linear closed loop of maglev.analysis: static gains, stability, the semi-zero-power limits,
and that it is the loop the controller implements (fast, no FMI)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from maglev import analysis
from maglev import closed_loop as maglev_closed_loop
from maglev.analysis import closed_loop, db
from maglev.controller import MaglevController
from maglev.disturbance import DisturbanceOutputs
from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER
from maglev.magnet import force_slopes
from maglev.parameters import G, MagnetParameters

P = MagnetParameters()


def hand_slopes():
    """K_A, K_B of eqs. (5), (6) by hand at (z0, 0): the permanent magnets alone carry m g there
    (Table 1, with the force calibration), so f = m g, K_A = 2 f / (z0 + l_PM), K_B = 2 f N / E_PM."""
    f = P.m * G
    return 2.0 * f / (P.z0 + P.l_PM), 2.0 * f * P.N / P.E_PM


def test_hand_slopes_are_force_slopes():
    KA, KB = hand_slopes()
    ka, kb = force_slopes(P, P.z0, 0.0)
    assert ka == pytest.approx(KA, rel=1e-12)
    assert kb == pytest.approx(KB, rel=1e-12)


@pytest.mark.parametrize("fc", [0.5, 0.1])
def test_static_gains(fc):
    """Gap-length: no steady gap deviation, the current carries F_d (1/K_B). Zero-power: no steady
    current, the magnet moves by F_d / K_A toward the track. Semi-zero-power: zero-power's (eq. 25)."""
    KA, KB = hand_slopes()
    g, i = closed_loop(GAP_LENGTH, fc).dc_gain()
    assert abs(g) * KA < 1e-9
    assert i * KB == pytest.approx(1.0, rel=1e-9)
    for mode in (ZERO_POWER, SEMI_ZERO_POWER):
        g, i = closed_loop(mode, fc).dc_gain()
        assert g * KA == pytest.approx(-1.0, rel=1e-9)   # gap shrinks under a downward force
        assert abs(i) * KB < 1e-9


def test_operating_point_and_cell():
    """At rest at z0 with no current the controller designs in the cell centred at 5.5 mm, 0 A."""
    for mode in (GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER):
        cl = closed_loop(mode)
        assert cl.gap0 == pytest.approx(P.z0, abs=1e-12)
        assert cl.i0 == pytest.approx(0.0, abs=1e-9)
        assert (cl.g_op, cl.i_op) == pytest.approx((5.5e-3, 0.0))


@pytest.mark.parametrize("mode", [GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER])
@pytest.mark.parametrize("fc", [0.01, 0.1, 0.5, 2.0, 50.0])
def test_stable(mode, fc):
    """Stable by the eigenvalues, and by the loop itself: its state shrinks under repeated
    application of A (A^N -> 0, computed by matrix products, not from the eigenvalues), over the
    N samples in which the largest eigenvalue's magnitude falls to 1e-8."""
    cl = closed_loop(mode, fc)
    assert cl.is_stable()
    rho = cl.spectral_radius()
    n = math.ceil(math.log(1e-8) / math.log(rho))
    assert np.linalg.norm(np.linalg.matrix_power(cl.A, n), 2) < 1.0


def test_stable_under_jacobi_with_delay_design():
    """A Jacobi master delays the voltage one sample; the design with delay_steps = 1 holds."""
    for mode in (GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER):
        assert closed_loop(mode, 0.5, delay_steps=1, order=analysis.JACOBI).is_stable()


@pytest.mark.parametrize("fc", [0.1, 0.5])
def test_filter_adds_only_its_own_pole(fc):
    """Section 4.3 (3): the low-pass filter is designed independently of the gap loop. Its pole
    exp(-2 pi fc Ts) joins the gap-length loop's poles, which stay put up to the small mismatch
    between the controller's cell model (5.5 mm) and the plant (5.49 mm), whose K_A differ by
    the relative amount 3 (5.5 mm - z0) / (z0 + l_PM) = 0.4 %. (The coupling through that
    mismatch grows as fc approaches the gap loop's bandwidth: checked at the figures' cut-offs.)"""
    gl, szp = closed_loop(GAP_LENGTH, fc), closed_loop(SEMI_ZERO_POWER, fc)
    ev = list(szp.eigenvalues())
    z_lpf = math.exp(-2.0 * math.pi * fc * szp.Ts)
    mismatch = 3.0 * (szp.g_op - P.z0) / (P.z0 + P.l_PM)
    k = int(np.argmin(np.abs(np.array(ev) - z_lpf)))
    assert abs(ev.pop(k) - z_lpf) < mismatch * (1.0 - z_lpf)
    for e in ev:
        assert np.min(np.abs(gl.eigenvalues() - e)) < mismatch * (1.0 - abs(e))


def test_zero_cutoff_is_gap_length():
    """fc = 0: the zero-power calculator's command never moves, semi-zero-power is gap-length."""
    f = analysis.frequency_grid(0.01, 100.0, 50)
    H0 = closed_loop(SEMI_ZERO_POWER, 0.0).frequency_response(f)
    Hg = closed_loop(GAP_LENGTH, 0.5).frequency_response(f)
    assert np.max(np.abs(H0 - Hg) / np.abs(Hg)) < 1e-9


def test_large_cutoff_acts_like_zero_power_at_low_frequency():
    """fc large: well below the gap loop's bandwidth the command follows F_d_hat / K_A at once, the
    magnet moves like zero-power control's and the current stays far below gap-length control's."""
    f = np.array([0.01, 0.02, 0.05])
    Hs = closed_loop(SEMI_ZERO_POWER, 50.0).frequency_response(f)
    Hz = closed_loop(ZERO_POWER).frequency_response(f)
    Hg = closed_loop(GAP_LENGTH).frequency_response(f)
    assert np.all(np.abs(db(Hs[0]) - db(Hz[0])) < 0.5)
    assert np.all(np.abs(db(Hs[1]) - db(Hz[1])) < 3.0)
    assert np.all(db(Hs[1]) - db(Hg[1]) < -20.0)


@pytest.mark.parametrize("fc", [0.1, 0.5])
def test_semi_zero_power_between_the_limits(fc):
    """Well below fc like zero-power, well above like gap-length; in between, the gap lies between.

    Below fc the first-order filter passes F_d_hat but for a share of about f/fc, which the gap loop
    has to carry with current: |i_SZP / i_GL| ~ f/fc (a factor 2 allows for the gap loop's lag).
    Above fc it passes about fc/f of F_d_hat to the command: the gap differs from gap-length's by
    about (fc/f)/K_A, and the current is gap-length's.
    """
    KA, KB = hand_slopes()
    gl, zp, szp = (closed_loop(m, fc) for m in (GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER))
    lo = np.array([fc / 50.0, fc / 20.0])
    Hs, Hz, Hg = (c.frequency_response(lo) for c in (szp, zp, gl))
    assert np.all(np.abs(db(Hs[0]) - db(Hz[0])) < 0.5)
    ratio = np.abs(Hs[1] / Hg[1])
    assert np.all(ratio < 2.0 * lo / fc) and np.all(ratio > 0.5 * lo / fc)
    hi = np.array([20.0 * fc, 50.0 * fc])
    Hs, Hg = (c.frequency_response(hi) for c in (szp, gl))
    assert np.all(np.abs(db(Hs[1]) - db(Hg[1])) < 1.0)
    assert np.all(np.abs(Hs[0] - Hg[0]) * KA < 2.0 * fc / hi)
    f = analysis.frequency_grid(0.01, 10.0, 200)
    Hs, Hz, Hg = (c.frequency_response(f) for c in (szp, zp, gl))
    assert np.all((np.abs(Hg[0]) < np.abs(Hs[0])) & (np.abs(Hs[0]) < np.abs(Hz[0])))


def test_frequency_response_is_the_steady_state_of_the_loop():
    """C (zI - A)^-1 B + D is what the loop's own recursion settles to under a sampled sinusoid."""
    cl = closed_loop(SEMI_ZERO_POWER, 0.5)
    f, Ts = 5.0, cl.Ts
    n_per = round(1.0 / (f * Ts))
    t = np.arange(12 * n_per) * Ts
    y = cl.simulate(np.sin(2 * np.pi * f * t))
    H = cl.frequency_response([f])[:, 0]
    # after 10 periods the fast modes (|s| >= 37 rad/s) are gone; the filter's slow mode is
    # removed by differencing two whole periods apart
    tail = slice(len(t) - n_per, len(t))
    prev = slice(len(t) - 3 * n_per, len(t) - 2 * n_per)
    for row in range(2):
        d = y[row, tail] - y[row, prev]
        assert np.max(np.abs(d)) < 0.05 * np.max(np.abs(y[row, tail]))
        yy = y[row, tail] - y[row, tail].mean()
        fit = np.linalg.lstsq(np.column_stack([np.sin(2 * np.pi * f * t[tail]),
                                               np.cos(2 * np.pi * f * t[tail])]), yy, rcond=None)[0]
        assert abs(complex(*fit) - H[row]) < 0.02 * abs(H[row])


class SampledForce:
    """A disturbance that is the vertical force F[k] [N] at t = k Ts (the last one after the end)."""

    def __init__(self, F, Ts):
        self.F, self.Ts = F, Ts

    def at(self, t):
        return DisturbanceOutputs(F_z=float(self.F[min(round(t / self.Ts), len(self.F) - 1)]))


def _nonlinear_run(mode, F, fc=0.5, delay_steps=0, order=analysis.GAUSS_SEIDEL):
    """The controller and the nonlinear plant in plain Python, stepped as cosim.engine.master does
    (``maglev.closed_loop``): the centre gap [m] and mean current [A] at each sample before the last."""
    ctl = MaglevController(fc=fc, delay_steps=delay_steps)
    r = maglev_closed_loop.run(len(F) * ctl.Ts, controller=ctl, disturbance=SampledForce(F, ctl.Ts),
                               mode=mode, z_ref=P.z0, order=order)
    assert len(r) == len(F) + 1
    return r.z[:-1], (r.i1 + r.i2 + r.i3 + r.i4)[:-1] / 4.0


@pytest.mark.parametrize("mode,delay_steps,order", [
    (GAP_LENGTH, 0, analysis.GAUSS_SEIDEL), (ZERO_POWER, 0, analysis.GAUSS_SEIDEL),
    (SEMI_ZERO_POWER, 0, analysis.GAUSS_SEIDEL), (SEMI_ZERO_POWER, 1, analysis.JACOBI)])
def test_linear_loop_is_the_implemented_loop(mode, delay_steps, order):
    """The linear loop reproduces MaglevController + MaglevPlant sample by sample under a small force.

    What is left is the plant's nonlinearity: the force law's second-order terms, of relative size
    |di| N / E_PM + |dgap| / (gap + l_PM); the error must stay within a few times that.
    """
    Ts = 1e-3
    t = np.arange(1200) * Ts
    F = 0.1 * np.sin(2 * np.pi * 3.0 * t)
    g0, i0 = _nonlinear_run(mode, 0.0 * t, delay_steps=delay_steps, order=order)
    g, i = _nonlinear_run(mode, F, delay_steps=delay_steps, order=order)
    g, i = g - g0, i - i0                     # the response to F alone
    y = closed_loop(mode, 0.5, delay_steps=delay_steps, order=order).simulate(F)
    second_order = np.abs(i).max() * P.N / P.E_PM + np.abs(g).max() / (P.z0 + P.l_PM)
    assert np.abs(g - y[0]).max() < 5.0 * second_order * np.abs(g).max()
    assert np.abs(i - y[1]).max() < 5.0 * second_order * np.abs(i).max()
