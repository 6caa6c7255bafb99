"""The coil identification and adaptation (maglev.coil, the controller's adapt_coil).

Plain models (``maglev.closed_loop``), the robustness study's scenario: a 20 N step force at
0.5 s, fc = 0.5 Hz. What the physics and issue 12 demand:

- the identified L and R are the plant's, within 5 %, under a Gauss-Seidel and a Jacobi
  master (delay auto);
- at the corners of issue 12's coil box (L 0.6 .. 1.5 x R 0.7 .. 1.3 of Table 1's) the
  controller with adapt_coil holds the magnet and brings the current back to zero in
  zero-power control, where the nominal design does not (the same case with adapt_coil off
  touches the track or oscillates: the adaptation is what meets the target);
- on Table 1's plant nothing is adopted and the run equals the non-adaptive one to the bit;
- the state with an adopted coil is copied exactly;
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.paper.experiments import Tolerances
from maglev import coil
from maglev.closed_loop import run
from maglev.controller import MaglevController
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER
from maglev.parameters import MagnetParameters
from maglev.plant import MaglevPlant
from maglev.timing import GAUSS_SEIDEL, JACOBI

P = MagnetParameters()
F = 20.0


def _run(L, R, mode, adapt=True, order=GAUSS_SEIDEL, seconds=3.0):
    c = MaglevController(P, fc=0.5, adapt_coil=adapt)
    d = LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.5))
    plant = MaglevPlant(P.with_(L=P.L * L, R=P.R * R))
    return run(seconds, plant=plant, controller=c, disturbance=d, mode=mode, order=order), c


@pytest.mark.parametrize("order", [GAUSS_SEIDEL, JACOBI])
@pytest.mark.parametrize("L, R", [(0.6, 0.7), (0.8, 1.0), (1.0, 1.3), (1.5, 1.3)])
def test_the_identified_coil_is_the_plants_within_5_percent(L, R, order):
    """Within 5 % (measured: 3.4 % at most, R of L x1.5 R x1.3 under Jacobi): the estimate the
    designs took, rounded to 2.5 % steps; a later estimate within 10 % of it changes nothing."""
    _, c = _run(L, R, ZERO_POWER, order=order, seconds=1.0)
    got = c.state.coil
    assert abs(got[0] / L - 1.0) < 0.05 and abs(got[1] / R - 1.0) < 0.05, got
    events = [e for e in c.drain_events() if e.startswith("coil:")]
    assert events
    # "coil: the measurements give L = 3.63 mH and R = 0.385 ohm (...)"
    words = events[-1].split()
    L_said, R_said = float(words[words.index("L") + 2]), float(words[words.index("R") + 2])
    # what was measured when the designs changed: within 5 % (measured: 2.5 % at most)
    assert L_said == pytest.approx(1e3 * P.L * L, rel=0.05)
    assert R_said == pytest.approx(P.R * R, rel=0.05)
    assert c.assumed_delay == (1 if order == JACOBI else 0)


@pytest.mark.slow
@pytest.mark.parametrize("L, R", [(0.6, 0.7), (0.6, 1.3), (1.5, 0.7), (1.5, 1.3)])
def test_at_the_corners_of_the_coil_box_zero_power_holds_and_the_current_returns_to_zero(L, R):
    def meets_target(r):
        end = r["time"] > 2.5
        i_z = np.abs((r["i1"] + r["i2"] + r["i3"] + r["i4"])[end] / 4).max()
        return (r["contact"].max() == 0 and i_z < Tolerances.of(P, F).i_tol
                and np.ptp(r["z"][end]) < 10e-6)     # the study's "at rest": < 10 um p-p

    r, c = _run(L, R, ZERO_POWER)
    assert meets_target(r)
    # without the adaptation the nominal design falls or oscillates here
    r0, _ = _run(L, R, ZERO_POWER, adapt=False)
    assert not meets_target(r0)


@pytest.mark.parametrize("mode", [GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER])
def test_on_table_1s_plant_nothing_is_adopted_and_the_run_is_the_non_adaptive_one(mode):
    a, ca = _run(1.0, 1.0, mode, seconds=1.5)
    b, _ = _run(1.0, 1.0, mode, adapt=False, seconds=1.5)
    assert ca.state.coil == (1.0, 1.0)
    assert np.array_equal(a["z"], b["z"]) and np.array_equal(a["e1"], b["e1"])


def test_the_state_with_an_adopted_coil_is_copied_exactly():
    c = MaglevController(P, adapt_coil=True)
    plant = MaglevPlant(P.with_(L=P.L * 0.7))
    run(0.3, plant=plant, controller=c, mode=ZERO_POWER)
    assert c.state.coil != (1.0, 1.0)
    saved, plant_x = c.get_state(), list(plant.x)
    a = run(0.2, plant=plant, controller=c, mode=ZERO_POWER)
    fresh = MaglevController(P, adapt_coil=True)
    fresh.set_state(saved)
    plant.x = plant_x
    b = run(0.2, plant=plant, controller=fresh, mode=ZERO_POWER)
    assert np.array_equal(a["e1"], b["e1"]) and fresh.state.coil == c.state.coil


def test_quantise_and_differs():
    assert coil.quantise(1.0) == 1.0
    assert abs(math.log(coil.quantise(0.6) / 0.6)) <= math.log(coil.FACTOR_STEP) / 2
    assert coil.differs(1.0, 1.11) and not coil.differs(1.0, 1.09)
    assert coil.differs(1.0, 1.3, 0.25) and not coil.differs(1.0, 1.2, 0.25)


@pytest.mark.parametrize("mode", [GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER])
def test_gap_sensor_noise_of_10_um_rms_adopts_no_coil_far_from_table_1s(mode):
    """Under 10 um rms white noise on every gap sensor (the fault tests' noise) on Table 1's plant
    the flux balance's gap term is noisy: the fast regression is biased by up to 14 % in L
    (measured), which its 25 % threshold keeps out, the slow one by about 1 %. Whatever is
    adopted stays within 10 % of Table 1's, and the magnet levitates."""
    rng = np.random.default_rng(2)
    c = MaglevController(P, adapt_coil=True)
    d = LinearMotorDisturbance(DisturbanceParameters(load_mass=1.0, t_load=0.5))
    r = run(3.0, controller=c, disturbance=d, mode=mode,
            measure=lambda t, g: [x + 10e-6 * rng.standard_normal() for x in g])
    assert r["contact"].max() == 0
    assert all(abs(f - 1.0) <= 0.1 for f in c.state.coil), c.state.coil


# -- the decision: settings, evidence, stability (issue 16) --- -------------------------------------
def test_the_settings_are_a_frozen_dataclass_whose_defaults_the_estimator_takes():
    import dataclasses
    st = coil.CoilSettings()
    assert st == coil.DEFAULT_SETTINGS
    with pytest.raises(dataclasses.FrozenInstanceError):
        st.confidence = 1.0
    assert coil.CoilEstimator(P).settings is coil.DEFAULT_SETTINGS
    for bad in ({"tolerance": (0.1,)}, {"least": (0.1, -1.0)}, {"factor_range": (1.2, 2.0)},
                {"forgetting": 0.0}, {"evidence": (0.0, -1.0)}, {"evidence_max": 1.0},
                {"stability": 0.0}, {"confidence": math.nan}, {"fit": -1.0}):
        with pytest.raises(ValueError, match="coil setting"):
            coil.CoilSettings(**bad)
    with pytest.raises(TypeError, match="CoilSettings"):
        coil.CoilEstimator(P, {"confidence": 3.0})


def test_settings_change_what_is_adopted():
    """A dead band wider than the plant's error (tolerance 50 % against L x0.7): nothing is
    adopted, where the default settings adopt L within 10 %."""
    wide = coil.CoilSettings(tolerance=(0.5, 0.5))
    for settings, adopts in ((coil.DEFAULT_SETTINGS, True), (wide, False)):
        c = MaglevController(P, fc=0.5, adapt_coil=True)
        c.coil = coil.CoilEstimator(c.config.params, settings)
        run(0.6, plant=MaglevPlant(P.with_(L=P.L * 0.7)), controller=c, mode=ZERO_POWER)
        assert (c.state.coil != (1.0, 1.0)) == adopts, c.state.coil


def test_each_adoption_doubles_the_evidence_the_next_needs_and_halves_what_a_sample_adds():
    est = coil.CoilEstimator(P)
    st = est.settings
    assert est.required(1) == st.evidence[1] and est.required(0) == st.evidence[0]
    needs = []
    for _ in range(10):
        est.adopted()
        needs.append(est.required(1))
    assert needs[:3] == [2 * st.evidence[1], 4 * st.evidence[1], 8 * st.evidence[1]]
    assert est.required(0) == est.required(1)      # after the first, the fast one's too
    assert max(needs) == st.evidence_max and needs == sorted(needs)
    est.reset()
    assert est.adoptions == 0 and est.required(1) == st.evidence[1]


def _noisy(rms, seed):
    rng = np.random.default_rng(seed)
    return lambda t, g: [x + rms * rng.standard_normal() for x in g]


def _adoptions(c):
    return [e for e in c.drain_events() if e.startswith("coil:")]


@pytest.mark.slow
@pytest.mark.parametrize("mode", [GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER])
def test_under_30_um_noise_on_table_1s_plant_nothing_is_adopted_in_6_s(mode):
    """30 um rms on every gap (three times the fault tests'), the 20 N step at 0.5 s: no coil
    adopted in 6 s (the data cannot support one: the fast regression's noise bias and the slow
    one's disagree, and the runs of proposals near the dead band's edge are too short), the
    magnet held, and in zero-power and semi-zero-power the mean current of the last second
    within 10 mA of zero (the paper's target; measured 0.2 .. 2 mA)."""
    for seed in (0, 1):
        c = MaglevController(P, fc=0.5, adapt_coil=True)
        d = LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.5))
        r = run(6.0, controller=c, disturbance=d, mode=mode, measure=_noisy(30e-6, seed))
        assert r["contact"].max() == 0
        assert _adoptions(c) == [] and c.state.coil == (1.0, 1.0)
        if mode != GAP_LENGTH:
            end = r["time"] > 5.0
            i_z = (r["i1"] + r["i2"] + r["i3"] + r["i4"])[end] / 4
            assert abs(i_z.mean()) < 10e-3, i_z.mean()


