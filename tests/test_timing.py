"""The controller in any host's timing, with no setting (issue 10, items 1 and 2).

Plain models (``maglev.closed_loop``, no FMI) under the three master orders a host may have
(Gauss-Seidel, Jacobi, reverse Gauss-Seidel: plant before controller) with the controller's
defaults (delay_steps auto), at the host steps h = 1, 2, 3, 5 ms and mixed 1, 2, 3 ms steps:

- a gap-length command step 5 -> 7 mm overshoots less than 10 % (requirement 1; the paper's
  experiments' MAX_OVERSHOOT) and settles at the command;
- zero-power and semi-zero-power control under a 20 N force step bring the coil current back to
  zero, within the tolerance ``cosim.paper.experiments`` derives: 1 % of the current that would
  carry the load, 0.01 W / K_B (22.6 mA for 20 N);
- a step beyond the served range is refused with a message naming Ts and the steps served; a
  closing step of 1e-13 s is a hold; an explicit delay_steps the host contradicts is reported
  as an event before the magnet is lost.

Before issue 10 each of these failed: h = n Ts ran n samples with the inputs held and the magnet
fell for every n >= 2; delay_steps = 0 (the old default) under Jacobi overshot by 20 % in
zero-power; a 1e-13 s step was refused; nothing warned of a timing mismatch.
"""
from __future__ import annotations

import numpy as np
import pytest

from cosim.paper.experiments import GAP_ACCURACY, MAX_OVERSHOOT, Tolerances
from maglev import timing
from maglev.closed_loop import run
from maglev.controller import ControllerConfig, MaglevController
from maglev.disturbance import DisturbanceParameters, LinearMotorDisturbance
from maglev.modes import GAP_LENGTH, SEMI_ZERO_POWER, ZERO_POWER
from maglev.parameters import MagnetParameters
from maglev.timing import GAUSS_SEIDEL, JACOBI, LOOP_ORDERS, REVERSE_GAUSS_SEIDEL

P = MagnetParameters()
F = 20.0
MIXED = "mixed 1, 2, 3 ms"
STEPS = (1e-3, 2e-3, 3e-3, 5e-3, MIXED)


def _steps(h, seconds):
    """The host's steps: h throughout, or 1, 2, 3 ms in turn."""
    if h == MIXED:
        return [1e-3, 2e-3, 3e-3] * int(round(seconds / 6e-3))
    return h


def _gap_step(order, h, controller=None):
    c = controller or MaglevController()
    r = run(1.2, controller=c, mode=GAP_LENGTH, z_ref=lambda t: 5e-3 if t < 0.3 else 7e-3,
            h=_steps(h, 1.2), order=order)
    return r, c


def _force_step(order, h, mode, seconds):
    c = MaglevController()
    d = LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.3))
    r = run(seconds, controller=c, disturbance=d, mode=mode, h=_steps(h, seconds), order=order)
    return r, c


def _late(order, h):
    """Whether the controller should find that the host samples late: reverse Gauss-Seidel with
    steps that vary (with constant steps the two samplings are the same and it keeps early)."""
    return order == REVERSE_GAUSS_SEIDEL and h == MIXED


def _label(h):
    return h if isinstance(h, str) else f"h={h * 1e3:g}ms"


@pytest.mark.parametrize("h", STEPS, ids=_label)
@pytest.mark.parametrize("order", LOOP_ORDERS)
def test_gap_step_overshoots_under_10_percent_in_every_order_and_step(order, h):
    r, c = _gap_step(order, h)
    assert r["contact"].max() == 0
    after = r["time"] > 0.3
    overshoot = (r["z"][after].max() - 7e-3) / 2e-3
    assert overshoot < MAX_OVERSHOOT, f"overshoot {100 * overshoot:.1f} %"
    end = r["time"] > 1.0
    assert abs(np.mean(r["z"][end]) - 7e-3) < GAP_ACCURACY
    assert c.assumed_delay == timing.DELAY_STEPS[order]
    assert c.state.late == _late(order, h)


@pytest.mark.parametrize("mode", [ZERO_POWER, SEMI_ZERO_POWER], ids=["zero-power", "semi-zero-power"])
@pytest.mark.parametrize("h", STEPS, ids=_label)
@pytest.mark.parametrize("order", LOOP_ORDERS)
def test_current_returns_to_zero_under_20_N_in_every_order_and_step(order, h, mode):
    seconds = 2.5 if mode == ZERO_POWER else 5.0
    r, c = _force_step(order, h, mode, seconds)
    assert r["contact"].max() == 0
    i_tol = Tolerances.of(P, F).i_tol
    end = r["time"] > seconds - 0.3
    i_z = (r["i1"] + r["i2"] + r["i3"] + r["i4"])[end] / 4
    assert np.abs(i_z).max() < i_tol, f"current {np.abs(i_z).max():.3g} A, tolerance {i_tol:.3g} A"
    assert c.assumed_delay == timing.DELAY_STEPS[order]
    assert c.state.late == _late(order, h)