@pytest.mark.slow
@pytest.mark.parametrize("mode", [GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER])
def test_under_30_um_noise_on_L_x07_one_coil_is_adopted_within_10_percent(mode):
    """The plant's coil L x0.7 (the nominal design falls) under 30 um rms gap noise: exactly one
    adoption, its L within 10 % of the plant's, and the magnet held for 4 s."""
    c = MaglevController(P, fc=0.5, adapt_coil=True)
    d = LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.5))
    r = run(4.0, plant=MaglevPlant(P.with_(L=P.L * 0.7)), controller=c, disturbance=d, mode=mode,
            measure=_noisy(30e-6, 0))
    assert r["contact"].max() == 0
    assert len(_adoptions(c)) == 1
    assert abs(math.log(c.state.coil[0] / 0.7)) < math.log(1.1), c.state.coil


@pytest.mark.slow
@pytest.mark.parametrize("mode", [GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER])
@pytest.mark.parametrize("L, R", [(0.6, 0.7), (0.6, 1.3), (1.5, 0.7), (1.5, 1.3), (1.0, 1.0)])
def test_with_30_percent_leakage_the_coil_box_is_held_with_at_most_three_adoptions(L, R, mode):
    """30 % of each coil's L in a leakage path (the plant's leakage; the controller's model has
    none), at the corners of the coil box and on Table 1's coil: the magnet held through the
    20 N step, at most three adoptions (the coil, then its refinements), none on Table 1's."""
    c = MaglevController(P, fc=0.5, adapt_coil=True)
    d = LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.5))
    plant = MaglevPlant(P.with_(L=P.L * L, R=P.R * R), leakage=0.3)
    r = run(3.0, plant=plant, controller=c, disturbance=d, mode=mode)
    assert r["contact"].max() == 0
    n = len(_adoptions(c))
    assert n <= 3 and (n == 0) == (L == R == 1.0), n


@pytest.mark.slow
@pytest.mark.parametrize("L, R", [(0.8, 0.7), (0.8, 1.0), (1.0, 1.0), (1.2, 1.0)])
def test_with_60_percent_leakage_zero_power_is_held_at_rest_and_the_current_back_to_zero(L, R):
    """60 % of each coil's L in a leakage path, zero-power control, the 20 N step at 0.5 s (issue
    16's target over L 0.8 .. 1.2): held, at rest at the end (under 10 um peak to peak over the
    last 0.5 s) and the mean current within 10 mA of zero. The cases the adaptation lost before
    (measured: Table 1's coil and L x0.8 R x1.0 held oscillating, 1.4 and 1.9 mm p-p, after a
    coil adopted at once on the data of a few samples after a delay switch in the swing)."""
    c = MaglevController(P, fc=0.5, adapt_coil=True)
    d = LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.5))
    plant = MaglevPlant(P.with_(L=P.L * L, R=P.R * R), leakage=0.6)
    r = run(3.0, plant=plant, controller=c, disturbance=d, mode=ZERO_POWER)
    assert r["contact"].max() == 0
    end = r["time"] > 2.5
    g_z = (r["gap1"] + r["gap2"] + r["gap3"] + r["gap4"])[end] / 4
    i_z = (r["i1"] + r["i2"] + r["i3"] + r["i4"])[end] / 4
    assert np.ptp(g_z) < 10e-6, np.ptp(g_z)
    assert abs(i_z.mean()) < 10e-3, i_z.mean()
    assert len(_adoptions(c)) <= 3