def test_the_estimator_decides_within_a_few_samples_of_the_first_excitation():
    """Jacobi: the switch to delay 1 comes PERSISTENCE informative samples after the start's
    transient excites the coils (the estimator's first regression is on the third sample: it
    needs two voltages behind it); measured: in the sample at 6 ms, the 7th. Gauss-Seidel and
    reverse Gauss-Seidel never switch, and the Gauss-Seidel law is the pre-estimator law."""
    for order, switch in ((JACOBI, True), (GAUSS_SEIDEL, False), (REVERSE_GAUSS_SEIDEL, False)):
        c = MaglevController()
        seen = []
        r = run(0.05, controller=c, mode=GAP_LENGTH, z_ref=5e-3, order=order,
                measure=lambda t, g: (seen.append((t, c.assumed_delay)), g)[1])
        switched = [t for (t, d) in seen if d == 1]
        if switch:
            assert switched and switched[0] <= 0.010   # seen by the sample after the switch
        else:
            assert not switched
    # under Gauss-Seidel auto is delay 0 to the bit
    a = run(1.0, controller=MaglevController(), mode=ZERO_POWER,
            disturbance=LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.3)))
    b = run(1.0, controller=MaglevController(delay_steps=0), mode=ZERO_POWER,
            disturbance=LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.3)))
    assert np.array_equal(a["z"], b["z"]) and np.array_equal(a["e1"], b["e1"])


def test_a_step_beyond_the_served_range_is_refused_naming_ts_and_the_range():
    c = MaglevController()
    h_min, h_max = c.config.served_steps
    assert (h_min, h_max) == (1e-4, 5e-3)
    c.step(1e-3, (P.z0,) * 4, (0.0,) * 4, P.z0, 0)
    before = c.get_state()
    for h in (6e-3, 0.5e-4, -1e-3, float("nan")):
        with pytest.raises(ValueError) as err:
            c.step(h, (P.z0,) * 4, (0.0,) * 4, P.z0, 0)
        msg = str(err.value)
        assert f"step size {h!r} s is not served" in msg and "Ts = 0.001 s" in msg
        assert "from 0.0001 s to 0.005 s" in msg
    assert c.get_state()[0] == before[0]
    # the range follows tau (tau / 10) and fc (0.5 / fc)
    assert ControllerConfig(tau=0.02).served_steps[1] == pytest.approx(2e-3)
    assert ControllerConfig(fc=250.0).served_steps[1] == pytest.approx(2e-3)


def test_a_closing_step_of_1e_13_s_is_a_hold():
    plant_run, c = _gap_step(GAUSS_SEIDEL, 1e-3)
    before = c.get_state()
    out = c.voltages
    assert c.step(1e-13, (6e-3,) * 4, (2.0,) * 4, 7e-3, 0) == out
    assert c.state == before[0]


def test_each_step_is_designed_for_when_first_seen_and_reused():
    c = MaglevController()
    r = run(0.3, controller=c, mode=GAP_LENGTH, z_ref=P.z0, h=[1e-3, 2e-3, 3e-3] * 50)
    assert r["contact"].max() == 0
    assert set(c._rates) == {1e-3, 2e-3, 3e-3}
    # a step that differs from one seen only in its last bits uses that design
    assert timing.design_period(2e-3 * (1 + 1e-12), 1e-3, 1e-4, 5e-3) == \
        timing.design_period(2e-3, 1e-3, 1e-4, 5e-3)
    assert timing.design_period(1e-3 * (1 - 1e-12), 1e-3, 1e-4, 5e-3) == 1e-3


@pytest.mark.parametrize("delay,order,h", [(1, GAUSS_SEIDEL, 1e-3), (1, REVERSE_GAUSS_SEIDEL, 1e-3),
                                           (0, JACOBI, 2e-3)])
def test_an_explicit_delay_the_host_contradicts_is_reported_before_contact(delay, order, h):
    """delay_steps = 1 under (reverse) Gauss-Seidel falls within about 0.1 s, delay_steps = 0 under
    Jacobi at 2 ms within 0.15 s: the event comes first, and the setting is kept."""
    c = MaglevController(delay_steps=delay)
    events = []

    def measure(t, g):
        events.extend((t, m) for m in c.drain_events())
        return g

    r = run(0.5, controller=c, mode=GAP_LENGTH, z_ref=P.z0, h=h, order=order, measure=measure)
    assert r["contact"].max() > 0, "the mismatch loses the magnet (the test's premise)"
    t_contact = r["time"][np.argmax(r["contact"] > 0)]
    warned = [(t, m) for t, m in events if m.startswith("timing:")]
    assert warned, "no timing event"
    t_warn, msg = warned[0]
    assert t_warn < t_contact - 0.01, f"warned at {t_warn} s, contact at {t_contact} s"
    assert f"delay_steps = {delay};" in msg and f"set delay_steps = {1 - delay}" in msg
    assert c.assumed_delay == delay
    assert len(warned) == 1


def test_the_matched_explicit_delay_is_not_reported():
    for delay, order in ((0, GAUSS_SEIDEL), (1, JACOBI), (0, REVERSE_GAUSS_SEIDEL)):
        c = MaglevController(delay_steps=delay)
        d = LinearMotorDisturbance(DisturbanceParameters(F_step=F, t_step=0.3))
        r = run(1.0, controller=c, disturbance=d, mode=ZERO_POWER, order=order)
        assert r["contact"].max() == 0
        assert not [m for m in c.drain_events() if m.startswith("timing:")]


def test_delay_steps_takes_auto_0_or_1():
    assert ControllerConfig().delay_steps == timing.AUTO
    with pytest.raises(ValueError, match=r"delay_steps = 2 is out of range: allowed -1, 0 or 1$"):
        ControllerConfig(delay_steps=2)