def test_a_delay_switch_keeps_what_the_estimator_has_seen_and_a_reset_forgets_it():
    """``restart`` (the delay assumed switched) forgets the regressions' data but not that the slow
    one has given an estimate (``seen``), and marks the regressions ``restarted`` if it had;
    ``reset`` forgets both."""
    est = coil.CoilEstimator(P)
    est.restart()
    assert not est.seen and not est.restarted      # before any estimate: still the start
    est.seen = True
    est.restart()
    assert est.seen and est.restarted
    assert all(n == 0.0 for ns in est.n for n in ns)
    est.reset()
    assert not est.seen and not est.restarted


def test_after_a_restart_an_exact_fit_needs_the_slow_regressions_evidence():
    """After a delay switch that came once the slow regression had given an estimate, a proposal
    of the fast one (agreeing with the slow one, fitting exactly) needs the slow one's evidence,
    not the fast one's (none at the start): a coil one band beyond the dead band (L x0.82) is
    adopted on one sample at the start, not after the restart."""
    st = coil.DEFAULT_SETTINGS
    assert st.evidence[0] < st.evidence[1] and st.samples > 0

    class Forced(coil.CoilEstimator):
        """A fast and a slow estimate that agree, an exact fit (the regressions' results)."""
        __slots__ = ()

        def estimate(self, scale, agreement=None):
            return 0.82, 1.0

        def unexplained(self, scale):
            return 0.0

        def proposal(self, scale, present, found=None):
            return found

    for restarted, at_once in ((False, True), (True, False)):
        est = Forced(P)
        est.seen, est.restarted = True, restarted
        assert (est.decision((1.0, 1.0)) is not None) == at_once


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_under_30_um_noise_zero_power_on_L_x15_R_x07_is_held_and_the_current_back_to_zero(seed):
    """The coil box's corner L x1.5 R x0.7 under 30 um rms gap noise, zero-power (the nominal
    design diverges within 0.35 s): the four coils' slow estimates disagree by more than 10 %
    (measured: L 1.35 .. 1.47, R 0.71 .. 0.78 at 0.28 s) and are heard within
    ``noisy_agreement``: the magnet held for 3 s, the mean current of the last second within
    10 mA of zero, the coil adopted within 10 % of the plant's in L, at most two adoptions."""
    c = MaglevController(P, fc=0.5, adapt_coil=True)
    d = LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.5))
    plant = MaglevPlant(P.with_(L=P.L * 1.5, R=P.R * 0.7))
    r = run(3.0, plant=plant, controller=c, disturbance=d, mode=ZERO_POWER,
            measure=_noisy(30e-6, seed))
    assert r["contact"].max() == 0
    end = r["time"] > 2.0
    i_z = (r["i1"] + r["i2"] + r["i3"] + r["i4"])[end] / 4
    assert abs(i_z.mean()) < 10e-3, i_z.mean()
    assert 1 <= len(_adoptions(c)) <= 2
    assert abs(math.log(c.state.coil[0] / 1.5)) < math.log(1.1), c.state.coil
